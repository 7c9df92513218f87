"""The invariant checker on synthetic records: a clean one passes, and each kind of violation is
caught on its own, at the right step, with a message that says what broke."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quietswarm.analysis.invariants import check_record, format_report
from swarm_contract.record import FORMAT, VERSION, RecordWriter, read_record

WORLD_PID = 4242
N, T = 3, 5           # robots, recorded steps (0..4)
DM, D = 10.0, 1.5     # constraint radius and disk diameter: step bound dm/2 = 5


def clean_positions() -> np.ndarray:
    """(T, N, 2): three robots 5 apart on the x axis, all moving +1 in x per step."""
    base = np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]])
    return np.array([base + [k, 0.0] for k in range(T)])


def build(tmp_path: Path, positions: np.ndarray | None = None, links=None, numbers=None,
          joins=None, walls=None, leader_path=None, name: str = "r", leaves=(), header=None) -> Path:
    positions = clean_positions() if positions is None else positions
    links = links if links is not None else [[[0, 1], [1, 2]]] * len(positions)
    numbers = numbers if numbers is not None else list(range(len(positions)))
    if joins is None:
        joins = [{"slot": s, "pid": 1000 + s, "host": "hostA", "zid": f"z{s}"} for s in range(N)]
    header = {"type": "header", "format": FORMAT, "version": VERSION, "n_robots": N, "leader": 2,
              "dim": 2, "dm": DM, "robot_diameter": D,
              "walls": [[[-50.0, 20.0], [50.0, 20.0]]] if walls is None else walls,
              "leader_path": leader_path or [[12.0, 0.0], [14.0, 0.0]], "leader_tolerance": 0.5,
              "world_pid": WORLD_PID, **(header or {})}
    path = tmp_path / f"{name}.qsrec"
    w = RecordWriter(path)
    w.write(header)
    for j in joins:
        w.write({"type": "join", "t": 0.0, **j})
    for e in leaves:
        w.write({"type": "leave", "reason": "liveliness lost", **e})
    for k, (number, p, pairs) in enumerate(zip(numbers, positions, links)):
        w.write({"type": "step", "step": number, "t": 0.1 * k, "positions": p.tolist(),
                 "applied": [k > 0] * N, "links": pairs})
    w.write({"type": "summary", "reason": "completed", "steps": numbers[-1] if numbers else 0})
    w.close()
    return path


def check(path: Path, **kw):
    return check_record(read_record(path), **kw)


def only(report, kind: str) -> None:
    assert set(report.counts) == {kind}, format_report(report)
    assert not report.ok
    assert f"{kind}:" in format_report(report)
    assert all(v.kind == kind for v in report.examples)


def test_clean_record_passes(tmp_path):
    report = check(build(tmp_path), require_leader_end=True)
    assert report.ok, format_report(report)
    assert report.n_robots == N and report.steps_checked == T and not report.truncated
    m = report.measures
    assert (m["links_min"], m["links_max"]) == (2, 2)
    assert m["max_step"] == pytest.approx(1.0) and m["step_bound"] == DM / 2
    assert m["min_wall_clearance"] == pytest.approx(20.0)
    assert m["leader_reached_end_step"] == 4          # slot 2 reaches (14, 0) at step 4
    assert format_report(report).startswith("OK")


def test_clean_record_in_3d_without_walls(tmp_path):
    positions = np.concatenate([clean_positions(), np.zeros((T, N, 1))], axis=2)
    path = build(tmp_path, positions=positions, walls=[], leader_path=[[14.0, 0.0, 0.0]])
    report = check(path)
    assert report.ok, format_report(report)
    assert report.measures["min_wall_clearance"] is None


def test_disconnected_links(tmp_path):
    links = [[[0, 1], [1, 2]]] * T
    links[2] = [[0, 1], [0, 1]]          # N - 1 entries, but slot 2 is cut off
    report = check(build(tmp_path, links=links))
    only(report, "connectivity")
    assert report.counts["connectivity"] == 1
    assert report.examples[0].step == 2 and "[2]" in report.examples[0].message


def test_fewer_than_n_minus_1_links(tmp_path):
    links = [[[0, 1], [1, 2]]] * T
    links[3] = [[0, 1]]
    report = check(build(tmp_path, links=links))
    assert report.counts["links"] == 1 and report.counts["connectivity"] == 1
    (v,) = [v for v in report.examples if v.kind == "links"]
    assert v.step == 3 and "1 links < N-1 = 2" in v.message


def test_step_longer_than_half_dm(tmp_path):
    positions = clean_positions()
    positions[3:, 1, 1] += 5.5           # slot 1 jumps 5.5 sideways into step 3 (|move| > 5)
    report = check(build(tmp_path, positions=positions))
    only(report, "step_bound")
    (v,) = report.examples
    assert v.step == 3 and "slot 1" in v.message
    assert report.measures["max_step"] == pytest.approx(np.hypot(1.0, 5.5))


def test_step_of_exactly_half_dm_is_allowed(tmp_path):
    positions = clean_positions()
    positions[3:, 1, 1] += np.sqrt((DM / 2) ** 2 - 1.0)   # |move| == dm/2 exactly
    assert check(build(tmp_path, positions=positions)).ok


def test_overlapping_disks(tmp_path):
    positions = clean_positions()
    positions[2, 1] = positions[2, 0] + [1.0, 0.0]     # centres 1.0 < D apart at step 2
    positions[3, 1] = positions[2, 1] + [1.0, 0.0]
    positions[4, 1] = positions[3, 1] + [1.0, 0.0]
    report = check(build(tmp_path, positions=positions))
    only(report, "overlap")
    assert [v.step for v in report.examples] == [2, 3, 4]
    assert "slots 0 and 1" in report.examples[0].message


def test_disks_just_touching_do_not_overlap(tmp_path):
    positions = clean_positions()
    positions[:, 1] = positions[:, 0] + [D, 0.0]
    assert check(build(tmp_path, positions=positions)).ok


def test_wall_crossing(tmp_path):
    positions = clean_positions()
    positions[:, 2, 0] = [10.0, 11.0, 14.0, 15.0, 16.0]   # slot 2 jumps 11 -> 14 across x = 12.5
    wall = [[[12.5, -1.0], [12.5, 1.0]], [[-50.0, 20.0], [50.0, 20.0]]]
    report = check(build(tmp_path, positions=positions, walls=wall,
                         leader_path=[[16.0, 0.0]]))
    only(report, "wall")
    (v,) = report.examples
    assert v.step == 2 and "slot 2 crossed a wall" in v.message
    assert report.measures["min_wall_clearance"] == pytest.approx(1.5)


def test_too_close_to_a_wall(tmp_path):
    wall = [[[-5.0, 0.5], [-3.0, 0.5]]]       # a short wall 0.5 above the x axis
    positions = clean_positions()
    positions[:, 0, 0] = [-6.0, -5.0, -4.0, -3.0, -2.0]   # passes 0.5 under the wall
    positions[:, 0, 1] = 0.0
    links = [[[0, 1], [1, 2]]] * T
    report = check(build(tmp_path, positions=positions, walls=wall, links=links))
    only(report, "wall")
    assert {v.step for v in report.examples} == {1, 2, 3}
    assert "from a wall" in report.examples[0].message


def test_non_contiguous_steps(tmp_path):
    report = check(build(tmp_path, numbers=[0, 1, 3, 4, 5]))
    only(report, "contiguity")
    assert report.examples[0].step == 2 and "step 3" in report.examples[0].message


def test_steps_not_starting_at_zero(tmp_path):
    only(check(build(tmp_path, numbers=[1, 2, 3, 4, 5])), "contiguity")


def test_no_step_at_all(tmp_path):
    report = check(build(tmp_path, positions=np.zeros((0, N, 2)), links=[], numbers=[]))
    only(report, "contiguity")
    assert report.steps_checked == 0


def test_join_from_the_world_pid(tmp_path):
    joins = [{"slot": 0, "pid": WORLD_PID, "host": "hostA", "zid": "z0"},
             {"slot": 1, "pid": 1001, "host": "hostA", "zid": "z1"},
             {"slot": 2, "pid": 1002, "host": "hostA", "zid": "z2"}]
    report = check(build(tmp_path, joins=joins))
    only(report, "joins")
    assert "world's own process" in report.examples[0].message


def test_the_world_pid_on_another_host_is_another_process(tmp_path):
    # in a container, or on another machine, a robot may well have the world's pid
    joins = [{"slot": s, "pid": WORLD_PID if s == 0 else 1000 + s, "host": "robot-host", "zid": f"z{s}"}
             for s in range(N)]
    assert check(build(tmp_path, joins=joins, header={"world_host": "world-host"})).ok
    report = check(build(tmp_path, joins=joins, header={"world_host": "robot-host"}, name="same"))
    only(report, "joins")


def test_duplicate_pids(tmp_path):
    joins = [{"slot": 0, "pid": 1000, "host": "hostA", "zid": "z0"},
             {"slot": 1, "pid": 1000, "host": "hostA", "zid": "z1"},
             {"slot": 2, "pid": 1002, "host": "hostA", "zid": "z2"}]
    report = check(build(tmp_path, joins=joins))
    only(report, "joins")
    assert report.counts["joins"] == 1 and "one process" in report.examples[0].message


def test_a_process_may_join_again_once_it_has_left(tmp_path):
    # a robot paused past Zenoh's lease loses its slot, then rejoins from the same process
    joins = [{"slot": s, "pid": 1000 + s, "host": "hostA", "zid": f"z{s}"} for s in range(N)]
    joins.append({"slot": 1, "pid": 1001, "host": "hostA", "zid": "z1b", "t": 0.3})
    leave = {"slot": 1, "pid": 1001, "host": "hostA", "t": 0.2}
    assert check(build(tmp_path, joins=joins, leaves=[leave])).ok
    report = check(build(tmp_path, joins=joins, name="no-leave"))
    only(report, "joins")
    assert "held at once" in report.examples[0].message


def test_same_pid_on_two_hosts_is_two_processes(tmp_path):
    joins = [{"slot": 0, "pid": 1000, "host": "hostA", "zid": "z0"},
             {"slot": 1, "pid": 1000, "host": "hostB", "zid": "z1"},
             {"slot": 2, "pid": 1002, "host": "hostA", "zid": "z2"}]
    assert check(build(tmp_path, joins=joins)).ok


def test_slot_nobody_joined(tmp_path):
    joins = [{"slot": s, "pid": 1000 + s, "host": "hostA", "zid": f"z{s}"} for s in range(2)]
    path = build(tmp_path, joins=joins)
    only(check(path), "joins")
    assert check_record(read_record(path), require_all_joined=False).ok


def test_leader_that_never_reaches_the_end(tmp_path):
    path = build(tmp_path, leader_path=[[50.0, 0.0]])
    assert check(path).ok                             # only checked when asked
    report = check(path, require_leader_end=True)
    only(report, "leader_end")
    assert report.measures["leader_reached_end_step"] is None


def test_many_violations_keep_a_few_examples(tmp_path):
    links = [[[0, 1]]] * T
    report = check(build(tmp_path, links=links))
    assert report.counts["links"] == T and report.counts["connectivity"] == T
    assert len(report.examples) <= 10


def test_swarm_check_exit_status(tmp_path):
    good = build(tmp_path, name="good")
    bad = build(tmp_path, numbers=[0, 2, 3, 4, 5], name="bad")
    swarm = str(Path(sys.executable).parent / "swarm")     # the installed entry point itself
    ok = subprocess.run([swarm, "check", str(good)], capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and ok.stdout.startswith("OK"), ok.stdout + ok.stderr
    fail = subprocess.run([swarm, "check", str(bad)], capture_output=True, text=True, timeout=60)
    assert fail.returncode == 1 and "contiguity" in fail.stdout, fail.stdout + fail.stderr


def test_free_running_bounds_a_period_by_the_commands_it_took(tmp_path):
    """Free running, a body that took two commands in one period may move up to twice dm/2;
    one that took none or one, still dm/2 (the step entry's `moves`)."""
    path = tmp_path / "free.qsrec"
    w = RecordWriter(path)
    dm = 10.0
    w.write({"type": "header", "format": FORMAT, "version": VERSION, "n_robots": 2, "leader": 1,
             "dim": 2, "dm": dm, "robot_diameter": 1.0, "leader_path": [[100.0, 0.0]], "walls": []})
    for slot in range(2):
        w.write({"type": "join", "slot": slot, "pid": 10 + slot, "host": "h", "t": 0.0})
    links = [[0, 1]]
    w.write({"type": "step", "step": 0, "positions": [[0.0, 0.0], [5.0, 0.0]], "applied": [False, False],
             "links": links})
    w.write({"type": "step", "step": 1, "positions": [[8.0, 0.0], [5.0, 4.0]], "applied": [True, True],
             "links": links, "moves": [2, 1]})       # slot 0: 8 <= 2 x 5; slot 1: 4 <= 5
    w.write({"type": "step", "step": 2, "positions": [[14.0, 0.0], [5.0, 4.0]], "applied": [True, False],
             "links": links, "moves": [1, 0]})       # slot 0: 6 > 5 with one command
    w.close()
    report = check_record(read_record(path))
    assert report.counts["step_bound"] == 1
    assert [v.step for v in report.examples if v.kind == "step_bound"] == [2]
