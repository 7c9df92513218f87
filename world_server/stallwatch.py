"""Host stalls: time the machine did not give us, measured so the world can give it back.

On a virtual machine the hypervisor can hold a vCPU for tens of milliseconds (this project's
2-core Firecracker VM: 50-60 holds in 20 s on each CPU, up to 150 ms, with the guest idle).
Nothing in the guest counts it (steal time stays at 0 here), so a robot that was frozen looks
just like a late robot. (A container over its CPU quota is held too, but only its CFS tasks: a
SCHED_FIFO watcher is not, and never sees it; a normal one does, and only records.)

A watcher process per CPU, pinned to it, asks to wake every TICK_S and notes each wake-up at
least STALL_MIN_S late as a stall: [when it should have woken, when it did]. It runs SCHED_FIFO
where it may (root, or CAP_SYS_NICE): then nothing in the guest can delay it, and a late
wake-up is the host's. Otherwise (mode "normal") a busy guest can delay it too, so its stalls
are recorded but not given back (world_server/host_stalls.py). It also stamps every wake-up, so a stall
still going on shows as an overdue stamp.

The watchers write into one small shared file, a ring of stalls per CPU; the world only reads.
The file is unlinked as soon as it is made, and its descriptor passed to the watchers: nothing
is left in /dev/shm whatever way the world ends. A watcher that dies is marked "failed": its
CPU is then not watched, and nothing is given back (an ever older stamp would read as a stall
without end).
"""

from __future__ import annotations

import mmap
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable

from swarm_runtime.parent_death import die_with_parent

TICK_S = 0.005     # each watcher's sleep: 200 wake-ups a second, about 2 % of a core
STALL_MIN_S = 0.005     # later than this is a stall: above the guest's own wake-up noise
RING = 512              # stalls kept per CPU: minutes of them on the worst machine seen
MAX_WATCHED_CPUS = 8    # a big machine is watched on its first CPUs only
PARENT_CHECK_TICKS = 200    # a watcher whose world has gone ends within a second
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

    def __init__(self, fd: int, n_cpus: int, create: bool = False):
        """Map the log on an open file descriptor (which may be closed afterwards)."""
        self.n_cpus = n_cpus
        size = 8 * _WORDS * n_cpus
        if create:
            os.ftruncate(fd, size)
        self._map = mmap.mmap(fd, size)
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

    def last_stamp(self, cpu: int) -> float:
        """When that CPU's watcher last woke (0: not yet)."""
        return self._floats[self._base(cpu) + 2]

    def add(self, cpu: int, start: float, end: float) -> None:
        """The entry first, the count after: a reader never sees a count ahead of its entry."""
        base = self._base(cpu)
        count = self._ints[base + 1]
        slot = base + 3 + 2 * (count % RING)
        self._floats[slot], self._floats[slot + 1] = start, end
        self._ints[base + 1] = count + 1

    def stalls(self, t0: float, now: float) -> list[tuple[float, float]]:
        """Every stall overlapping [t0, now] on any CPU, an overdue stamp as one still going on.
        The stamp is read before the entries and written after them: a stall that ends while
        this reads is seen as an entry, as still going on, or both (the union takes both)."""
        found = []
        for cpu in range(self.n_cpus):
            base = self._base(cpu)
            stamp = self.last_stamp(cpu)
            count = self._ints[base + 1]
            for i in range(count - 1, max(count - RING, 0) - 1, -1):     # newest first
                slot = base + 3 + 2 * (i % RING)
                start, end = self._floats[slot], self._floats[slot + 1]
                if end <= t0:
                    break
                found.append((start, end))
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
    def start(cls, ready_timeout_s: float = 15.0) -> StallWatch | None:
        """One watcher per CPU this process may run on (the first MAX_WATCHED_CPUS); None where
        CPUs cannot be pinned or the watchers cannot be started."""
        if not hasattr(os, "sched_getaffinity"):
            return None
        cpus = sorted(os.sched_getaffinity(0))[:MAX_WATCHED_CPUS]
        try:
            fd, path = tempfile.mkstemp(prefix="quietswarm-stalls-",
                                        dir="/dev/shm" if os.path.isdir("/dev/shm") else None)
        except OSError:
            return None
        try:
            os.unlink(path)
            watch = cls(StallLog(fd, len(cpus), create=True), [], cpus)
            try:
                for index, cpu in enumerate(cpus):
                    watch.procs.append(subprocess.Popen(
                        [sys.executable, "-m", "world_server.stallwatch", str(fd), str(index),
                         str(cpu), str(os.getpid())],
                        stdin=subprocess.DEVNULL, pass_fds=(fd,), start_new_session=True))
                deadline = time.monotonic() + ready_timeout_s
                while watch.mode == "starting" and time.monotonic() < deadline:
                    time.sleep(0.01)
            except OSError:
                watch.close()
                return None
            except BaseException:       # Ctrl-C while starting: no watcher left behind
                watch.close()
                raise
        finally:
            os.close(fd)
        return watch

    def _mark_the_dead(self) -> None:
        """A watcher that has died is "failed": its stamp, ever older, says nothing now."""
        for index, proc in enumerate(self.procs):
            if proc.poll() is not None and self.log.mode(index) != "failed":
                self.log.set_mode(index, "failed")

    @property
    def mode(self) -> str:
        """"realtime" if every watcher runs SCHED_FIFO, else the weakest of them."""
        self._mark_the_dead()
        modes = {self.log.mode(i) for i in range(len(self.cpus))}
        for weakest in ("starting", "failed", "normal"):
            if weakest in modes:
                return weakest
        return "realtime"

    def stalled_between(self, t0: float, t1: float | None = None) -> float:
        """Seconds of [t0, t1] (t1: now) in which at least one CPU was held by the host."""
        self._mark_the_dead()       # before any stamp is read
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


def _watch(log: StallLog, index: int, parent: int) -> None:
    """The watcher's loop: a stall per late wake-up, then a stamp; ends when its world has gone
    (PR_SET_PDEATHSIG is Linux's and glibc's, and tied to the thread that started us)."""
    ticks = 0
    last = time.monotonic()
    while True:
        time.sleep(TICK_S)
        woke = time.monotonic()
        # Late against the last wake-up, not against when this sleep began: a stall that lands
        # between the two (after the stamp, before the sleep) is a stall all the same.
        if woke - last >= TICK_S + STALL_MIN_S:
            log.add(index, last + TICK_S, woke)
        log.stamp(index, woke)
        last = woke
        ticks += 1
        if ticks % PARENT_CHECK_TICKS == 0 and os.getppid() != parent:
            return


def main(argv: list[str]) -> int:
    """python -m world_server.stallwatch FD INDEX CPU PARENT_PID (FD: the log, inherited)"""
    fd, index, cpu, parent = (int(a) for a in argv[:4])
    if not die_with_parent(parent, signal.SIGKILL):
        return 0
    log = StallLog(fd, index + 1)
    os.close(fd)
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
        _watch(log, index, parent)
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
