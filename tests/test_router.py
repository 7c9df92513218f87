"""`swarm router`: a robot host's Zenoh router between its robots and the world (loopback)."""

from __future__ import annotations

import signal

from quietswarm.analysis.invariants import check_record, format_report
from quietswarm.processes.ports import free_tcp_port
from swarm_contract.record import read_record
from tests.helpers import run_swarm, wait_until

OPEN_FIELD = "scenarios/open_field.toml"


def established_on(port: int) -> int:
    """TCP connections established to a local port (/proc/net/tcp: state 01)."""
    count = 0
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = open(table).read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            if state == "01" and int(local.rsplit(":", 1)[1], 16) == port:
                count += 1
    return count


def test_robots_behind_a_router_run_and_the_world_holds_one_connection(tmp_path, procs):
    world_port, router_port = free_tcp_port(), free_tcp_port()
    path = tmp_path / "routed.qsrec"
    world = procs.start(["world", OPEN_FIELD, "--listen", f"tcp/127.0.0.1:{world_port}", "--steps", "40",
                         "--lockstep", "--record", str(path), "--prefix", "routed"])
    router = procs.start(["router", "--listen", f"tcp/127.0.0.1:{router_port}",
                          "--connect", f"tcp/127.0.0.1:{world_port}"])
    robots = [procs.start(["robot", "--connect", f"tcp/127.0.0.1:{router_port}", "--prefix", "routed",
                           "--join-timeout", "30"]) for _ in range(6)]
    wait_until(lambda: path.exists() and read_record(path).joins and len(read_record(path).joins) == 6,
               60, "six robots to join through the router")
    assert established_on(world_port) == 1      # the router's, not one per robot
    assert world.wait(timeout=60) == 0, world.stderr.read().decode()[-2000:]
    for robot in robots:
        assert robot.wait(timeout=20) == 0          # the run ended: the stop came through
    record = read_record(path)
    report = check_record(record)
    assert report.ok, format_report(report)
    assert len(record.steps) == 41
    router.send_signal(signal.SIGTERM)
    assert router.wait(timeout=10) == 0
    said = router.stderr.read().decode()
    assert said.splitlines()[0] == (f"router: listening on tcp/127.0.0.1:{router_port}; "
                                    f"connecting to tcp/127.0.0.1:{world_port}")


def test_a_router_in_another_mode_is_refused_in_one_line():
    done = run_swarm(["router", "--mode", "client", "--connect", "tcp/127.0.0.1:1"], timeout=30)
    assert done.returncode == 2
    assert done.stderr.strip() == "swarm router: --mode client: a router's session is in router mode"
