"""quietswarm.maps and `swarm maps`: every family's maps start valid and are what the study
says (widths, passages, a plan only in the pre-loaded mode); a map written as TOML reads back to
the same Scenario; the study's measures and early end on short runs; the CLI's bad input."""

from __future__ import annotations

import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from quietswarm.maps.generator import CORNERS_MODE, D, FAMILIES, MODES, SIZES, block_shape, corridor_map
from quietswarm.maps.study import markdown_table, run_map, size_table, summarize, summarize_sizes
from quietswarm.maps.toml_out import dumps
from quietswarm.simulation import simulate
from swarm_contract.scenario import load_scenario, parse_scenario
from world_server.placement import initial_positions, start_problem

SWARM = Path(sys.executable).parent / "swarm"


@pytest.mark.parametrize("family", FAMILIES)
def test_every_family_starts_valid_and_differs_only_in_switching(family):
    for seed in (0, 7):
        m = corridor_map(family, seed)
        scenarios = {mode: m.scenario(mode) for mode in MODES}
        for s in scenarios.values():
            assert start_problem(s, initial_positions(s)) is None
            assert s.rangefinder.beams == 72 and s.robust_clamp
        assert scenarios["autonomous"].autonomous is not None
        assert not scenarios["autonomous"].groups[0].plan.switches
        assert scenarios["preloaded"].groups[0].plan.switches and scenarios["preloaded"].autonomous is None
        assert not scenarios["none"].groups[0].plan.switches and scenarios["none"].autonomous is None
        widths = [w for p in m.passages for w in p.widths[1:]]      # (a funnel's mouth is wider)
        if family.startswith("straight_"):
            assert widths == [float(family[9:-1]) * D] * len(widths)
        elif family in ("sharp_bend", "s_bend"):
            assert all(3 * D <= w <= 8 * D for w in widths)
        else:
            assert all(3 * D <= w <= 6 * D for w in widths)
        assert len(m.passages) == (2 if family == "double" else 1)
    assert corridor_map(family, 3) == corridor_map(family, 3)       # seeded


def test_a_map_written_as_toml_reads_back_to_the_same_scenario(tmp_path):
    for family in FAMILIES:
        for mode in MODES:
            m = corridor_map(family, 5)
            text = dumps(m.scenario_dict(mode), "a comment\non two lines")
            assert tomllib.loads(text) == m.scenario_dict(mode)
            assert parse_scenario(tomllib.loads(text), default_name="x") == m.scenario(mode)


def test_the_cli_writes_a_map_and_refuses_bad_input(tmp_path):
    out = tmp_path / "bend.toml"
    done = subprocess.run([SWARM, "maps", "bend", "--seed", "2", "--mode", "preloaded", "--out", str(out)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert load_scenario(out) == corridor_map("bend", 2).scenario("preloaded")
    for args, named in ((["nope", "--out", str(out)], "family"), (["bend", "--mode", "x", "--out", str(out)], "--mode"),
                        (["bend"], "say what to do")):
        done = subprocess.run([SWARM, "maps", *args], capture_output=True, text=True, timeout=60)
        assert done.returncode == 2 and named in done.stderr, (args, done.stderr)
    listed = subprocess.run([SWARM, "maps", "--list"], capture_output=True, text=True, timeout=60)
    assert listed.returncode == 0 and "straight_3D" in listed.stdout


def test_a_short_study_measures_and_tabulates():
    m = corridor_map("straight_10D", 1)
    rows = []
    for mode in MODES:
        r = run_map("straight_10D", 1, mode)
        assert r.disconnected_steps == 0 and r.links_min >= 9
        assert r.steps <= m.scenario(mode).run.steps
        rows.append(r)
    table = markdown_table(summarize(rows))
    assert table.count("| straight_10D |") == 3
    assert np.isfinite([r.wall_contacts for r in rows]).all()


def _turns_deg(passage) -> list[float]:
    axes = passage.axes()
    return [math.degrees(math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1]))
            for a, b in zip(axes, axes[1:])]


