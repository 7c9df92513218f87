"""docs/wire.md is enough to write a robot: tests/independent_robot.py, written from that page
alone, joins a real world as real processes over real Zenoh on loopback, answers its scans,
leaves on the stop, and the record passes `swarm check`; also side by side with `swarm robot`
processes, with garbage on every scan key mid-run (both kinds of robot must ignore it)."""

from __future__ import annotations

import ast
import os
import signal
import subprocess
import sys
import time

import msgpack
import pytest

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


def _start_world(procs, tmp_path, name: str, scenario: str = OPEN_FIELD, clock: tuple[str, ...] = ("--lockstep",),
                 steps: int = STEPS):
    from quietswarm.processes.ports import free_tcp_port
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    record = tmp_path / f"{name}.qsrec"
    prefix = f"conformance-{name}-{time.monotonic_ns()}"     # no other run shares its keys
    world = procs.start(["world", scenario, "--listen", endpoint, "--record", str(record),
                         *clock, "--steps", str(steps), "--prefix", prefix, "--quiet"])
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


# ---------------------------------------------------------------- the page's mends (issue 24)

def _client(zenoh, endpoint: str, config=None):
    config = config or zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", f'["{endpoint}"]')
    config.insert_json5("scouting/multicast/enabled", "false")
    return wait_until(lambda: _try_open(zenoh, config), 30, "a session with the world")


def _ask(session, prefix: str, zid: str, claim) -> dict:
    """One join as docs/wire.md section 4 writes it; the reply's map (a welcome or a refusal)."""
    request = msgpack.packb({"v": WIRE_VERSION, "type": "join", "pid": 4242, "host": "conformance",
                             "zid": zid, "boot_id": "", "claim": claim}, use_bin_type=True)
    for _ in range(100):        # the world sees our token a moment after we declare it
        for reply in session.get(f"{prefix}/join", payload=request, timeout=5.0):
            if reply.ok is not None:
                answer = msgpack.unpackb(reply.ok.payload.to_bytes(), raw=False)
                if answer.get("reason") != "declare your liveliness token before joining":
                    return answer
        time.sleep(0.05)
    raise AssertionError("the world never saw our token")


def test_a_claim_on_the_open_bus_is_ignored(tmp_path, procs):
    """Section 7: on the open bus a well-formed claim changes nothing; the zid names the holder."""
    import zenoh
    world, endpoint, prefix, _ = _start_world(procs, tmp_path, "claim")
    session = _client(zenoh, endpoint)
    try:
        zid = str(session.info.zid())
        token = session.liveliness().declare_token(f"{prefix}/robot/alive/{zid}")
        first = _ask(session, prefix, zid, {"slot": 4, "lease": 123})       # a slot we do not hold
        assert first["type"] == "welcome" and first["slot"] == 0, first     # the lowest free one
        again = _ask(session, prefix, zid, {"slot": 0, "lease": first["lease"] ^ 1})    # a wrong lease
        assert (again["slot"], again["lease"]) == (first["slot"], first["lease"])
        plain = _ask(session, prefix, zid, None)
        assert (plain["slot"], plain["lease"]) == (first["slot"], first["lease"])
        token.undeclare()
    finally:
        session.close()
    assert world.poll() is None         # nothing of it troubled the world


def test_a_locked_join_is_not_read_for_its_zid(tmp_path, procs):
    """Section 11: on the locked bus the world reads no zid; the tenancy's user names the holder."""
    import zenoh
    from quietswarm.processes.ports import free_tcp_port
    material = tmp_path / "material"
    assert run_swarm(["secure", "init", str(material)]).returncode == 0
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    prefix = f"conformance-locked-{time.monotonic_ns()}"
    procs.start(["world", OPEN_FIELD, "--secure", str(material), "--listen", endpoint, "--prefix", prefix,
                 "--record", str(tmp_path / "locked.qsrec"), "--steps", "10", "--quiet"])
    session = _client(zenoh, endpoint, zenoh.Config.from_file(str(material / "robot.json5")))
    try:
        welcomes = [_ask(session, prefix, zid, None) for zid in ("not-a-session-id", str(session.info.zid()))]
    finally:
        session.close()
    # Two newcomer asks, two reservations: neither zid was looked up, neither token was needed.
    assert [w["type"] for w in welcomes] == ["welcome", "welcome"], welcomes
    assert [w["credential"]["user"] for w in welcomes] == ["slot-0-0", "slot-1-0"]


