"""The world's small parts without Zenoh: the slot table, the command inbox, the period clock
(on a fake clock: no real sleeps except in the few threading tests, which wait on deadlines)."""

from __future__ import annotations

import io
import math
import random
import threading
import time

import msgpack
import pytest

from swarm_runtime.drop_counter import DropCounter
from swarm_contract.wire import WIRE_VERSION, Command, encode_command
from world_server.clock import PeriodClock
from world_server.inbox import CommandInbox
from world_server.slots import SlotTable

# ---------------------------------------------------------------- SlotTable


def test_lowest_free_slot_first():
    table = SlotTable(3)
    got = [table.assign(f"z{i}", 100 + i, "h") for i in range(3)]
    assert [slot for slot, _, _ in got] == [0, 1, 2]
    assert all(is_new for _, _, is_new in got)
    assert table.held() == [0, 1, 2]
    assert table.tenants()[1].zid == "z1" and table.tenants()[1].pid == 101


def test_rejoin_is_idempotent():
    table = SlotTable(2)
    slot, tenant, is_new = table.assign("z0", 100, "h")
    again = table.assign("z0", 100, "h")
    assert again == (slot, tenant, False)
    assert table.lease_of(slot) == tenant.lease
    assert table.held() == [0]


def test_full_table_returns_none():
    table = SlotTable(2)
    table.assign("a", 1, "h")
    table.assign("b", 2, "h")
    assert table.assign("c", 3, "h") is None
    assert table.assign("a", 1, "h")[0] == 0           # a holder may still re-join


def test_release_frees_the_slot_and_the_next_tenant_gets_a_new_lease():
    table = SlotTable(3)
    for i in range(3):
        table.assign(f"z{i}", i, "h")
    old = table.lease_of(1)
    slot, tenant = table.release("z1")
    assert slot == 1 and tenant.zid == "z1" and tenant.lease == old
    assert table.lease_of(1) is None and table.held() == [0, 2]
    assert table.release("z1") is None                  # released once only
    new_slot, new_tenant, is_new = table.assign("z9", 9, "h")
    assert (new_slot, is_new) == (1, True)
    assert new_tenant.lease != old
    assert table.lease_of(1) == new_tenant.lease


def test_lease_of_unknown_slots():
    table = SlotTable(2)
    assert table.lease_of(0) is None
    assert table.lease_of(-1) is None and table.lease_of(2) is None
    assert table.release("nobody") is None


