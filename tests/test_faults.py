"""Faults: seeded decisions, the world surviving garbage, a killed world's record, a campaign."""

from __future__ import annotations

import os
import signal
import time

import msgpack
import numpy as np
import pytest
import zenoh

from quietswarm.analysis.invariants import check_record, format_report
from quietswarm.processes.supervisor import processes_mentioning
from swarm_contract.faults import Delay, FaultDice, FaultSpec, parse_faults
from swarm_contract.keys import Keys
from swarm_contract.record import read_record
from swarm_contract.specs import SpecError
from swarm_contract.wire import WIRE_VERSION
from swarm_runtime.zenoh_session import ZenohArgs, open_session
from tests.helpers import ROOT, pid_alive, recorded_joins, recorded_steps, run_swarm, wait_until
from world_server.netfaults import NetworkFaults

OPEN_FIELD = str(ROOT / "scenarios" / "open_field.toml")


def test_fault_dice_is_seeded_and_order_free():
    a, b, c = FaultDice(7), FaultDice(7), FaultDice(8)
    draws = [(ch, s, q) for ch in ("scan", "command") for s in range(5) for q in range(50)]
    forward = [a.uniform(*d) for d in draws]
    backward = [b.uniform(*d) for d in reversed(draws)][::-1]
    assert forward == backward
    assert forward != [c.uniform(*d) for d in draws]
    assert all(0.0 <= u < 1.0 for u in forward)


def test_fault_rates_follow_their_probabilities():
    events = []
    spec = FaultSpec(drop_scan=0.2, delay_command=Delay(0.5, 0.01, 0.02), duplicate=0.1)
    faults = NetworkFaults(spec, seed=3, dt_s=0.05, report=events.append)
    try:
        fates = [faults.fate("scan", s, q) for s in range(10) for q in range(400)]
        dropped = sum(1 for f in fates if not f) / len(fates)
        assert 0.17 < dropped < 0.23
        doubled = sum(1 for f in fates if len(f) == 2) / len(fates)
        assert 0.07 < doubled < 0.11      # 0.1 of the 0.8 not dropped
        delays = [faults.fate("command", s, q) for s in range(10) for q in range(400)]
        delayed = [f[0] for f in delays if f and f[0] > 0]
        assert 0.45 < len(delayed) / len(delays) < 0.55
        assert all(0.01 <= d <= 0.02 + 0.05 * 1.5 for d in delayed)
        assert len(events) == faults.injected["drop_scan"] + sum(
            v for k, v in faults.injected.items() if k != "drop_scan")
    finally:
        faults.close()


