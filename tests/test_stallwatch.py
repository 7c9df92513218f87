"""world_server.stallwatch and world_server.host_stalls: the union of stalls, the hold that gives
the robots back the host's time (on a fake clock), the shared log, real watcher processes, and
a whole swarm frozen by hand for 150 ms."""

from __future__ import annotations

import os
import signal
import time

import pytest
from hypothesis import given
from hypothesis import strategies as st

from quietswarm.analysis.invariants import check_record
from quietswarm.processes.supervisor import processes_mentioning
from swarm_contract.record import read_record
from tests.helpers import ROOT, recorded_steps, wait_until
from world_server.clock import PeriodClock
from world_server.host_stalls import HostStalls, give_back, hold_cap
from world_server.stallwatch import RING, STALL_MIN_S, TICK_S, StallLog, StallWatch, union_length

# ---------------------------------------------------------------- the union

def test_union_length_by_hand():
    assert union_length([], 0.0, 1.0) == 0.0
    assert union_length([(0.1, 0.2)], 0.0, 1.0) == pytest.approx(0.1)
    # two CPUs held at once count once; a gap between counts nothing
    assert union_length([(0.1, 0.3), (0.2, 0.4), (0.6, 0.7)], 0.0, 1.0) == pytest.approx(0.4)
    assert union_length([(0.2, 0.25), (0.1, 0.4)], 0.0, 1.0) == pytest.approx(0.3)   # one inside
    # clipped to the window asked about
    assert union_length([(-0.5, 0.1), (0.9, 2.0)], 0.0, 1.0) == pytest.approx(0.2)
    assert union_length([(1.0, 2.0)], 0.0, 1.0) == 0.0


intervals = st.lists(st.tuples(st.floats(0, 10), st.floats(0, 2)).map(lambda p: (p[0], p[0] + p[1])),
                     max_size=30)


@given(intervals, st.floats(0, 10), st.floats(0, 5))
def test_union_length_is_the_measure_of_covered_time(spans, t0, width):
    t1 = t0 + width
    got = union_length(spans, t0, t1)
    assert 0.0 <= got <= width + 1e-9
    assert got <= sum(max(0.0, min(b, t1) - max(a, t0)) for a, b in spans) + 1e-9
    assert got >= max((max(0.0, min(b, t1) - max(a, t0)) for a, b in spans), default=0.0) - 1e-9
    # against a fine grid
    grid = [t0 + (i + 0.5) * width / 2000 for i in range(2000)]
    covered = sum(any(a <= t < b for a, b in spans) for t in grid) * width / 2000
    assert got == pytest.approx(covered, abs=width / 2000 * 2 * (len(spans) + 1) + 1e-9)


# ---------------------------------------------------------------- giving back, on a fake clock

class Period:
    """A period's end on a fake clock: answers that come at given times, stalls that happen."""

    def __init__(self, now: float, answers_at: float | None, stalled=lambda t: 0.0):
        self.t, self.answers_at, self._stalled = now, answers_at, stalled

    def now(self) -> float:
        return self.t

    def stalled(self) -> float:
        return self._stalled(self.t)

    def answered_within(self, wait: float) -> bool:
        if self.answers_at is not None and self.answers_at <= self.t + wait:
            self.t = max(self.t, self.answers_at)
            return True
        self.t += wait
        return False


def test_no_hold_when_everyone_answered_or_nothing_stalled():
    p = Period(1.0, answers_at=0.95, stalled=lambda t: 0.08)
    assert give_back(p.stalled, p.answered_within, p.now, 1.0, 0.1) == 0.0
    p = Period(1.0, answers_at=None)
    assert give_back(p.stalled, p.answered_within, p.now, 1.0, 0.1) == 0.0 and p.t == 1.0


def test_held_for_the_stall_and_no_longer():
    p = Period(1.0, answers_at=None, stalled=lambda t: 0.04)
    assert give_back(p.stalled, p.answered_within, p.now, 1.0, 0.1) == pytest.approx(0.04)


def test_the_hold_ends_as_the_last_answer_comes():
    p = Period(1.0, answers_at=1.015, stalled=lambda t: 0.04)
    assert give_back(p.stalled, p.answered_within, p.now, 1.0, 0.1) == pytest.approx(0.015)


def test_a_late_wake_counts_as_time_already_given():
    # The world itself woke 30 ms late from a 40 ms stall: 10 ms more are owed.
    p = Period(1.03, answers_at=None, stalled=lambda t: 0.04)
    assert give_back(p.stalled, p.answered_within, p.now, 1.0, 0.1) == pytest.approx(0.01)


