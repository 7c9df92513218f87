"""quietswarm.analysis.stall: what bounds a leader's step (by hand), the watch that says when it
has stalled (a synthetic track), `swarm check`'s and the live line's report of it, and the
paper's own stall, reproduced in-process on scenarios/stalled_v.toml."""

from __future__ import annotations

import numpy as np
import pytest

from quietswarm.analysis.invariants import check_record, format_report
from quietswarm.analysis.stall import Bound, StallWatch, binding_bound, leader_stalls
from quietswarm.processes.launch import progress_text
from quietswarm.simulation import simulate
from swarm_contract.record import FORMAT, VERSION, RecordWriter, read_record
from swarm_contract.scenario import load_scenario
from tests.helpers import ROOT
from world_server.world import Progress

DM, D = 29.1, 1.5
EAST = np.array([1.0, 0.0])
NO_WALLS = np.zeros((0, 2, 2))


def _bound(positions, links, walls=NO_WALLS, step=0.5) -> Bound:
    return binding_bound(np.array(positions, dtype=float), links, 0, EAST, DM, D, walls, step)


def test_a_neighbour_behind_near_dm_bounds_by_constraint_1():
    b = _bound([[0.0, 0.0], [-28.1, 0.0]], [[0, 1]])
    assert (b.kind, b.slot) == ("(1)", 1) and b.length == pytest.approx((DM - 28.1) / 2)
    assert "constraint (1) against slot 1" in str(b)
    past = _bound([[0.0, 0.0], [-29.5, 0.0]], [[0, 1]])        # beyond dm: it may not move
    assert (past.kind, past.length) == ("(1)", 0.0)


def test_a_neighbour_just_ahead_bounds_by_constraint_2():
    b = _bound([[0.0, 0.0], [0.3, 5.0]], [[1, 0]])              # the pair in either order
    assert (b.kind, b.slot) == ("(2)", 1) and b.length == pytest.approx(0.3)


def test_a_wall_ahead_and_nothing_at_all():
    wall = np.array([[[1.0, -5.0], [1.0, 5.0]]])
    b = _bound([[0.0, 0.0]], [], wall)
    assert b.kind == "wall" and b.length == pytest.approx(1.0 - D / 2)
    free = _bound([[0.0, 0.0], [0.0, -10.0]], [[0, 1]])
    assert free.kind == "step_length" and "noisy scan" in str(free)


def _watch(periods=10) -> StallWatch:
    return StallWatch(0, [[100.0, 0.0]], 1.5, DM, D, None, 0.5, periods)


def test_the_watch_names_a_stall_once_m_periods_pass_without_progress_and_merges_it():
    watch, stalls = _watch(), []
    track = [0.5 * k for k in range(20)] + [9.5] * 30 + [9.5 + 0.5 * k for k in range(1, 11)]
    track += [14.5] * 8 + [14.6] * 30                          # a blip of progress, then still
    for k, x in enumerate(track):
        stalls.append(watch.feed(k, np.array([[x, 0.0], [x - 29.0, 0.0]]), [[0, 1]]))
    assert all(s is None for s in stalls[:29])                  # 10 periods still: not yet
    first = stalls[29]
    assert first is not None and first.first_step == 19 and first.bound.kind == "(1)"
    assert first.bound.slot == 1 and first.remaining == pytest.approx(90.5)
    assert stalls[50] is None                                   # moving again
    found = watch.finish()
    assert [s.first_step for s in found] == [19, 59]            # the blip did not split the last
    assert "leader (slot 0) stalled over steps 19..49" in found[0].describe(0)


def test_a_leader_at_its_end_is_no_stall():
    watch = StallWatch(0, [[5.0, 0.0]], 1.5, DM, D, None, 0.5, 5)
    for k in range(30):
        assert watch.feed(k, np.array([[5.0, 0.0], [-20.0, 0.0]]), [[0, 1]]) is None
    assert watch.finish() == []


def _record(path, track):
    w = RecordWriter(path)
    w.write({"type": "header", "format": FORMAT, "version": VERSION, "scenario": {},
             "n_robots": 2, "leader": 0, "dim": 2, "dt": 0.04, "steps": len(track) - 1, "seed": 0,
             "mode": "lockstep", "dmax": 30.0, "dm": DM, "robot_diameter": D, "walls": [],
             "leader_path": [[100.0, 0.0]], "leader_tolerance": 1.0, "fix_error": 0.5,
             "initial_positions": [[track[0], 0.0], [track[0] - 29.0, 0.0]], "started_at": 1.8e9})
    for slot in range(2):
        w.write({"type": "join", "slot": slot, "pid": 1000 + slot, "host": "h", "zid": f"z{slot}", "t": 0.0})
    for k, x in enumerate(track):
        w.write({"type": "step", "step": k, "t": 0.04 * k, "positions": [[x, 0.0], [x - 29.0, 0.0]],
                 "applied": [True, True], "links": [[0, 1]]})
    w.close()
    return path


def test_swarm_check_reports_the_stall_and_its_cause(tmp_path):
    record = read_record(_record(tmp_path / "stall.qsrec", [0.1 * k for k in range(10)] + [0.9] * 80))
    assert [s.first_step for s in leader_stalls(record, 50)] == [5]     # from step 5 it gained 0.4 < 0.5
    report = check_record(record, stall_periods=50)
    text = format_report(report)
    assert report.ok, text                                      # a stall is no violation
    assert "leader (slot 0) stalled over steps 5..89 (84 periods)" in text
    assert "constraint (1) against slot 1 (behind, 29 away" in text
    assert check_record(record, stall_periods=100).measures["leader_stalls"] == []


def test_the_live_line_says_what_holds_the_leader():
    watch, stall = _watch(5), None
    for k in range(12):
        stall = watch.feed(k, np.array([[0.0, 0.0], [-29.0, 0.0]]), [[0, 1]])
    p = Progress(11, 100, 1, 2, 2)
    assert progress_text(p) == "step 11/100  links 1  applied 2/2"
    assert progress_text(p, stall).endswith("leader stalled 11 periods: constraint (1) vs slot 1, step <= 0.05")


def test_the_papers_v_pins_its_leader_by_constraint_1():
    """The issue's case: 15 robots in the paper's V, no obstacle near; a pair of arms drifts
    back until constraint (1) holds the leader (seed 1: from about step 175)."""
    scenario = load_scenario(ROOT / "scenarios" / "stalled_v.toml")
    watch = StallWatch.of_scenario(scenario, 50)
    simulate(scenario, steps=300, stop=lambda k, p, pairs: watch.feed(k, p, pairs) is not None)
    stalls = watch.finish()
    assert stalls, "the V's leader did not stall in 300 steps"
    bound = stalls[0].bound
    assert bound.kind == "(1)" and bound.slot is not None and bound.length == 0.0
