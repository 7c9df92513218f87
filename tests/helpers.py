"""Shared helpers for tests that run real processes: every child in its own process group, and
killed with it on the way out, so a failing test never leaves robots behind. Fixtures are in
tests/conftest.py."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from swarm_contract.record import RecordError, read_record

ROOT = Path(__file__).resolve().parent.parent
SWARM = [sys.executable, "-m", "quietswarm.cli"]


class Procs:
    def __init__(self):
        self.procs: list[subprocess.Popen] = []

    def start(self, args: list[str], **kw) -> subprocess.Popen:
        proc = subprocess.Popen([*SWARM, *args], cwd=ROOT, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
                                process_group=0, **kw)
        self.procs.append(proc)
        return proc

    def kill_all(self) -> None:
        # every group killed first, then each waited for: one slow exit must not spare the rest
        for proc in self.procs:
            if proc.poll() is None:
                _kill_group(proc)
        for proc in self.procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass


def run_swarm(args: list[str], timeout: float = 120) -> subprocess.CompletedProcess:
    """`swarm ARGS` to completion; on timeout the whole process group is killed."""
    proc = subprocess.Popen([*SWARM, *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, process_group=0)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _kill_group(proc)
        out, err = proc.communicate()
        raise AssertionError(f"swarm {' '.join(args)} timed out\n{err.decode()[-3000:]}") from None
    return subprocess.CompletedProcess(proc.args, proc.returncode, out.decode(), err.decode())


def _kill_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:      # ended on its own just now
        pass


def recorded_steps(path) -> int:
    """Steps in a record another process is writing: 0 while the file or its header is not
    there yet (the writer creates the file, then writes the header)."""
    return _recorded(path, lambda record: len(record.steps))


def recorded_joins(path) -> int:
    """Join events in a record another process is writing (0 before its header, likewise)."""
    return _recorded(path, lambda record: len(record.joins))


def _recorded(path, count) -> int:
    try:
        return count(read_record(path))
    except RecordError:
        return 0


def wait_until(condition, timeout_s: float, what: str, interval_s: float = 0.05):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(interval_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie still answers kill(0); read its state. A process reaped between the kill and
    # the read fails the open (FileNotFoundError) or the read itself (ProcessLookupError).
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"
