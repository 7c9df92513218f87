"""Supervising robot processes on this machine, the way ros2 launch does it.

Robots are started with fork+exec (subprocess: no Python runs between the two, so no Zenoh
session or thread is ever copied into a child) in one process group of their own, so a Ctrl-C
on the terminal reaches the supervisor only and shutdown stays in our hands: wait for robots to
leave by themselves, then SIGINT, then SIGTERM, then SIGKILL, each with a timeout. Every line a
child prints is prefixed with its slot (or its pid until it has one).
"""

from __future__ import annotations

import os
import selectors
import signal
import subprocess
import sys
import threading
import time
from typing import Callable, Sequence, TextIO


class RobotFleet:
    def __init__(self, argv: Sequence[str], label_for_pid: Callable[[int], str],
                 out: TextIO | None = None):
        self.argv = list(argv)              # the command of one robot process
        self.label_for_pid = label_for_pid
        self.out = out if out is not None else sys.stderr
        self.procs: list[subprocess.Popen] = []
        self._pgid: int | None = None
        self._selector = selectors.DefaultSelector()
        self._pump: threading.Thread | None = None
        self._lock = threading.Lock()
        self._closing = False

    def start(self, count: int, extra_env: dict[str, str] | None = None) -> None:
        env = {**os.environ, "PYTHONUNBUFFERED": "1", **(extra_env or {})}
        for _ in range(count):
            self.spawn(env)
        if self._pump is None:
            self._pump = threading.Thread(target=self._pump_output, name="robot-output", daemon=True)
            self._pump.start()

    def spawn(self, env: dict[str, str] | None = None) -> subprocess.Popen:
        proc = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, env=env or {**os.environ, "PYTHONUNBUFFERED": "1"},
                                process_group=self._pgid if self._pgid is not None else 0)
        with self._lock:
            if self._pgid is None:
                self._pgid = proc.pid
            self.procs.append(proc)
            self._selector.register(proc.stdout, selectors.EVENT_READ, proc)
        return proc

    def _pump_output(self) -> None:
        while True:
            with self._lock:
                empty = not self._selector.get_map()
            if empty:
                if self._closing:
                    return
                time.sleep(0.05)
                continue
            for key, _ in self._selector.select(timeout=0.1):
                proc = key.data
                line = key.fileobj.readline()
                if not line:
                    with self._lock:
                        self._selector.unregister(key.fileobj)
                    key.fileobj.close()
                    continue
                text = line.decode("utf-8", "replace").rstrip("\n")
                print(f"[{self.label_for_pid(proc.pid)}] {text}", file=self.out, flush=True)

    def alive(self) -> list[subprocess.Popen]:
        return [p for p in self.procs if p.poll() is None]

    def signal_all(self, sig: int) -> None:
        for proc in self.alive():
            try:
                os.kill(proc.pid, sig)
            except ProcessLookupError:
                pass

    def wait_all(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while self.alive() and time.monotonic() < deadline:
            time.sleep(0.02)
        return not self.alive()

    def stop(self, grace_s: float = 5.0, step_s: float = 3.0) -> dict[int, int]:
        """Let robots leave on their own, then escalate; returns pid -> exit status."""
        if not self.wait_all(grace_s):
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
                self.signal_all(sig)
                if self.wait_all(step_s):
                    break
        self._closing = True
        if self._pump is not None:
            self._pump.join(timeout=2.0)
        return {p.pid: p.returncode for p in self.procs}