def test_a_stall_during_the_hold_extends_it():
    # 20 ms before the close, then 30 ms more from 10 ms into the hold (seen as it goes on)
    p = Period(1.0, answers_at=None, stalled=lambda t: 0.02 + min(max(0.0, t - 1.01), 0.03))
    assert give_back(p.stalled, p.answered_within, p.now, 1.0, 0.1) == pytest.approx(0.05)


def test_never_held_past_the_cap():
    p = Period(1.0, answers_at=None, stalled=lambda t: 0.5)
    assert give_back(p.stalled, p.answered_within, p.now, 1.0, 0.1) == pytest.approx(0.1)
    p = Period(1.0, answers_at=2.0, stalled=lambda t: 0.5)
    assert give_back(p.stalled, p.answered_within, p.now, 1.0, 0.1) == pytest.approx(0.1)


def test_the_cap_is_three_periods_or_a_quarter_second():
    assert hold_cap(0.1) == pytest.approx(0.3) and hold_cap(0.02) == 0.25 and hold_cap(1.0) == 3.0


def test_a_hold_moves_the_schedule():
    t = [0.0]
    clock = PeriodClock(0.1, lambda: t[0], lambda s: t.__setitem__(0, t[0] + s), answer_window=0.75)
    clock.wait_for_tick(1)
    clock.hold(0.03)
    clock.hold(0.0)
    assert clock.deadline(2) == pytest.approx(0.23)
    assert clock.held_s == pytest.approx(0.03) and clock.slipped_s == pytest.approx(0.03)
    t[0] += 0.01
    clock.scans_out(1)
    assert clock.scans_out_at == pytest.approx(0.11)


# ---------------------------------------------------------------- the shared log

def _log(tmp_path, name: str, n_cpus: int) -> StallLog:
    fd = os.open(tmp_path / name, os.O_RDWR | os.O_CREAT)
    try:
        return StallLog(fd, n_cpus, create=True)
    finally:
        os.close(fd)


def test_the_log_keeps_the_newest_stalls_of_each_cpu_and_an_overdue_stamp(tmp_path):
    log = _log(tmp_path, "a", 2)
    for i in range(RING + 10):                  # the oldest ten are overwritten
        log.add(0, float(i), i + 0.5)
    log.add(1, 3.0, 3.2)
    found = log.stalls(0.0, 10_000.0)
    assert len(found) == RING + 1 and (10.0, 10.5) in found and (9.0, 9.5) not in found
    assert log.stalls(RING + 9.4, 10_000.0) == [(RING + 9.0, RING + 9.5)]
    log.close()
    log = _log(tmp_path, "b", 2)
    log.set_mode(1, "realtime")
    log.stamp(1, 100.0)                         # CPU 1 has not woken since t = 100
    assert log.stalls(99.0, 100.5) == [(100.0 + TICK_S, 100.5)]
    assert log.stalls(99.0, 100.0 + TICK_S + STALL_MIN_S / 2) == []
    log.close()


# ---------------------------------------------------------------- real watcher processes

def test_watchers_see_a_frozen_cpu_and_leave_nothing_behind():
    watch = StallWatch.start()
    assert watch is not None and watch.mode in ("realtime", "normal")
    try:
        frozen = watch.procs[0]
        wait_until(lambda: watch.log.last_stamp(0) > 0, 10, "the watcher's first wake-up")
        t0 = time.monotonic()
        os.kill(frozen.pid, signal.SIGSTOP)     # what a hypervisor does to a vCPU, to one watcher
        time.sleep(0.15)
        ongoing = watch.stalled_between(t0)
        os.kill(frozen.pid, signal.SIGCONT)
        time.sleep(0.05)
        assert ongoing >= 0.12
        assert watch.stalled_between(t0) >= 0.14
    finally:
        watch.close()
    assert all(p.returncode is not None for p in watch.procs)


def test_a_watcher_that_dies_is_marked_failed_and_nothing_is_given_back():
    host = HostStalls("give-back", watched=True, may_give_back=True)
    try:
        if not host.giving_back:
            pytest.skip("this machine does not let a watcher run SCHED_FIFO")
        victim = host.watch.procs[-1]
        os.kill(victim.pid, signal.SIGKILL)
        victim.wait(timeout=5)
        t0 = time.monotonic()
        time.sleep(0.3)
        assert host.watch.mode == "failed"
        # The dead watcher's stamp, ever older, is not read as a stall without end. (The live
        # CPU may stall meanwhile, as this host's do, so the total alone would prove nothing.)
        endless_from = host.watch.log.last_stamp(len(host.watch.procs) - 1) + TICK_S
        assert all(start != endless_from for start, _ in host.watch.log.stalls(t0, time.monotonic()))
        assert host.hold(time.monotonic(), t0, lambda t: False, 0.25) == 0.0
    finally:
        host.close()


