"""Child processes of the benchmarks: every child in a process group that is killed on the way
out (even if the benchmark itself is SIGKILLed), optionally started by ``benchmarks.spawner``
in a session of its own. Split from ``benchmarks.common``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from collections.abc import Sequence

from benchmarks.common import PYTHON, ROOT, wait_until
from quietswarm.processes.supervisor import end_spawner

# A process that only waits: the leader that holds a process group open. It asks Linux to
# SIGKILL it when its parent dies, so even a SIGKILLed benchmark leaves nothing behind.
HOLDER = [PYTHON, "-S", "-c", "import ctypes, signal; "
          "ctypes.CDLL('libc.so.6').prctl(1, signal.SIGKILL); signal.pause()"]


class _Grandchild:
    """A child of the spawner (benchmarks.spawner): pid, poll() and wait() by /proc."""

    def __init__(self, pid: int):
        self.pid = pid
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            try:
                with open(f"/proc/{self.pid}/stat") as f:
                    state = f.read().rsplit(")", 1)[1].split()[0]
            except OSError:
                state = "X"
            if state in ("Z", "X"):
                self.returncode = -1    # the spawner reaps it; its status is not ours to read
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        if not wait_until(lambda: self.poll() is not None, 1e9 if timeout is None else timeout):
            raise subprocess.TimeoutExpired(f"pid {self.pid}", 1e9 if timeout is None else timeout)
        assert self.returncode is not None      # set by the poll() that ended the wait
        return self.returncode


class ProcessGroup:
    """Children in one process group of their own, killed together (SIGKILL) on close().

    Use as a context manager. stdout goes to /dev/null, stderr of every child to one log file
    (``log_path``), so hundreds of children cannot block on a full pipe.

    new_session=True starts the children through ``benchmarks.spawner``, in a session of their
    own: with Linux's scheduler autogroups, all of them together then get the CPU share of one
    session, like this process, instead of one share per thread."""

    def __init__(self, name: str = "bench", keep_log: bool = False, new_session: bool = False):
        import json
        self._json = json
        self.keep_log = keep_log     # else the children's stderr log is deleted on close()
        self.new_session = new_session
        self.procs: list = []
        self._log = tempfile.NamedTemporaryFile(prefix=f"{name}-", suffix=".log", delete=False)
        self.log_path = Path(self._log.name)
        self._closed = False
        self._servers: list[subprocess.Popen] = []     # spawn_piped's
        self._spawner: subprocess.Popen[str] | None = None
        self._leader: subprocess.Popen
        if new_session:
            self._spawner = subprocess.Popen([PYTHON, "-m", "benchmarks.spawner", str(os.getpid())],
                                             cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                             stderr=self._log, start_new_session=True, text=True)
            self._leader = self._spawner
            assert self._spawner.stdout is not None     # a pipe
            line = self._spawner.stdout.readline()
            if not line:
                raise RuntimeError(f"benchmarks.spawner did not start; log {self.log_path}")
            self.pgid = json.loads(line)["pgid"]
        else:
            # The group leader: lives until killpg (or until we die), so the group always exists.
            self._leader = subprocess.Popen(HOLDER, stdin=subprocess.DEVNULL,
                                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                            process_group=0)
            self.pgid = self._leader.pid

    def spawn(self, argv: Sequence[str], env: dict[str, str] | None = None):
        if self._closed:
            raise RuntimeError("process group already closed")
        full_env = {**os.environ, **(env or {})}
        if self._spawner is not None:
            sp = self._spawner
            assert sp.stdin is not None and sp.stdout is not None      # pipes
            sp.stdin.write(self._json.dumps({"argv": list(argv), "env": full_env, "cwd": str(ROOT)}) + "\n")
            sp.stdin.flush()
            line = sp.stdout.readline()
            if not line:
                raise RuntimeError(f"benchmarks.spawner died; log {self.log_path}:\n{self.log_tail()}")
            proc: _Grandchild | subprocess.Popen = _Grandchild(self._json.loads(line)["pid"])
        else:
            proc = subprocess.Popen(list(argv), cwd=ROOT, stdin=subprocess.DEVNULL,
                                    stdout=subprocess.DEVNULL, stderr=self._log,
                                    env=full_env, process_group=self.pgid)
        self.procs.append(proc)
        return proc

    def spawn_piped(self, argv: Sequence[str]) -> subprocess.Popen:
        """A child in the group that we talk to on its stdin and stdout (text lines), such as
        a forker of more children (benchmarks.bare_fork): they are in the group too."""
        if self._closed:
            raise RuntimeError("process group already closed")
        proc = subprocess.Popen(list(argv), cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=self._log, process_group=self.pgid, text=True)
        self._servers.append(proc)
        return proc

    @property
    def parent_pid(self) -> int:
        """The pid that is its children's parent (for their PR_SET_PDEATHSIG check)."""
        return self._spawner.pid if self._spawner is not None else os.getpid()

    def alive(self) -> list:
        return [p for p in self.procs if p.poll() is None]

    def kill(self, timeout_s: float = 20.0) -> float:
        """SIGKILL every child of the group and reap them; returns the seconds it took."""
        t = time.monotonic()
        try:
            os.killpg(self.pgid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        deadline = time.monotonic() + timeout_s
        if self._spawner is not None:
            end_spawner(self._spawner, timeout_s)
        for proc in [self._leader, *self._servers, *self.procs]:
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        return time.monotonic() - t

    def close(self) -> None:
        if self._closed:
            return
        self.kill()
        self._closed = True
        self._log.close()
        if not self.keep_log:
            try:
                self.log_path.unlink()
            except OSError:
                pass

    def log_tail(self, lines: int = 20) -> str:
        self._log.flush()
        try:
            text = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join(text[-lines:])

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def exit_on_sigterm() -> None:
    """Turn SIGTERM into SystemExit, so `finally` blocks (killpg of children) run."""
    def handler(signum, _frame):
        raise SystemExit(128 + signum)
    signal.signal(signal.SIGTERM, handler)
