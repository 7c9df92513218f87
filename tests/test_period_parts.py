"""The period's typed parts without Zenoh: the `timing` entry as the record has always had it,
the run's counts, and the inbox's one entry point in free running (docs/architecture.md)."""

from __future__ import annotations

import io

import numpy as np

from swarm_contract.wire import Command, encode_command
from swarm_runtime.drop_counter import DropCounter
from world_server.inbox import CommandInbox
from world_server.period_timing import PeriodTiming, RunCounts, refused_row
from world_server.slots import SlotTable, Tenant

NAN = np.nan


def test_timing_entry_keeps_the_record_format():
    timing = PeriodTiming(wait_s=0.1, late_s=0.0, woke_s=0.001, apply_s=0.002, move_s=0.003, sense_s=0.004,
                          tick_cpu_s=0.008, publish_s=0.005, publish_cpu_s=0.004,
                          latency_s=np.array([0.01, NAN]), compute_s=np.array([0.001, NAN]),
                          out_s=np.full(2, NAN), back_s=np.array([NAN, 0.002]), refused=[[1, 3, 0.0, 0.1, None, None]])
    entry = timing.entry(7, record_s=0.0005)
    assert list(entry) == ["type", "step", "wait_s", "late_s", "woke_s", "slip_s", "held_s", "stall_s", "apply_s",
                           "move_s", "sense_s", "publish_s", "state_s", "record_s", "tick_cpu_s", "publish_cpu_s",
                           "latency_s", "back_s", "refused", "compute_s"]   # no out_s: nobody on our clock
    assert entry["latency_s"] == [0.01, None] and entry["back_s"] == [None, 0.002]
    assert (entry["type"], entry["step"], entry["record_s"]) == ("timing", 7, 0.0005)


def test_a_killed_worlds_last_entry_has_no_publish_cpu():
    entry = PeriodTiming(latency_s=np.full(1, NAN), compute_s=np.full(1, NAN)).entry(3, 0.0)
    assert "publish_cpu_s" not in entry and "tick_cpu_s" not in entry and entry["publish_s"] == 0.0


def test_refused_row_keeps_clock_readings_only_for_the_same_tenant_on_our_clock():
    row = (0, 42, 5, 0.01, 0.001, -0.2, -0.1)
    assert refused_row(row, {0: Tenant("z", 1, "h", 42, same_clock=True)}) == [0, 5, 0.01, 0.001, -0.2, -0.1]
    assert refused_row(row, {0: Tenant("z", 1, "h", 43, same_clock=True)}) == [0, 5, 0.01, 0.001, None, None]
    assert refused_row(row, {}) == [0, 5, 0.01, 0.001, None, None]


def test_run_counts_tally():
    counts = RunCounts()
    counts.tally(applied=2, held=3, n=5)
    counts.tally(applied=3, held=3, n=5)
    assert (counts.applied, counts.missing, counts.vacant) == (5, 1, 4)


def test_free_running_inbox_hands_on_any_sent_scan_with_its_age():
    table = SlotTable(2)
    table.assign("z0", 100, "h")
    drops = DropCounter("test", stream=io.StringIO())
    arrived: list[tuple[int, int, int]] = []
    inbox = CommandInbox(2, table.lease_of, drops, on_arrival=lambda c, _t, age: arrived.append((c.slot, c.seq, age)))
    for k in (1, 2, 3):
        inbox.close_period(next_seq=k)

    def offer(seq: int) -> None:
        inbox.offer(0, encode_command(Command(slot=0, lease=table.lease_of(0), seq=seq, step=(0.1, 0.0))))
    offer(1)
    offer(3)
    offer(4)                                            # a scan not yet sent
    assert arrived == [(0, 1, 2), (0, 3, 0)]
    assert drops.counts() == {"future_seq": 1} and inbox.stale == 0


def test_run_cpu_reads_this_process_and_swarm_timing_reports_it_per_answer():
    import os

    from quietswarm.analysis.timing_stats import _cpu, _cpu_lines
    from world_server.robot_cpu import RunCpu, process_cpu_s
    assert process_cpu_s(os.getpid()) >= 0.0 and process_cpu_s(-1) is None
    cpu = RunCpu()
    assert cpu.end({}, 0) == {}                         # never started
    me = {0: Tenant("z", os.getpid(), "h", 1, same_clock=True), 1: Tenant("y", 1, "h", 2)}  # 1: elsewhere
    cpu.begin(me)
    sum(i * i for i in range(200_000))
    summary = cpu.end(me, answers=100)
    assert (summary["robots"], summary["held"], summary["answers"]) == (1, 2, 100)
    stats = _cpu({**summary, "robots_cpu_s": 0.01, "wall_s": 2.0})
    assert stats is not None and abs(stats["per_answer_s"] - 0.01 / 50) < 1e-12    # half the answers are its
    assert "CPU per answer (robots):" in _cpu_lines(stats)[0] and _cpu({}) is None