@pytest.mark.parametrize("table, message", [
    ({"drop_scan": 1.5}, "faults.drop_scan"),
    ({"crash": [{"step": 3, "slot": 99}]}, "faults.crash[0].slot"),
    ({"pause": [{"step": 5, "slot": 1, "resume_step": 2}]}, "faults.pause[0].resume_step"),
    ({"late": [{"step": 5, "count": 6}]}, "faults.late"),
    ({"delay_scan": {"max_s": 0.1, "min_s": 0.2}}, "faults.delay_scan"),
    ({"dropscan": 0.1}, "faults.dropscan: unknown key"),
])
def test_bad_fault_tables_name_the_key(table, message):
    with pytest.raises(SpecError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_faults(table, n_robots=6)


def test_bad_fault_flag_is_one_line_and_status_2(tmp_path):
    done = run_swarm(["run", OPEN_FIELD, "--pause", "2@50", "--record", str(tmp_path / "x.qsrec")])
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "--pause" in done.stderr
    assert not (tmp_path / "x.qsrec").exists()


def test_an_unwritable_record_is_one_line_and_status_2(tmp_path):
    done = run_swarm(["run", OPEN_FIELD, "--steps", "5", "--record", str(tmp_path)])
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "cannot write the record" in done.stderr
    # a campaign's report is found unwritable before the first run, not after the last
    done = run_swarm(["faults", OPEN_FIELD, "--runs", "50", "--report", str(tmp_path / "no" / "r.md")],
                     timeout=30)
    assert done.returncode == 2 and done.stderr.strip().count("\n") == 0, done.stderr
    assert "r.md" in done.stderr


def test_garbage_on_command_keys_is_counted_and_the_run_goes_on(tmp_path, procs):
    from quietswarm.processes.ports import free_tcp_port
    port = free_tcp_port()
    path = tmp_path / "garbage.qsrec"
    run = procs.start(["run", OPEN_FIELD, "--listen", f"tcp/127.0.0.1:{port}", "--steps", "100000",
                       "--dt", "0.05", "--record", str(path), "--prefix", "garbage"])
    wait_until(lambda: recorded_steps(path) > 5, 60, "the run to start")
    keys = Keys("garbage")
    session = open_session(ZenohArgs("client", (f"tcp/127.0.0.1:{port}",)))
    try:
        pack = lambda obj: msgpack.packb(obj, use_bin_type=True)
        good = {"v": WIRE_VERSION, "type": "cmd", "slot": 0, "lease": 1, "seq": 1, "step": [0.1, 0.0],
                "compute_s": 0.0, "heard_at": 0.0, "sent_at": 0.0}
        garbage = [
            b"\xc1\xc1not msgpack", pack([1, 2, 3]), pack({**good, "v": 99}), pack({**good, "type": "scan"}),
            pack({k: v for k, v in good.items() if k != "step"}), pack({**good, "extra": 1}),
            pack({**good, "step": "fast"}), pack({**good, "step": [float("nan"), 0.0]}),
            pack({**good, "step": [float("inf"), 0.0]}), pack({**good, "step": list(range(20000))}),
            b"\x00" * (2 << 20), pack({**good, "slot": 1}),          # slot 1 on slot 0's key
            pack(good),                                             # a forged lease
            pack({**good, "seq": 10**9}),
        ]
        for _ in range(3):
            for payload in garbage:     # blocking, so that no payload is dropped on the way
                session.put(keys.cmd(0), payload, congestion_control=zenoh.CongestionControl.BLOCK)
        session.put("garbage/slot/notanumber/cmd", b"junk")
        time.sleep(1.0)
    finally:
        session.close()
    steps_before = len(read_record(path).steps)
    wait_until(lambda: len(read_record(path).steps) > steps_before + 10, 30, "the run to go on")
    os.kill(run.pid, signal.SIGINT)
    run.wait(timeout=30)
    record = read_record(path)
    dropped = record.summary["dropped"]
    for kind in ("undecodable", "version", "type", "field", "non_finite", "too_large",
                 "wrong_slot", "wrong_lease"):
        assert dropped.get(kind, 0) >= 1, (kind, dropped)
    report = check_record(record)
    assert report.ok, format_report(report)


def test_a_killed_world_leaves_a_record_that_reads_to_its_last_step(tmp_path):
    path = tmp_path / "killed.qsrec"
    done = run_swarm(["run", OPEN_FIELD, "--dt", "0.03", "--steps", "80", "--kill-world", "25",
                      "--record", str(path)])
    assert done.returncode == -signal.SIGKILL
    record = read_record(path)
    assert record.summary is None
    assert [s["step"] for s in record.steps] == list(range(26))
    assert check_record(record).ok
    pids = [j["pid"] for j in record.joins]
    wait_until(lambda: not any(pid_alive(p) for p in pids), 20, "robots of the killed world to exit")


def test_robots_started_by_hand_give_up_on_a_world_killed_under_them(tmp_path, procs):
    # Robots that came to a world already up never saw its liveliness token arrive, and Zenoh
    # tells them nothing when a router dies with a token they never saw: killed, the world
    # leaves them only silence. Each ends once no world has answered it for its join timeout,
    # as a robot that never found a world would.
    from quietswarm.processes.ports import free_tcp_port
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    path = tmp_path / "gone.qsrec"
    world = procs.start(["world", OPEN_FIELD, "--listen", endpoint, "--steps", "100000", "--dt", "0.05",
                         "--record", str(path), "--prefix", "gone"])
    wait_until(lambda: _token_is_up(endpoint, Keys("gone").world_alive), 30, "the world's token")
    robots = [procs.start(["robot", "--connect", endpoint, "--prefix", "gone", "--join-timeout", "10"])
              for _ in range(6)]
    wait_until(lambda: recorded_steps(path) > 10, 60, "the run to start")
    os.kill(world.pid, signal.SIGKILL)
    for robot in robots:
        assert robot.wait(timeout=45) == 4, robot.stderr.read().decode()[-2000:]   # EXIT_NO_WORLD
    said = robots[0].stderr.read().decode()
    assert "no world has answered for 10 s; giving up" in said, said[-2000:]


def test_robots_that_joined_a_world_killed_before_its_first_scan_give_up_too(tmp_path, procs):
    # Three of the six robots the world waits for: it is killed before scan 0, and its robots
    # have had nothing but their welcome. That quiet counts once it has lasted their join
    # timeout; then they ask, no world answers, and they end.
    from quietswarm.processes.ports import free_tcp_port
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    path = tmp_path / "unstarted.qsrec"
    world = procs.start(["world", OPEN_FIELD, "--listen", endpoint, "--record", str(path),
                         "--prefix", "unstarted"])
    wait_until(lambda: _token_is_up(endpoint, Keys("unstarted").world_alive), 30, "the world's token")
    robots = [procs.start(["robot", "--connect", endpoint, "--prefix", "unstarted", "--join-timeout", "5"])
              for _ in range(3)]
    wait_until(lambda: recorded_joins(path) == 3, 30, "three robots to join")
    os.kill(world.pid, signal.SIGKILL)
    for robot in robots:
        assert robot.wait(timeout=45) == 4, robot.stderr.read().decode()[-2000:]   # EXIT_NO_WORLD


def _token_is_up(endpoint: str, key: str) -> bool:
    try:
        session = open_session(ZenohArgs("client", (endpoint,)))
    except ConnectionError:
        return False
    try:
        return any(reply.ok is not None for reply in session.liveliness().get(key, timeout=2.0))
    finally:
        session.close()


def test_sigterm_during_a_faulty_run_leaves_no_orphans(tmp_path, procs):
    path = tmp_path / "term.qsrec"
    run = procs.start(["run", OPEN_FIELD, "--steps", "100000", "--dt", "0.03", "--record", str(path),
                       "--pause", "1@10-100000", "--drop-scan", "0.2"])
    wait_until(lambda: recorded_steps(path) > 20, 60, "steps")
    pids = [j["pid"] for j in read_record(path).joins]
    os.kill(run.pid, signal.SIGTERM)
    run.wait(timeout=40)
    assert read_record(path).summary["reason"] == "interrupted"
    wait_until(lambda: not any(pid_alive(p) for p in pids), 20, "robot processes to exit")


def test_a_small_campaign_finds_no_violation():
    done = run_swarm(["faults", OPEN_FIELD, "--runs", "5", "--seed", "500", "--steps", "50"],
                     timeout=400)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert "0 failed runs" in done.stdout
    assert "| connectivity | 0 |" in done.stdout


def test_a_world_killed_while_a_robot_is_paused_leaves_no_process(tmp_path):
    # A stopped robot holds a SIGTERM until continued, and the world that would have continued
    # it is dead: the spawner must continue it, and Linux kill it if the spawner is gone too.
    prefix = f"orphans{os.getpid()}"
    done = run_swarm(["run", OPEN_FIELD, "--steps", "60", "--dt", "0.03", "--pause", "1@10-50",
                      "--kill-world", "20", "--prefix", prefix, "--record", str(tmp_path / "k.qsrec")],
                     timeout=60)
    assert done.returncode == -signal.SIGKILL, done.stderr[-2000:]
    wait_until(lambda: not processes_mentioning(prefix), 30, "every robot process of the killed run to end")


@pytest.mark.parametrize("clock", [[], ["--free-running"]], ids=["world_clock", "free_running"])
def test_a_robot_paused_past_the_lease_rejoins(tmp_path, clock):
    # 12.5 s stopped: Zenoh's lease (10 s) runs out, the world sees the robot leave and frees
    # its slot; continued, the robot hears no scan, asks, and joins again from the same process.
    path = tmp_path / "pause.qsrec"
    done = run_swarm(["run", OPEN_FIELD, "--steps", "450", "--dt", "0.05", "--pause", "2@10-260",
                      "--record", str(path), *clock])
    assert done.returncode == 0, done.stderr[-3000:]
    record = read_record(path)
    assert [e["slot"] for e in record.events["leave"]] == [2]
    first, again = [j for j in record.joins if j["slot"] == 2]
    assert again["pid"] == first["pid"] and again["t"] > record.events["leave"][0]["t"]
    applied = np.array(record.applied())
    # Counted from its first command after the pause: rejoining takes seconds (its old session
    # closed, a fresh one asks for a slot), and a loaded machine takes longer.
    back = 260 + int(np.argmax(applied[260:, 2]))
    assert applied[back, 2] and back < 350, back
    # Free running, a robot's own clock drifts and jitters against the world's periods.
    share = applied[back + 10:, 2].mean()
    assert share > (0.5 if clock else 0.8), share
    # On one machine every latency splits into the scan's way out, the robot's compute and the
    # way back; free running, the robot's hold of the scan until its tick is the rest.
    nothing = [None] * record.n_robots          # a period in which no command came has no split
    parts = [(lat, out, cpu, back) for e in record.events["timing"] for lat, out, cpu, back
             in zip(e["latency_s"], e.get("out_s", nothing), e["compute_s"],
                    e.get("back_s", nothing)) if lat is not None]
    assert len(parts) > 1000 and all(None not in p for p in parts)
    assert all(out >= 0 and back >= 0 and cpu >= 0 for _, out, cpu, back in parts)
    assert all(out + cpu + back <= lat + 1e-6 for lat, out, cpu, back in parts)
    report = check_record(record)
    assert report.ok, format_report(report)
