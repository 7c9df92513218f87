"""A slot's process named by its pid and its host wherever the tools name it: in pods every robot
is pid 1, and only the host (the pod's name) tells them apart."""

from __future__ import annotations

from quietswarm.analysis.frames import run_events
from quietswarm.analysis.invariants import format_report
from quietswarm.analysis.processes import process_label, processes_line, slot_processes
from quietswarm.analysis.run_data import load_record
from swarm_contract.record import read_record
from tests.test_invariants import N, build, check

PODS = [{"slot": s, "pid": 1, "host": f"robot-pod-{s}", "zid": f"z{s}"} for s in range(N)]


def test_a_process_is_its_pid_on_its_host():
    assert process_label({"pid": 1, "host": "robot-pod-0"}) == "pid 1 on robot-pod-0"
    assert process_label({"pid": 7}) == "pid 7"


def test_pods_all_pid_1_are_distinct_processes_and_swarm_check_says_on_how_many_hosts(tmp_path):
    replacement = {"slot": 1, "pid": 1, "host": "robot-new-pod-0", "zid": "z9", "t": 0.3}
    leave = {"slot": 1, "pid": 1, "host": "robot-pod-1", "t": 0.2}
    path = build(tmp_path, joins=[*PODS, replacement], leaves=[leave], header={"world_pid": 1, "world_host": "world"})
    report = check(path)
    assert report.ok, format_report(report)
    assert f"robot processes: {N + 1} ({N + 1} joins) on {N + 1} hosts; the world pid 1 on world" \
        in format_report(report)
    assert slot_processes(read_record(path))[1] == ["pid 1 on robot-pod-1", "pid 1 on robot-new-pod-0"]
    assert processes_line(read_record(path)).startswith(f"robot processes: {N + 1}")


def test_a_violation_names_the_process_by_pid_and_host(tmp_path):
    twice = [PODS[0], {**PODS[1], "host": "robot-pod-0"}, PODS[2]]
    report = check(build(tmp_path, joins=twice))
    assert any("one process (pid 1 on robot-pod-0)" in v.message for v in report.examples), format_report(report)


def test_the_replay_and_the_exports_events_name_pid_and_host(tmp_path):
    leave = {"slot": 1, "pid": 1, "host": "robot-pod-1", "t": 0.2}
    events = run_events(load_record(build(tmp_path, joins=PODS, leaves=[leave])))
    joins = [e["detail"] for e in events if e["type"] == "join"]
    assert joins == [f"pid 1 on robot-pod-{s}" for s in range(N)]
    assert [e["detail"] for e in events if e["type"] == "leave"] == ["pid 1 on robot-pod-1: liveliness lost"]


def test_swarm_timing_names_the_slots_missing_most_by_pid_and_host():
    import numpy as np

    from quietswarm.analysis.timing_stats import _worst_slots
    miss = np.array([[False, True, False], [False, True, True], [False, True, False]])
    held = np.ones_like(miss)
    who = {1: ["pid 1 on robot-late-pod-0"], 2: ["pid 1 on robot-pod-2"]}
    assert _worst_slots({"miss": miss, "held": held}, who) == [(1, 3, 3, ["pid 1 on robot-late-pod-0"]),
                                                               (2, 1, 3, ["pid 1 on robot-pod-2"])]