def test_no_file_is_left_in_dev_shm():
    before = set(os.listdir("/dev/shm")) if os.path.isdir("/dev/shm") else set()
    watch = StallWatch.start()
    try:
        during = set(os.listdir("/dev/shm")) if os.path.isdir("/dev/shm") else set()
        assert not [n for n in during - before if n.startswith("quietswarm-stalls-")]
    finally:
        watch.close()


def test_host_stalls_settings():
    off = HostStalls("off", watched=True, may_give_back=True)
    assert off.watch is None and off.header() == {"host_stalls": "off", "stall_watch": None}
    assert off.hold(0.0, 0.0, lambda t: False, 0.1) == 0.0 and off.period(1.0) == 0.0
    strict = HostStalls("give-back", watched=True, may_give_back=False)    # no window: record only
    try:
        assert strict.header()["host_stalls"] == "record" and not strict.giving_back
        assert strict.hold(0.0, 0.0, lambda t: False, 0.1) == 0.0
    finally:
        strict.close()
    lockstep = HostStalls("give-back", watched=False, may_give_back=True)
    assert lockstep.watch is None and lockstep.header()["host_stalls"] == "off"


# ---------------------------------------------------------------- end to end: a frozen machine

OPEN_FIELD = str(ROOT / "scenarios" / "open_field.toml")


def _children(pid: int) -> list[int]:
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    if int(f.read().rsplit(")", 1)[1].split()[1]) == pid:
                        found.append(int(entry))
            except OSError:
                pass
    return found


def _signal_all(pids: list[int], signum: int) -> None:
    for pid in pids:
        try:
            os.kill(pid, signum)
        except ProcessLookupError:
            pass


def _cmdline(pid: int) -> bytes:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read()
    except OSError:
        return b""


@pytest.mark.parametrize("setting", ["give-back", "record"])
def test_a_machine_frozen_for_150_ms_costs_no_command_when_given_back(tmp_path, procs, setting):
    # What a hypervisor does to a VM, done by hand: every robot and every watcher stopped for
    # 150 ms (three periods), the world left running. Given back, the period is held open and
    # the frozen robots' answers are applied; only recorded, at least a period of them is lost.
    path = tmp_path / "frozen.qsrec"
    prefix = f"qs/test-frozen-{os.getpid()}-{setting}"
    world = procs.start(["run", OPEN_FIELD, "--steps", "100", "--dt", "0.05", "--quiet",
                         "--host-stalls", setting, "--prefix", prefix, "--record", str(path)])
    wait_until(lambda: recorded_steps(path) > 30, 60, "30 steps")
    watchers = [p for p in _children(world.pid) if b"world_server.stallwatch" in _cmdline(p)]
    robots = [p for p in processes_mentioning(prefix) if p != world.pid]
    assert len(watchers) >= 1 and len(robots) >= 6
    frozen = watchers + robots
    try:
        t0 = time.monotonic()
        _signal_all(frozen, signal.SIGSTOP)
        time.sleep(0.15)
    finally:                                    # never leave a process stopped
        _signal_all(frozen, signal.SIGCONT)
        frozen_s = time.monotonic() - t0
    _out, err = world.communicate(timeout=60)
    assert world.returncode == 0, err.decode()[-3000:]
    record = read_record(path)
    if record.header["timing"]["host_stalls"] != setting:
        pytest.skip("this machine does not let a watcher run SCHED_FIFO: nothing is given back")
    if setting == "give-back" and frozen_s > 0.2:   # overslept: past what a hold may give back
        pytest.skip(f"the freeze lasted {frozen_s:.3f} s, not 0.15")
    timing = record.events["timing"]
    assert sum(e["stall_s"] for e in timing) >= 0.12         # the watch saw the freeze
    missing = {e["step"]: sum(x is None for x in e["latency_s"]) for e in timing}
    if setting == "give-back":
        held = max(timing, key=lambda e: e["held_s"])
        # held from the deadline until the robots, continued, had answered
        assert held["held_s"] >= 0.03 and missing[held["step"]] == 0
        assert record.summary["host_held_s"] >= held["held_s"]
    else:
        assert record.summary["host_held_s"] == 0.0
        assert sum(missing.values()) >= record.n_robots         # a whole period, at least
    assert check_record(record).ok