def test_concurrent_joins_get_distinct_slots():
    table = SlotTable(20)
    results, barrier = [], threading.Barrier(50)

    def join(i):
        barrier.wait()
        results.append(table.assign(f"z{i}", i, "h"))

    threads = [threading.Thread(target=join, args=(i,)) for i in range(50)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    granted = [r for r in results if r is not None]
    assert len(results) == 50 and len(granted) == 20
    assert sorted(slot for slot, _, _ in granted) == list(range(20))


def test_wait_full_returns_when_the_last_slot_is_taken():
    table = SlotTable(2)
    table.assign("a", 1, "h")
    timer = threading.Timer(0.05, table.assign, args=("b", 2, "h"))
    timer.start()
    t0 = time.monotonic()
    assert table.wait_full(5.0) is True
    assert time.monotonic() - t0 < 4.0
    timer.join()


def test_wait_full_times_out():
    table = SlotTable(2)
    table.assign("a", 1, "h")
    t0 = time.monotonic()
    assert table.wait_full(0.1) is False
    assert 0.09 <= time.monotonic() - t0 < 2.0


def test_wait_empty_returns_when_the_last_robot_leaves_and_times_out_otherwise():
    table = SlotTable(3)
    table.assign("a", 1, "h")
    table.assign("b", 2, "h")
    table.release("a")
    assert table.wait_empty(0.1) is False
    timer = threading.Timer(0.05, table.release, args=("b",))
    timer.start()
    assert table.wait_empty(5.0) is True and table.held() == []
    timer.join()


# ---------------------------------------------------------------- CommandInbox


@pytest.fixture
def parts():
    table = SlotTable(3)
    for i in range(3):
        table.assign(f"z{i}", 100 + i, "h")
    drops = DropCounter("test", stream=io.StringIO())
    return table, drops, CommandInbox(2, table.lease_of, drops)


def cmd(table: SlotTable, slot: int, seq: int, step=(0.5, -0.5), lease: int | None = None) -> bytes:
    lease = table.lease_of(slot) if lease is None else lease
    return encode_command(Command(slot=slot, lease=lease, seq=seq, step=step))


def test_fresh_command_is_taken(parts):
    table, drops, inbox = parts
    inbox.offer(0, cmd(table, 0, 0))
    taken = inbox.close_period(next_seq=1)
    assert list(taken) == [0]
    command, arrival = taken[0]
    assert command.step == (0.5, -0.5) and command.seq == 0
    assert arrival <= time.monotonic()
    assert inbox.close_period(next_seq=2) == {}        # taken once
    assert drops.counts() == {} and inbox.stale == 0


def test_command_for_an_older_scan_is_stale(parts):
    table, drops, inbox = parts
    inbox.close_period(next_seq=1)
    inbox.offer(0, cmd(table, 0, 0))
    assert inbox.stale == 1
    assert inbox.close_period(next_seq=2) == {}
    assert drops.counts() == {}


def test_command_answering_the_scan_that_just_closed_is_stale(parts):
    table, _, inbox = parts
    inbox.offer(1, cmd(table, 1, 0))
    assert list(inbox.close_period(next_seq=1)) == [1]
    inbox.offer(2, cmd(table, 2, 0))                    # arrived a moment too late
    assert inbox.stale == 1 and inbox.close_period(next_seq=2) == {}


def test_a_refused_answer_says_how_late_it_came_and_what_the_robot_took(parts):
    table, _, inbox = parts
    before_close = time.monotonic()
    inbox.close_period(next_seq=1)
    closed = time.monotonic()
    time.sleep(0.02)
    heard = closed - 0.05                   # heard the scan 50 ms before the close, sent 10 after
    inbox.offer(2, encode_command(Command(slot=2, lease=table.lease_of(2), seq=0, step=(0.0, 0.0),
                                          compute_s=0.004, heard_at=heard, sent_at=closed + 0.01)))
    [(slot, lease, seq, late_s, compute_s, heard_s, sent_s)] = inbox.take_refused()
    assert (slot, lease, seq, compute_s) == (2, table.lease_of(2), 0, 0.004)
    assert 0.02 <= late_s <= time.monotonic() - before_close
    # against the inbox's own close time, taken a moment before `closed`
    assert -0.05 <= heard_s <= -0.03 and 0.01 <= sent_s <= 0.03      # a preemption between the two
    assert inbox.take_refused() == []                   # taken once


def test_a_stale_answer_is_one_refused_row_however_often_it_comes(parts):
    table, _, inbox = parts
    inbox.close_period(next_seq=1)
    for _ in range(50):
        inbox.offer(1, cmd(table, 1, 0))
    assert inbox.stale == 50 and len(inbox.take_refused()) == 1


def test_an_answer_older_than_a_hundred_periods_is_stale_but_not_listed(parts):
    table, _, inbox = parts
    for k in range(1, 103):
        inbox.close_period(next_seq=k)
    inbox.offer(0, cmd(table, 0, 0))
    inbox.offer(0, cmd(table, 0, 101))
    assert inbox.stale == 2
    assert [(row[0], row[2]) for row in inbox.take_refused()] == [(0, 101)]


def test_future_seq_is_dropped(parts):
    table, drops, inbox = parts
    inbox.offer(0, cmd(table, 0, 5))
    assert drops["future_seq"] == 1
    assert inbox.close_period(next_seq=1) == {}


def test_wrong_slot_on_key(parts):
    table, drops, inbox = parts
    inbox.offer(1, cmd(table, 0, 0))                    # slot 0's command on slot 1's key
    inbox.offer(None, cmd(table, 0, 0))                 # not a command key at all
    assert drops["wrong_slot"] == 2
    assert inbox.close_period(next_seq=1) == {}


def test_wrong_lease(parts):
    table, drops, inbox = parts
    inbox.offer(0, cmd(table, 0, 0, lease=table.lease_of(0) ^ 1))
    inbox.offer(1, cmd(table, 1, 0, lease=table.lease_of(2)))   # another tenant's lease
    assert drops["wrong_lease"] == 2
    assert inbox.close_period(next_seq=1) == {}


def test_old_tenant_cannot_steer_the_new_one(parts):
    table, drops, inbox = parts
    old = cmd(table, 1, 0)
    table.release("z1")
    inbox.offer(1, old)                                  # vacant slot
    table.assign("z7", 7, "h")
    inbox.offer(1, old)                                  # new tenant, new lease
    assert drops["vacant_slot"] == 1 and drops["wrong_lease"] == 1
    inbox.offer(1, cmd(table, 1, 0, step=(0.0, 1.0)))
    assert inbox.close_period(next_seq=1)[1][0].step == (0.0, 1.0)


def test_duplicate_is_counted_and_the_first_kept(parts):
    table, _, inbox = parts
    inbox.offer(0, cmd(table, 0, 0, step=(1.0, 0.0)))
    inbox.offer(0, cmd(table, 0, 0, step=(0.0, 1.0)))
    assert inbox.duplicates == 1
    assert inbox.close_period(next_seq=1)[0][0].step == (1.0, 0.0)


@pytest.mark.parametrize("payload,kind", [
    (b"\xc1garbage", "undecodable"),
    (msgpack.packb([1, 2]), "undecodable"),
    (msgpack.packb({"v": 9, "type": "cmd"}), "version"),
    (msgpack.packb({"v": WIRE_VERSION, "type": "scan"}), "type"),
    (msgpack.packb({"v": WIRE_VERSION, "type": "cmd", "slot": 0}), "field"),
    (encode_command(Command(0, 1, 0, (1.0, 2.0, 3.0))), "field"),          # 3-D step, 2-D world
    (encode_command(Command(0, 1, 0, (math.nan, 0.0))), "non_finite"),
])
def test_garbage_is_counted_by_kind(parts, payload, kind):
    _, drops, inbox = parts
    inbox.offer(0, payload)
    inbox.offer(0, payload)
    assert drops.counts() == {kind: 2}
    assert inbox.close_period(next_seq=1) == {}


def test_drops_are_logged_once_per_interval():
    stream = io.StringIO()
    drops = DropCounter("w", interval_s=60.0, stream=stream)
    for _ in range(100):
        drops.drop("undecodable", "x")
    assert drops["undecodable"] == 100
    assert stream.getvalue().count("\n") == 1


def test_wait_for_returns_when_every_slot_answered(parts):
    table, _, inbox = parts

    def answer():
        for s in range(3):
            time.sleep(0.02)
            inbox.offer(s, cmd(table, s, 0))

    thread = threading.Thread(target=answer)
    t0 = time.monotonic()
    thread.start()
    assert inbox.wait_for(table.held, timeout_s=5.0) is True
    assert time.monotonic() - t0 < 4.0
    thread.join()
    assert sorted(inbox.close_period(next_seq=1)) == [0, 1, 2]


def test_wait_for_times_out_when_one_is_missing(parts):
    table, _, inbox = parts
    inbox.offer(0, cmd(table, 0, 0))
    inbox.offer(1, cmd(table, 1, 0))
    t0 = time.monotonic()
    assert inbox.wait_for(table.held, timeout_s=0.15) is False
    assert 0.14 <= time.monotonic() - t0 < 2.0


def test_wait_for_notices_a_slot_that_vacates(parts):
    table, _, inbox = parts
    inbox.offer(0, cmd(table, 0, 0))
    inbox.offer(1, cmd(table, 1, 0))
    timer = threading.Timer(0.05, table.release, args=("z2",))
    timer.start()
    t0 = time.monotonic()
    assert inbox.wait_for(table.held, timeout_s=5.0) is True
    assert time.monotonic() - t0 < 4.0
    timer.join()


# ---------------------------------------------------------------- PeriodClock on a fake clock


class FakeTime:
    def __init__(self, t: float = 12_345.678):
        self.t = t
        self.sleeps: list[float] = []

    def now(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        assert s > 0
        self.sleeps.append(s)
        self.t += s


def test_no_drift_over_1000_ticks():
    fake, rng = FakeTime(), random.Random(7)
    clock = PeriodClock(0.1, fake.now, fake.sleep)
    t0 = clock.t0
    for k in range(1, 1001):
        fake.t += rng.uniform(0.0, 0.09)                # the period's work, always in time
        assert clock.wait_for_tick(k) == 0.0
        assert fake.t >= t0 + k * 0.1 - 1e-12
        assert abs(fake.t - (t0 + k * 0.1)) < 1e-9, f"drifted at tick {k}"
    assert clock.overruns == 0
    assert clock.elapsed() == pytest.approx(100.0, abs=1e-9)


def test_overruns_are_counted_and_deadlines_stay():
    fake = FakeTime(0.0)
    clock = PeriodClock(0.1, fake.now, fake.sleep)
    for k in range(1, 5):
        clock.wait_for_tick(k)
    assert fake.t == pytest.approx(0.4)
    fake.t += 0.25                                      # period 5's work takes 2.5 periods
    fake.sleeps.clear()
    assert clock.wait_for_tick(5) == pytest.approx(0.15)
    assert clock.wait_for_tick(6) == pytest.approx(0.05)
    assert fake.sleeps == [] and clock.overruns == 2     # no sleep while late
    assert clock.deadline(7) == pytest.approx(0.7)      # the schedule did not slip
    assert clock.wait_for_tick(7) == 0.0
    assert fake.t == pytest.approx(0.7)
    for k in range(8, 20):
        clock.wait_for_tick(k)
        assert fake.t == pytest.approx(k * 0.1)
    assert clock.overruns == 2


def test_exactly_on_the_deadline_is_not_an_overrun():
    fake = FakeTime(0.0)
    clock = PeriodClock(0.5, fake.now, fake.sleep)
    fake.t = 0.5
    assert clock.wait_for_tick(1) == 0.0
    assert clock.overruns == 0 and fake.sleeps == []


class OversleepingTime(FakeTime):
    """A machine that wakes a sleeper `late` seconds after it asked, once."""

    def __init__(self, late: float):
        super().__init__(0.0)
        self.late = late

    def sleep(self, s: float) -> None:
        super().sleep(s + self.late)
        self.late = 0.0


def test_a_late_wake_is_measured_though_it_is_no_overrun():
    fake = OversleepingTime(0.04)
    clock = PeriodClock(0.1, fake.now, fake.sleep)
    assert clock.wait_for_tick(1) == 0.0 and clock.overruns == 0
    assert clock.woke_after(1) == pytest.approx(0.04)
    assert clock.wait_for_tick(2) == 0.0 and clock.woke_after(2) == 0.0


def test_a_strict_clock_never_moves_its_deadlines():
    fake = FakeTime(0.0)
    clock = PeriodClock(0.1, fake.now, fake.sleep, answer_window=0.0)
    clock.wait_for_tick(1)
    fake.t += 0.095                                     # scans out 5 ms before the next deadline
    assert clock.scans_out(1) == 0.0
    assert clock.deadline(2) == pytest.approx(0.2) and clock.slipped_s == 0.0


def test_the_answer_window_stretches_a_late_period_and_the_schedule_stays_moved():
    fake = FakeTime(0.0)
    clock = PeriodClock(0.1, fake.now, fake.sleep, answer_window=0.75)
    clock.wait_for_tick(1)
    fake.t += 0.02                                      # on time: 80 ms left, 75 owed
    assert clock.scans_out(1) == 0.0 and clock.deadline(2) == pytest.approx(0.2)
    clock.wait_for_tick(2)
    fake.t += 0.05                                      # late: 50 ms left, so 25 ms more
    assert clock.scans_out(2) == pytest.approx(0.025)
    assert clock.deadline(3) == pytest.approx(0.325)
    assert clock.wait_for_tick(3) == 0.0 and fake.t == pytest.approx(0.325)
    fake.t += 0.01
    assert clock.scans_out(3) == 0.0
    assert clock.deadline(4) == pytest.approx(0.425)     # no catch-up: the slip stays
    assert clock.slipped_s == pytest.approx(0.025) and clock.overruns == 0


def test_after_an_overrun_the_robots_still_get_their_window():
    fake = FakeTime(0.0)
    clock = PeriodClock(0.1, fake.now, fake.sleep, answer_window=0.5)
    clock.wait_for_tick(1)
    fake.t += 0.23                                      # the world held off the CPU for 2 periods
    assert clock.scans_out(1) == pytest.approx(0.18)    # deadline 2 was 0.2; now 0.33 + 0.05
    assert clock.deadline(2) == pytest.approx(0.38)
    assert clock.wait_for_tick(2) == 0.0 and clock.overruns == 0


def test_every_period_keeps_its_window_and_deadlines_only_move_later():
    rng = random.Random(11)
    for window in (0.0, 0.3, 0.75, 0.9):
        fake = FakeTime(0.0)
        clock = PeriodClock(0.1, fake.now, fake.sleep, answer_window=window)
        for k in range(1, 400):
            clock.wait_for_tick(k)
            fake.t += rng.choice([0.0, 0.01, 0.03, 0.06, 0.12, 0.3]) * rng.random()
            before = clock.deadline(k + 1)
            clock.scans_out(k)
            assert clock.deadline(k + 1) >= before                     # only ever later
            assert clock.deadline(k + 1) - fake.t >= window * 0.1 - 1e-12 or window == 0.0
            assert clock.deadline(k + 1) - clock.deadline(k) >= 0.1 - 1e-12
        if window == 0.0:
            assert clock.slipped_s == 0.0


@pytest.mark.parametrize("window", [-0.1, 1.0, math.nan])
def test_clock_refuses_a_bad_answer_window(window):
    with pytest.raises(ValueError, match="answer_window"):
        PeriodClock(0.1, answer_window=window)


def test_clock_refuses_a_bad_period():
    for dt in (0.0, -1.0):
        with pytest.raises(ValueError):
            PeriodClock(dt)


@pytest.mark.parametrize("dt", [math.nan, math.inf])
def test_clock_refuses_a_non_finite_period(dt):
    with pytest.raises(ValueError):
        PeriodClock(dt)
