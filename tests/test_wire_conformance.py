"""docs/wire.md is enough to write a robot: tests/independent_robot.py, written from that page
alone, joins a real world as real processes over real Zenoh on loopback, answers its scans,
leaves on the stop, and the record passes `swarm check`; also side by side with `swarm robot`
processes, with garbage on every scan key mid-run (both kinds of robot must ignore it)."""

from __future__ import annotations

import ast
import subprocess
import sys
import time

import msgpack

from swarm_contract.wire import WIRE_VERSION
from tests.helpers import ROOT, recorded_steps, run_swarm, wait_until

ROBOT = ROOT / "tests" / "independent_robot.py"
OPEN_FIELD = str(ROOT / "scenarios" / "open_field.toml")
N_ROBOTS = 6        # scenarios/open_field.toml lists six fixed positions
STEPS = 150


def _start_independent(procs, endpoint: str, prefix: str) -> subprocess.Popen:
    """Not a `swarm` command, so not procs.start; handed to the fixture to be killed likewise."""
    proc = subprocess.Popen([sys.executable, str(ROBOT), endpoint, prefix], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL, process_group=0)
    procs.procs.append(proc)
    return proc


def _start_world(procs, tmp_path, name: str, scenario: str = OPEN_FIELD):
    from quietswarm.processes.ports import free_tcp_port
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    record = tmp_path / f"{name}.qsrec"
    prefix = f"conformance-{name}-{time.monotonic_ns()}"     # no other run shares its keys
    world = procs.start(["world", scenario, "--listen", endpoint, "--record", str(record),
                         "--lockstep", "--steps", str(STEPS), "--prefix", prefix, "--quiet"])
    return world, endpoint, prefix, record


def _finish(world, robots) -> list[str]:
    """Every process exits 0 (the robots on the world's stop); returns the robots' stderr."""
    _, err = world.communicate(timeout=90)
    assert world.returncode == 0, err.decode()[-3000:]
    logs = []
    for robot in robots:
        _, robot_err = robot.communicate(timeout=30)
        logs.append(robot_err.decode())
        assert robot.returncode == 0, logs[-1][-3000:]
    return logs


def _entries(record) -> dict[str, list[dict]]:
    """The record's entries by type, read as docs/record-format.md gives it (msgpack maps one
    after another), not through our reader: the test leans on documents, not modules."""
    by_type: dict[str, list[dict]] = {}
    with open(record, "rb") as f:
        for entry in msgpack.Unpacker(f, raw=False):
            by_type.setdefault(entry["type"], []).append(entry)
    return by_type


def _check(record) -> dict[str, list[dict]]:
    done = run_swarm(["check", str(record)], timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr
    entries = _entries(record)
    summary = entries["summary"][0]
    assert len(entries["step"]) == STEPS + 1 and summary["reason"] == "completed"
    # Every period applied every robot's answer: none stale, none missing, nothing dropped.
    assert summary["commands_applied"] == N_ROBOTS * STEPS, summary
    assert summary["commands_stale"] == 0 and summary["dropped"] == {}, summary
    return entries


def test_the_robot_imports_none_of_our_code():
    tree = ast.parse(ROBOT.read_text())
    imported = {alias.name.split(".")[0] for node in ast.walk(tree)
                if isinstance(node, ast.Import) for alias in node.names}
    imported |= {node.module.split(".")[0] for node in ast.walk(tree)
                 if isinstance(node, ast.ImportFrom) and node.module}
    assert not imported & {"quietswarm", "swarm_contract", "robot_agent", "world_server",
                           "tests", "numpy"}, imported
    assert {"zenoh", "msgpack"} <= imported


def test_robots_written_from_the_page_alone_run_a_world(tmp_path, procs):
    world, endpoint, prefix, record = _start_world(procs, tmp_path, "alone")
    robots = [_start_independent(procs, endpoint, prefix) for _ in range(N_ROBOTS)]
    logs = _finish(world, robots)
    entries = _check(record)
    assert sorted(j["pid"] for j in entries["join"]) == sorted(r.pid for r in robots)
    assert sum("as the leader" in log for log in logs) == 1
    # They moved, and the leader walked toward its waypoint (+x) under the clamp.
    first, last = entries["step"][0]["positions"], entries["step"][-1]["positions"]
    leader = entries["header"][0]["leader"]
    assert last[leader][0] - first[leader][0] > 1.0
    assert all(a != b for a, b in zip(first, last))


def test_robots_written_from_the_page_take_range_finder_readings_in_their_stride(tmp_path, procs):
    """A scenario with beams (docs/wire.md 4.2): every welcome carries params.walls and every
    scan `ranges`, optional fields a robot written from the page accepts and may leave unused."""
    scenario = tmp_path / "open_field_beams.toml"
    scenario.write_text((ROOT / "scenarios" / "open_field.toml").read_text()
                        + "\n[rangefinder]\nbeams = 36\n")
    world, endpoint, prefix, record = _start_world(procs, tmp_path, "beams", str(scenario))
    robots = [_start_independent(procs, endpoint, prefix) for _ in range(N_ROBOTS)]
    _finish(world, robots)
    entries = _check(record)
    assert entries["header"][0]["scenario"]["rangefinder"]["beams"] == 36


def _garbage(slot: int) -> list[bytes]:
    """Scans no robot may act on: each breaks one rule of docs/wire.md section 3. All claim
    seq 10**9: a robot that acted on one would take every real scan after it for an old one,
    stop answering, and the run's counts would show it."""
    good = {"v": WIRE_VERSION, "type": "scan", "slot": slot, "seq": 10**9, "t_s": 0.0,
            "points": [[1.0, 2.0]], "fix": [0.0, 0.0]}
    pack = lambda **change: msgpack.packb({**good, **change}, use_bin_type=True)
    return [b"\xc1 not msgpack", pack(v=WIRE_VERSION + 1), pack(extra=1), pack(seq=1.0),
            pack(points=[[1.0, 2.0, 3.0]]), pack(fix=[float("nan"), 0.0]),
            msgpack.packb([1, 2, 3])]


def _try_open(zenoh, config):
    try:
        return zenoh.open(config)
    except zenoh.ZError:      # the world is not listening yet
        return None


def test_independent_and_ordinary_robots_share_a_run_and_ignore_garbage(tmp_path, procs):
    import zenoh
    world, endpoint, prefix, record = _start_world(procs, tmp_path, "mixed")
    robots = [_start_independent(procs, endpoint, prefix) for _ in range(N_ROBOTS // 2)]
    robots += [procs.start(["robot", "--connect", endpoint, "--prefix", prefix])
               for _ in range(N_ROBOTS - N_ROBOTS // 2)]
    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", f'["{endpoint}"]')
    config.insert_json5("scouting/multicast/enabled", "false")
    session = wait_until(lambda: _try_open(zenoh, config), 30, "a session with the world")
    try:
        # Garbage on every scan key, round after round, until half the run is recorded: some
        # lands before the robots subscribe (lost), the rest while they answer real scans.
        deadline = time.monotonic() + 60
        while recorded_steps(record) < STEPS // 2 and world.poll() is None:
            assert time.monotonic() < deadline, "the run did not get half way"
            for slot in range(N_ROBOTS):
                for payload in _garbage(slot):
                    session.put(f"{prefix}/slot/{slot}/scan", payload)
            time.sleep(0.01)
    finally:
        session.close()
    logs = _finish(world, robots)
    _check(record)
    # The garbage reached the independent robots while they ran (so the run shows it was ignored).
    for log in logs[: N_ROBOTS // 2]:
        assert "dropped scans" in log and "malformed" in log, log[-2000:]
