"""The robot spawner (quietswarm/processes/spawner.py), as real processes: its line protocol, the exit
codes of the robots it forks, and its behaviour with a closed or unusable stdin.

No world runs here: each forked robot tries to reach a port nobody listens on and gives up
after its join deadline with EXIT_NO_WORLD, which is what the spawner must report.
"""

from __future__ import annotations

import os
import subprocess
import sys

from quietswarm.processes.ports import free_tcp_port
from robot_agent.robot_process import EXIT_NO_WORLD
from swarm_contract.keys import DEFAULT_PREFIX
from tests.helpers import ROOT


def _robot_args() -> list[str]:
    return ["--connect", f"tcp/127.0.0.1:{free_tcp_port()}", "--prefix", DEFAULT_PREFIX,
            "--join-timeout", "0.5"]


def _spawner(count: int, stdin) -> subprocess.Popen:
    # The spawner checks that its parent is who the first argument says: a shell in between
    # would fail that check, so it is started directly, with our pid.
    return subprocess.Popen([sys.executable, "-m", "quietswarm.processes.spawner", str(os.getpid()), str(count),
                             *_robot_args()], cwd=ROOT, stdin=stdin, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _reports(stdout: str) -> tuple[list[int], dict[int, int]]:
    pids, exits = [], {}
    for line in stdout.splitlines():
        words = line.split()
        if words[0] == "pid":
            pids.append(int(words[1]))
        elif words[0] == "exit":
            exits[int(words[1])] = int(words[2])
    return pids, exits


def test_spawner_reports_each_fork_and_its_exit_then_ends():
    proc = _spawner(2, subprocess.PIPE)
    out, err = proc.communicate("spawn\n", timeout=60)     # one more, then end of input
    assert proc.returncode == 0, err[-2000:]
    pids, exits = _reports(out)
    assert len(pids) == 3 and len(set(pids)) == 3
    assert exits == {pid: EXIT_NO_WORLD for pid in pids}
    # every robot line is tagged with its pid and comes whole (one write per line)
    for line in err.splitlines():
        assert line.startswith("["), line


def test_spawner_with_dev_null_stdin_still_waits_for_its_robots():
    with open(os.devnull) as devnull:
        proc = _spawner(1, devnull)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err[-2000:]
    pids, exits = _reports(out)
    assert len(pids) == 1 and exits == {pids[0]: EXIT_NO_WORLD}


def test_spawner_refuses_a_wrong_parent():
    proc = subprocess.run([sys.executable, "-m", "quietswarm.processes.spawner", "1", "1", *_robot_args()],
                          cwd=ROOT, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 4 and "pid" not in proc.stdout