def _crosses(a, b, c, d) -> bool:
    """Segments ab and cd cross properly (touching ends do not count)."""
    def side(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
    return side(a, b, c) * side(a, b, d) < -1e-9 and side(c, d, a) * side(c, d, b) < -1e-9


@pytest.mark.parametrize("seed", range(12))
def test_the_new_families_have_their_corners_and_walls_that_do_not_cross(seed):
    sharp = corridor_map("sharp_bend", seed).passages[0]
    turns = _turns_deg(sharp)
    assert len(turns) == 2 and 90 <= abs(turns[0]) <= 120 and turns[1] == pytest.approx(-turns[0])
    s = corridor_map("s_bend", seed).passages[0]
    turns = _turns_deg(s)
    assert all(abs(t) <= 15.0 + 1e-9 for t in turns)
    half = len(turns) // 2
    left, right = sum(turns[:half]), sum(turns[half:])
    assert 45 <= abs(left) <= 75 and right == pytest.approx(-left)     # out and back: an S
    assert s.axes()[-1] == pytest.approx((1.0, 0.0))
    for p in (sharp, s):
        assert 3 * D <= p.widths[0] <= 8 * D
        walls = p.walls()
        for i, (a, b) in enumerate(walls):      # the passage's walls and the barrier's faces
            for c, d in walls[i + 1:]:
                assert not _crosses(a, b, c, d), (seed, (a, b), (c, d))


@pytest.mark.parametrize("size", SIZES)
def test_a_group_size_changes_only_the_start_and_is_seeded(size):
    for family in FAMILIES:
        m = corridor_map(family, 4, size)
        assert m.size == size and m.passages == corridor_map(family, 4).passages
        assert m == corridor_map(family, 4, size)
        s = m.scenario("autonomous")
        assert start_problem(s, initial_positions(s)) is None
        assert s.run.steps >= corridor_map(family, 4).scenario("autonomous").run.steps
    assert block_shape(9) == (3, 3) and block_shape(39) == (7, 6) and block_shape(4) == (2, 2)
    with pytest.raises(ValueError, match="size"):
        corridor_map("bend", 0, 1)


def test_the_size_table_has_a_row_per_family_and_size():
    rows = [run_map("straight_10D", 1, mode, size=5) for mode in MODES]
    assert all(r.size == 5 and r.disconnected_steps == 0 and r.wall_closest > D / 2 for r in rows)
    table = size_table(summarize_sizes(rows))
    assert table.count("| straight_10D | 5 |") == 1 and "autonomous: leader at end" in table


@pytest.mark.slow
def test_round_corners_brings_round_a_group_that_today_s_rule_leaves_stuck():
    # offset seed 4: today's rule leaves the leader short at the step cap (docs/autonomous.md)
    today, slide = (run_map("offset", 4, mode) for mode in ("autonomous", "autonomous_corners"))
    assert not today.reached and slide.reached
    assert today.disconnected_steps == slide.disconnected_steps == 0


@pytest.mark.slow
def test_round_corners_brings_a_line_round_two_corners_sharper_than_90_degrees():
    # sharp_bend seed 2 (10 robots): today's rule turns e_l back up the second leg and jams
    today, corners = (run_map("sharp_bend", 2, mode) for mode in ("autonomous", "autonomous_corners"))
    assert not today.reached and corners.reached
    assert today.disconnected_steps == corners.disconnected_steps == 0


@pytest.mark.slow
def test_round_corners_takes_a_long_line_through_a_wide_corridor_today_s_rule_jams_before():
    # straight_10D seed 0, 20 robots: today's rule lines robots up the way the crowd pushed them
    # and backs them off the one ahead, till every link is taut short of the mouth
    today, long_lines = (run_map("straight_10D", 0, mode, size=20) for mode in ("autonomous", "autonomous_corners"))
    assert not today.reached and long_lines.reached
    assert today.disconnected_steps == long_lines.disconnected_steps == 0


@pytest.mark.slow
def test_passage_width_takes_20_robots_through_a_10D_corridor_in_line():
    # straight_10D seed 3, 20 robots: 15 wide is wider than narrow_width 12, so without
    # passage_width the group goes through amorphous and the leader is still short at the cap
    m = corridor_map("straight_10D", 3, 20)
    raw = m.scenario_dict(CORNERS_MODE)
    assert raw["autonomous"]["passage_width"] == 16.0
    with_it = simulate(parse_scenario(raw))
    del raw["autonomous"]["passage_width"]
    without = simulate(parse_scenario(raw))
    assert with_it.leader_reached_step is not None and without.leader_reached_step is None
