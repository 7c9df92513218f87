"""`swarm robot --fleet`: robots that stay up between runs (a Kubernetes Deployment's replicas)
join one world after another, idle while none is there, and end on SIGTERM with status 0."""

from __future__ import annotations

import os
import signal
import time

from quietswarm.analysis.invariants import check_record, format_report
from quietswarm.processes.ports import free_tcp_port
from robot_agent.fleet import IDLE_FIRST_S, IDLE_MAX_S, REFUSED_WAIT_S, next_wait
from robot_agent.robot_process import EXIT_NO_SLOT, EXIT_NO_WORLD, EXIT_OK, EXIT_REFUSED
from swarm_contract.record import read_record
from tests.helpers import pid_alive

OPEN_FIELD = "scenarios/open_field.toml"


def test_the_wait_between_lives_grows_while_nothing_answers_and_is_short_after_a_run():
    waits = [0.0]
    for _ in range(6):
        waits.append(next_wait(EXIT_NO_WORLD, waits[-1]))
    assert waits[1] == IDLE_FIRST_S and waits[-1] == IDLE_MAX_S
    assert waits == sorted(waits)
    assert next_wait(EXIT_OK, IDLE_MAX_S) == IDLE_FIRST_S
    assert next_wait(EXIT_NO_SLOT, 1.0) == 2.0
    assert next_wait(EXIT_REFUSED, 0.0) == REFUSED_WAIT_S


def _cpu_s(pid: int) -> float:
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_a_fleet_idles_joins_two_worlds_in_turn_and_ends_on_sigterm(tmp_path, procs):
    port = free_tcp_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    # A join timeout far shorter than the idle time: every life ends with no world, and the
    # fleet must still be up, and cheap, when the first world comes.
    robots = [procs.start(["robot", "--fleet", "--connect", endpoint, "--join-timeout", "1",
                           "--prefix", "fleet"]) for _ in range(6)]
    time.sleep(4.0)
    assert all(r.poll() is None for r in robots), "a fleet robot ended with no world"
    idle_cpu = max(_cpu_s(r.pid) for r in robots)
    records = []
    for run in range(2):
        path = tmp_path / f"run{run}.qsrec"
        world = procs.start(["world", OPEN_FIELD, "--listen", endpoint, "--lockstep", "--steps", "30",
                             "--record", str(path), "--prefix", "fleet"])
        assert world.wait(timeout=90) == 0, world.stderr.read().decode()[-3000:]
        records.append(read_record(path))
    for record in records:
        report = check_record(record)
        assert report.ok, format_report(report)
    # the same six processes held the six slots of both runs
    pids = [sorted(j["pid"] for j in record.joins) for record in records]
    assert pids[0] == pids[1] == sorted(r.pid for r in robots)
    assert all(r.poll() is None for r in robots), "a fleet robot ended between runs"
    for r in robots:
        os.kill(r.pid, signal.SIGTERM)
    assert [r.wait(timeout=20) for r in robots] == [0] * 6
    assert not any(pid_alive(r.pid) for r in robots)
    # idling (a TCP connect now and then, a few lines each join timeout) costs little: the first
    # 4 s of six robots, imports included, took under 3 s of CPU each
    assert idle_cpu < 3.0, idle_cpu
