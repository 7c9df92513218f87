"""Supervising robot processes on this machine, the way ros2 launch does it.

Robots are forked by a small spawner process in a session of its own that has the robot's code
imported and no Zenoh session open (`quietswarm/processes/spawner.py` says why: a robot then starts in a
few ms of CPU, and the scheduler's autogroups keep the world's share of the CPU). Nothing is
ever forked with a Zenoh session in it. A Ctrl-C on the terminal reaches the supervisor only,
so shutdown stays in our hands: wait for robots to leave by themselves, then SIGINT, then
SIGTERM, then SIGKILL, each with a timeout. Every line a robot prints is prefixed with its slot
(or its pid until it has one).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
from typing import TextIO
from collections.abc import Callable, Sequence

_TAGGED = re.compile(r"^\[(\d+)\] ?(.*)$")


def end_spawner(spawner: subprocess.Popen, timeout_s: float) -> None:
    """Close a spawner's input (it then reaps its children and exits); kill it if it has not
    exited within ``timeout_s``."""
    try:
        if spawner.stdin is not None:
            spawner.stdin.close()
    except OSError:
        pass
    try:
        spawner.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        spawner.kill()
        spawner.wait()


def processes_mentioning(text: str) -> list[int]:
    """Pids of this machine's processes whose command line contains ``text`` (a run's unique
    key prefix, say): what a run that ended must not leave behind."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit() and int(entry) != os.getpid():
            try:
                with open(f"/proc/{entry}/cmdline", "rb") as f:
                    if text.encode() in f.read():
                        found.append(int(entry))
            except OSError:     # ended while we looked
                pass
    return found


class RobotFleet:
    def __init__(self, argv: Sequence[str], label_for_pid: Callable[[int], str],
                 out: TextIO | None = None, remove_at_end: str | None = None,
                 launcher: Sequence[str] = ()):
        self.argv = list(argv)              # one robot's arguments, as for `python -m robot_agent`
        # a folder the spawner removes once its robots are gone, however the run ends
        self._remove = ["--remove-at-end", remove_at_end] if remove_at_end else []
        # A command that runs the spawner elsewhere and execs it (so its pid is the one we
        # started): `ip netns exec NS`, as the deployment demos do for a host of robots.
        self.launcher = list(launcher)
        self.label_for_pid = label_for_pid
        self.out = out if out is not None else sys.stderr
        self.pids: list[int] = []
        self.exits: dict[int, int] = {}
        self._cond = threading.Condition()
        self._spawner: subprocess.Popen | None = None
        self._threads: list[threading.Thread] = []

    def start(self, count: int) -> None:
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self._spawner = subprocess.Popen(
            [*self.launcher, sys.executable, "-m", "quietswarm.processes.spawner", str(os.getpid()),
             str(count), *self._remove, *self.argv],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
            start_new_session=True, text=True, bufsize=1)
        for target in (self._read_reports, self._read_output):
            thread = threading.Thread(target=target, daemon=True)
            thread.start()
            self._threads.append(thread)

    def _pipe(self, name: str) -> TextIO:
        """The started spawner's stdin, stdout or stderr (all three are pipes)."""
        pipe = getattr(self._spawner, name, None)
        assert pipe is not None, "the spawner is not started"
        return pipe

    def _read_reports(self) -> None:
        for line in self._pipe("stdout"):
            words = line.split()
            with self._cond:
                if words[:1] == ["pid"]:
                    self.pids.append(int(words[1]))
                elif words[:1] == ["exit"]:
                    self.exits[int(words[1])] = int(words[2])
                self._cond.notify_all()

    def _read_output(self) -> None:
        for line in self._pipe("stderr"):
            line = line.rstrip("\n")
            tagged = _TAGGED.match(line)
            if tagged:
                label, line = self.label_for_pid(int(tagged.group(1))), tagged.group(2)
            else:
                label = "robots"
            print(f"[{label}] {line}", file=self.out, flush=True)

    def spawn(self, timeout_s: float = 10.0) -> int | None:
        """Start one more robot; its pid, or None if the spawner did not answer."""
        with self._cond:
            before = len(self.pids)
            self._pipe("stdin").write("spawn\n")
            self._pipe("stdin").flush()
            if not self._cond.wait_for(lambda: len(self.pids) > before, timeout=timeout_s):
                return None
            return self.pids[before]

    def alive(self) -> list[int]:
        with self._cond:
            return [p for p in self.pids if p not in self.exits]

    def signal_all(self, sig: int) -> None:
        for pid in self.alive():
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass

    def wait_all(self, timeout_s: float) -> bool:
        with self._cond:
            return self._cond.wait_for(lambda: all(p in self.exits for p in self.pids),
                                       timeout=timeout_s)

    def stop(self, grace_s: float = 5.0, step_s: float = 3.0) -> dict[int, int]:
        """Let robots leave on their own, then escalate; returns pid -> exit status."""
        if self._spawner is None:
            return {}
        if not self.wait_all(grace_s):
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
                self.signal_all(sig)
                if self.wait_all(step_s):
                    break
        end_spawner(self._spawner, step_s)
        for thread in self._threads:
            thread.join(timeout=2.0)
        with self._cond:
            return dict(self.exits)