def _slots_of(record) -> dict[int, list[dict]]:
    """pid -> its joins, from the record as docs/record-format.md gives it."""
    joins: dict[int, list[dict]] = {}
    for join in _entries(record).get("join", []):
        joins.setdefault(join["pid"], []).append(join)
    return joins


@pytest.mark.slow
def test_a_stall_costs_one_answer_and_a_lapsed_link_asks_in_the_same_session(tmp_path, procs):
    """Sections 5 (step 8) and 9, in real time: robot A stopped 1.5 s (under Zenoh's lease) answers
    only the newest of the scans queued meanwhile; robot B stopped 12.5 s (past it) sees the
    world's token go and come back, asks in the same session (the same zid) and takes a slot."""
    world, endpoint, prefix, record = _start_world(procs, tmp_path, "stall", clock=["--dt", "0.05"],
                                                   steps=700)
    robots = [_start_independent(procs, endpoint, prefix) for _ in range(N_ROBOTS)]
    wait_until(lambda: recorded_steps(record) > 40, 60, "the run under way")
    a, b = robots[0], robots[1]
    os.kill(a.pid, signal.SIGSTOP)
    time.sleep(1.5)
    os.kill(a.pid, signal.SIGCONT)
    os.kill(b.pid, signal.SIGSTOP)
    time.sleep(12.5)
    os.kill(b.pid, signal.SIGCONT)
    logs = _finish(world, robots)
    entries = _entries(record)
    joins = _slots_of(record)
    slot_a = joins[a.pid][0]["slot"]
    refused_a = [row for e in entries["timing"] for row in e["refused"] if row[0] == slot_a]
    # 1.5 s is 30 periods of scans queued; answering each would have had ~30 refused.
    print(f"robot A, 1.5 s stopped: {len(refused_a)} answers refused as stale; robot B: "
          f"{[line for line in logs[1].splitlines() if 'came back' in line or 'vacated' in line]}")
    assert len(refused_a) <= 5, refused_a
    assert "backlog" in logs[0], logs[0][-2000:]
    assert "came back" in logs[1], logs[1][-2000:]
    first, again = joins[b.pid]
    assert again["zid"] == first["zid"] and again["t"] > first["t"]     # one session throughout
    assert [e["slot"] for e in entries.get("leave", [])] == [first["slot"]]
    done = run_swarm(["check", str(record)], timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr


def test_the_pages_tie_break_is_the_reference_robots():
    """Section 4.1: equally far (or near) points: the lexicographically smallest coordinates."""
    from robot_agent.costs import LineCost, MaxDistanceCost
    tied = [(3.0, 4.0), (-4.0, 3.0), (4.0, -3.0), (-3.0, -4.0)]       # all at 5
    for order in (tied, tied[::-1], tied[1:] + tied[:1]):
        gradient = MaxDistanceCost().gradient(order)                    # -u(x_far)
        assert gradient == (4.0 / 5.0, -3.0 / 5.0)                      # x_far = (-4, 3)
        line = LineCost(d1=1.0, beta=0.0, direction=(0.0, 1.0))         # ahead: y >= 0
        assert order[line.target_index(order)] == (-4.0, 3.0)


def test_the_pages_robust_clamp_is_the_reference_robots():
    """Section 8's table of b_k(u), with the dm/2 cap, against robust_max_step_length."""
    import math
    import random
    from robot_agent.constraints import robust_max_step_length
    rng = random.Random(24)
    for _ in range(2000):
        dm, dr, e = rng.uniform(5, 30), rng.uniform(0, 1), rng.uniform(0, 20)
        points = [(rng.uniform(-dm, dm), rng.uniform(-dm, dm)) for _ in range(rng.randrange(0, 6))]
        phi = rng.uniform(0, 2 * math.pi)
        u = (math.cos(phi), math.sin(phi))
        bounds = [dm / 2]
        for x, y in points:
            r = math.hypot(x, y)
            a = math.degrees(math.acos(max(-1.0, min(1.0, (u[0] * x + u[1] * y) / r))))
            if a >= 90:
                bounds.append((dm - r) / 2)
            elif a + e >= 90:
                bounds.append(min((dm - r) / 2, r * math.cos(math.radians(a))))
            else:
                bounds.append((r - dr) * math.cos(math.radians(a + e)))
        assert math.isclose(robust_max_step_length(u, points, dm, dr, e), max(0.0, min(bounds)),
                            rel_tol=1e-9, abs_tol=1e-9)
