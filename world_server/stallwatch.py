"""Host stalls: time the machine did not give us, measured so the world can give it back.

On a virtual machine the hypervisor can hold a vCPU for tens of milliseconds (this project's
2-core Firecracker VM: 50-60 holds in 20 s on each CPU, up to 150 ms, with the guest idle);
a container over its CPU quota is held the same way. Nothing in the guest counts it (steal
time stays at 0 here), so a robot that was frozen looks just like a late robot.

A watcher process per CPU, pinned to it, asks to wake every TICK_S and notes each wake-up at
least STALL_MIN_S late as a stall: [when it should have woken, when it did]. It runs SCHED_FIFO
where it may (root, or CAP_SYS_NICE): then nothing in the guest can delay it, and a late
wake-up is the host's. Otherwise (mode "normal") a busy guest can delay it too, so its stalls
are recorded but not given back (world_server/host_stalls.py). It also stamps every wake-up, so a stall
still going on shows as an overdue stamp.

The watchers write into one small shared file, a ring of stalls per CPU; the world only reads.
"""

from __future__ import annotations

import ctypes
import mmap
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable

TICK_S = 0.005     # each watcher's sleep: 200 wake-ups a second, 1-2 % of a core
STALL_MIN_S = 0.005     # later than this is a stall: above the guest's own wake-up noise
RING = 512              # stalls kept per CPU: minutes of them on the worst machine seen
MAX_WATCHED_CPUS = 16   # a big machine is watched on its first CPUs only
MODES = ("starting", "realtime", "normal", "failed")

# Per CPU: mode, count, last wake-up stamp, then RING (start, end) pairs; all 8-byte words.
_WORDS = 3 + 2 * RING


def union_length(intervals: Iterable[tuple[float, float]], t0: float, t1: float) -> float:
    """Length of the union of intervals, clipped to [t0, t1]: how long at least one CPU stalled."""
    clipped = sorted((max(a, t0), min(b, t1)) for a, b in intervals if b > t0 and a < t1)
    total, reach = 0.0, t0
    for a, b in clipped:
        if b > reach:
            total += b - max(a, reach)
            reach = b
    return total


class StallLog:
    """The shared file's view: one block of words per CPU."""

    def __init__(self, path: str, n_cpus: int, create: bool = False):
        self.path, self.n_cpus = path, n_cpus
        size = 8 * _WORDS * n_cpus
        with open(path, "r+b" if not create else "w+b") as f:
            if create:
                f.truncate(size)
            self._map = mmap.mmap(f.fileno(), size)
        self._floats = memoryview(self._map).cast("d")
        self._ints = memoryview(self._map).cast("q")

    def _base(self, cpu: int) -> int:
        return cpu * _WORDS

    def mode(self, cpu: int) -> str:
        return MODES[self._ints[self._base(cpu)]]

    def set_mode(self, cpu: int, mode: str) -> None:
        self._ints[self._base(cpu)] = MODES.index(mode)

    def stamp(self, cpu: int, t: float) -> None:
        self._floats[self._base(cpu) + 2] = t

    def add(self, cpu: int, start: float, end: float) -> None:
        """The entry first, the count after: a reader never sees a count ahead of its entry."""
        base = self._base(cpu)
        count = self._ints[base + 1]
        slot = base + 3 + 2 * (count % RING)
        self._floats[slot], self._floats[slot + 1] = start, end
        self._ints[base + 1] = count + 1

    def stalls(self, t0: float, now: float) -> list[tuple[float, float]]:
        """Every stall overlapping [t0, now] on any CPU, an overdue stamp as one still going on."""
        found = []
        for cpu in range(self.n_cpus):
            base = self._base(cpu)
            count = self._ints[base + 1]
            for i in range(count - 1, max(count - RING, 0) - 1, -1):     # newest first
                slot = base + 3 + 2 * (i % RING)
                start, end = self._floats[slot], self._floats[slot + 1]
                if end <= t0:
                    break
                found.append((start, end))
            stamp = self._floats[base + 2]
            if self.mode(cpu) != "failed" and stamp > 0 and now - stamp > TICK_S + STALL_MIN_S:
                found.append((stamp + TICK_S, now))
        return found

    def close(self) -> None:
        self._floats.release()
        self._ints.release()
        self._map.close()


class StallWatch:
    """The world's side: start the watchers, ask how long the host stalled, stop them."""

    def __init__(self, log: StallLog, procs: list[subprocess.Popen], cpus: list[int]):
        self.log, self.procs, self.cpus = log, procs, cpus

    @classmethod
    def start(cls, ready_timeout_s: float = 5.0) -> StallWatch | None:
        """One watcher per CPU this process may run on; None where CPUs cannot be pinned."""
        if not hasattr(os, "sched_getaffinity"):
            return None
        cpus = sorted(os.sched_getaffinity(0))[:MAX_WATCHED_CPUS]
        shm = "/dev/shm" if os.path.isdir("/dev/shm") else None
        fd, path = tempfile.mkstemp(prefix="quietswarm-stalls-", dir=shm)
        os.close(fd)
        log = StallLog(path, len(cpus), create=True)
        procs = [subprocess.Popen([sys.executable, "-m", "world_server.stallwatch", path,
                                   str(index), str(cpu), str(os.getpid())],
                                  stdin=subprocess.DEVNULL, start_new_session=True)
                 for index, cpu in enumerate(cpus)]
        watch = cls(log, procs, cpus)
        deadline = time.monotonic() + ready_timeout_s
        while watch.mode == "starting" and time.monotonic() < deadline:
            time.sleep(0.01)
        os.unlink(path)      # both sides have it mapped; nothing is left behind on a crash
        return watch

    @property
    def mode(self) -> str:
        """"realtime" if every watcher runs SCHED_FIFO, else the weakest of them."""
        modes = {self.log.mode(i) for i in range(len(self.cpus))}
        for weakest in ("starting", "failed", "normal"):
            if weakest in modes:
                return weakest
        return "realtime"

    def stalled_between(self, t0: float, t1: float | None = None) -> float:
        """Seconds of [t0, t1] (t1: now) in which at least one CPU was held by the host."""
        now = time.monotonic()
        t1 = now if t1 is None else t1
        return union_length(self.log.stalls(t0, now), t0, t1)

    def close(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.terminate()
        for proc in self.procs:
            try:
                proc.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        self.log.close()


def _watch(log: StallLog, index: int) -> None:
    """The watcher's loop: a stamp per wake-up, a stall per late one."""
    while True:
        asked = time.monotonic() + TICK_S
        time.sleep(TICK_S)
        woke = time.monotonic()
        log.stamp(index, woke)
        if woke - asked >= STALL_MIN_S:
            log.add(index, asked, woke)


def main(argv: list[str]) -> int:
    """python -m world_server.stallwatch PATH INDEX CPU PARENT_PID"""
    path, index, cpu, parent = argv[0], int(argv[1]), int(argv[2]), int(argv[3])
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)   # PR_SET_PDEATHSIG
    except OSError:
        pass
    log = StallLog(path, index + 1)
    if os.getppid() != parent:
        return 0
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    try:
        os.sched_setaffinity(0, {cpu})
    except OSError:
        log.set_mode(index, "failed")     # cannot pin: its lateness would say nothing of a CPU
        return 0
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        log.set_mode(index, "realtime")
    except (OSError, AttributeError):
        log.set_mode(index, "normal")
    try:
        _watch(log, index)
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
