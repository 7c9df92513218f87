"""quietswarm.maps and `swarm maps`: every family's maps start valid and are what the study
says (widths, passages, a plan only in the pre-loaded mode); a map written as TOML reads back to
the same Scenario; the study's measures and early end on short runs; the CLI's bad input."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from quietswarm.maps.generator import D, FAMILIES, MODES, corridor_map
from quietswarm.maps.study import markdown_table, run_map, summarize
from quietswarm.maps.toml_out import dumps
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
        assert done.returncode == 2 and named in done.stdout, (args, done.stdout)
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
