"""End to end: `swarm run` with real robot processes over real Zenoh on loopback, judged by the
one invariant checker."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest

from quietswarm.analysis.invariants import check_record, format_report
from quietswarm.simulation import simulate
from swarm_contract.record import read_record
from swarm_contract.scenario import load_scenario
from tests.helpers import ROOT, pid_alive, recorded_steps, run_swarm, wait_until

OPEN_FIELD = str(ROOT / "scenarios" / "open_field.toml")


def _assert_good(record, require_leader_end=True):
    report = check_record(record, require_leader_end=require_leader_end)
    assert report.ok, format_report(report)
    pids = [j["pid"] for j in record.joins]
    assert len(set(pids)) == record.n_robots == len(pids)
    assert record.header["world_pid"] not in pids
    return report


def test_lockstep_runs_repeat_bit_for_bit_and_match_the_reference(tmp_path):
    records = []
    for name in ("a", "b"):
        path = tmp_path / f"{name}.qsrec"
        done = run_swarm(["run", OPEN_FIELD, "--lockstep", "--record", str(path)])
        assert done.returncode == 0, done.stderr[-3000:]
        assert "run completed" in done.stdout and "record:" in done.stdout
        records.append(read_record(path))
    for record in records:
        _assert_good(record)
        assert record.summary["commands_missing"] == 0
        # no deadlines, so no window and no stretch
        assert record.header["timing"]["answer_window"] == 0.0
        assert record.header["timing"]["host_stalls"] == "off"     # lockstep time is not the wall's
        assert all(e["slip_s"] == 0.0 and e["woke_s"] == 0.0 for e in record.events["timing"])
        assert record.summary["real_time_factor"] == 1.0
    a, b = (r.positions() for r in records)
    assert np.array_equal(a, b)
    reference = simulate(load_scenario(OPEN_FIELD)).positions
    assert np.array_equal(a, reference)


def test_the_corridors_pass_by_autonomous_switching_over_real_processes(tmp_path):
    """Issue 15's done means: `swarm run scenarios/autonomous_corridors.toml --lockstep` (no
    pre-loaded switch) gives a record `swarm check --require-leader-end` accepts, never split,
    and it is bit for bit the in-process reference (range-finder readings on the wire included)."""
    scenario = str(ROOT / "scenarios" / "autonomous_corridors.toml")
    path = tmp_path / "autonomous_corridors.qsrec"
    done = run_swarm(["run", scenario, "--lockstep", "--record", str(path)], timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    checked = run_swarm(["check", str(path), "--require-leader-end"], timeout=300)
    assert checked.returncode == 0, checked.stdout[-3000:]
    record = read_record(path)
    report = _assert_good(record)
    assert report.counts["connectivity"] == 0 and report.measures["leader_reached_end_step"] is not None
    reference = simulate(load_scenario(scenario))
    assert np.array_equal(record.positions(), reference.positions)
    names = {n for step in reference.cost_names for n in step}
    assert "auto_line" in names and "amorphous" in names        # it did switch, both ways


def test_realtime_run_keeps_every_invariant(tmp_path):
    path = tmp_path / "rt.qsrec"
    # 200 periods: the leader needs 117 of its commands applied to reach its end, which leaves
    # room for a loaded machine's misses
    done = run_swarm(["run", OPEN_FIELD, "--steps", "200", "--dt", "0.04", "--record", str(path)])
    assert done.returncode == 0, done.stderr[-3000:]
    record = read_record(path)
    _assert_good(record, require_leader_end=True)
    s = record.summary
    assert s["reason"] == "completed" and s["steps"] == 200
    total = s["commands_applied"] + s["commands_missing"]
    assert total == 200 * record.n_robots
    # A loaded CI box misses a few; so does this VM when its host stalls a vCPU (a 5 ms sleep
    # here overshoots by 20-50 ms about once a second, benchmarks/noise.py): 0.8, not 1.
    assert s["commands_applied"] >= 0.8 * total, s
    # The answer window: every stretch is in the record, and the summary adds it up.
    timing = record.events["timing"]
    assert [e["step"] for e in timing] == list(range(1, 201))
    assert all(e["slip_s"] >= 0 and e["woke_s"] >= 0 and isinstance(e["refused"], list)
               for e in timing)
    assert s["real_time_factor"] == pytest.approx(8.0 / (8.0 + s["slipped_s"]))
    assert sum(len(e["refused"]) for e in timing) <= s["commands_stale"]
    # Robots on this machine share the world's clock: each latency splits into its parts.
    assert record.header["timing"]["answer_window"] == 0.75
    # The host's stalls are watched, and any hold is part of the stretch.
    assert record.header["timing"]["host_stalls"] in ("give-back", "record")
    assert record.header["timing"]["stall_watch"] in ("realtime", "normal")
    assert all(e["held_s"] >= 0 and e["stall_s"] >= 0 for e in timing)
    assert s["host_held_s"] == pytest.approx(sum(e["held_s"] for e in timing))
    assert s["slipped_s"] == pytest.approx(sum(e["slip_s"] + e["held_s"] for e in timing))
    assert all(j["same_clock"] for j in record.joins)
    nothing = [None] * record.n_robots          # a period in which no command came has no split
    parts = [(lat, out, back) for e in timing for lat, out, back
             in zip(e["latency_s"], e.get("out_s", nothing), e.get("back_s", nothing))
             if lat is not None]
    assert parts and all(out is not None and back is not None for _, out, back in parts)
    assert all(out >= 0 and back >= 0 and out + back <= lat + 1e-9 for lat, out, back in parts)
    # piped, `swarm run` prints the summary and no progress line
    assert "\r" not in done.stderr


def test_world_and_robots_run_apart(tmp_path, procs):
    from quietswarm.processes.ports import free_tcp_port
    port = free_tcp_port()
    path = tmp_path / "apart.qsrec"
    world = procs.start(["world", OPEN_FIELD, "--listen", f"tcp/127.0.0.1:{port}", "--lockstep",
                         "--steps", "60", "--record", str(path), "--prefix", "apart"])
    robots = [procs.start(["robot", "--connect", f"tcp/127.0.0.1:{port}", "--prefix", "apart"])
              for _ in range(6)]
    assert world.wait(timeout=90) == 0, world.stderr.read().decode()[-3000:]
    for r in robots:
        assert r.wait(timeout=30) == 0
    record = read_record(path)
    _assert_good(record, require_leader_end=False)
    assert len(record.steps) == 61


def test_ctrl_c_leaves_no_orphans_and_a_closed_record(tmp_path, procs):
    path = tmp_path / "int.qsrec"
    run = procs.start(["run", OPEN_FIELD, "--steps", "100000", "--record", str(path)])
    wait_until(lambda: recorded_steps(path) > 20, 60, "steps in the record")
    pids = [j["pid"] for j in read_record(path).joins]
    assert len(pids) == 6
    os.kill(run.pid, signal.SIGINT)
    assert run.wait(timeout=30) == 1     # interrupted is not a completed run
    record = read_record(path)
    assert record.summary is not None and record.summary["reason"] == "interrupted"
    assert not record.truncated
    wait_until(lambda: not any(pid_alive(p) for p in pids), 15, "robot processes to exit")


def test_every_scenario_runs_briefly_with_real_processes(tmp_path):
    """Each file in scenarios/ through `swarm run --lockstep` for a few steps (scale: 20 robots)."""
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        extra = ["--robots", "20"] if path.stem == "scale" else []
        record = tmp_path / f"{path.stem}.qsrec"
        done = run_swarm(["run", str(path), "--lockstep", "--steps", "3", "--record", str(record), *extra])
        assert done.returncode == 0, (path.name, done.stderr[-2000:])
        report = check_record(read_record(record))
        assert report.ok, (path.name, format_report(report))
