"""How a period ends and closes, one strategy per clock mode (world_server/period.py runs them).

    wait    until the period may close: its deadline (real time, perhaps held for the host), every
            live robot's answer (lockstep), or its deadline alone (free running)
    close   the world's clock: the answers to the scan of the period now closing move their bodies
            (tick modes; stale and missing ones move nobody), or what arrivals moved since the last
            period is taken (free running); then sense

Each strategy gets only the parts it works on. The run's counts (`RunCounts`) are bumped here and
nowhere else.
"""

from __future__ import annotations

import threading
import time
from typing import NamedTuple, Protocol

import numpy as np

from swarm_contract.wire import Command
from world_server.clock import PeriodClock
from world_server.ground_truth import Observation, WorldCore
from world_server.host_stalls import HostStalls, hold_cap
from world_server.inbox import CommandInbox
from world_server.period_timing import ARRIVAL_TIMES, PeriodTiming, RunCounts, refused_row
from world_server.scan_publishers import ScanRound
from world_server.slots import SlotTable


class Waited(NamedTuple):
    late_s: float       # how late the tick was
    woke_s: float       # how long after the deadline the loop woke
    held_s: float       # how long the period was held open for the host


class Closed(NamedTuple):
    obs: Observation            # the new observation
    applied: np.ndarray         # (n,) bool: who moved
    moves: np.ndarray | None    # free running only: how many times each body moved


class ClockMode(Protocol):
    name: str

    def wait(self, k: int, clock: PeriodClock) -> Waited: ...

    def close(self, k: int, timing: PeriodTiming) -> Closed: ...


class TickClose:
    """The close of the tick modes: the answers to scan k - 1 move their bodies, then sense."""

    def __init__(self, truth: WorldCore, inbox: CommandInbox, slots: SlotTable, scans: ScanRound,
                 counts: RunCounts):
        self.truth, self.inbox, self.slots, self.scans, self.counts = truth, inbox, slots, scans, counts

    def close(self, k: int, timing: PeriodTiming) -> Closed:
        t0, cpu0 = time.perf_counter(), time.thread_time()
        tenants = self.slots.tenants()
        answers = self.inbox.close_period(next_seq=k, still_held=tenants)
        refused = self.inbox.take_refused()         # late answers to earlier scans
        n = len(self.truth.positions)
        steps = np.zeros_like(self.truth.positions)  # (n, dim): no command, no motion
        applied = np.zeros(n, dtype=bool)
        latency = np.full(n, np.nan)                # scan publication -> command arrival, s
        compute = np.full(n, np.nan)                # the robot's own time on it, s
        out = np.full(n, np.nan)                    # same clock only: publication -> robot heard
        back = np.full(n, np.nan)                   # same clock only: robot sent -> arrival
        published_at = self.scans.published_at
        for slot, (cmd, arrival) in answers.items():
            steps[slot] = cmd.step
            applied[slot] = True
            latency[slot] = arrival - published_at[slot]
            compute[slot] = cmd.compute_s
            if tenants[slot].same_clock:
                out[slot] = cmd.heard_at - published_at[slot]
                back[slot] = arrival - cmd.sent_at
        self.counts.tally(int(applied.sum()), len(tenants), n)
        t1 = time.perf_counter()
        self.truth.move(steps)
        t2 = time.perf_counter()
        obs = self.truth.observe()
        t3 = time.perf_counter()
        timing.apply_s, timing.move_s, timing.sense_s = t1 - t0, t2 - t1, t3 - t2
        timing.tick_cpu_s = time.thread_time() - cpu0
        timing.latency_s, timing.compute_s, timing.out_s, timing.back_s = latency, compute, out, back
        timing.refused = [refused_row(row, tenants) for row in refused]
        return Closed(obs, applied, None)


class RealTime(TickClose):
    """The default: period k ends at its deadline. When answers are missing and the host held a
    CPU since the scans went out, the period is held open for as long (world_server/host_stalls.py);
    the answer window may move the next deadline once the scans are out (world_server/clock.py)."""
    name = "realtime"

    def __init__(self, truth: WorldCore, inbox: CommandInbox, slots: SlotTable, scans: ScanRound,
                 counts: RunCounts, host: HostStalls, dt_s: float):
        super().__init__(truth, inbox, slots, scans, counts)
        self.host, self.cap_s = host, hold_cap(dt_s)

    def wait(self, k: int, clock: PeriodClock) -> Waited:
        late_s = clock.wait_for_tick(k)
        woke_s = clock.woke_after(k)
        held_s = self.host.hold(clock.deadline(k), clock.scans_out_at, self._all_answered, cap_s=self.cap_s)
        clock.hold(held_s)
        return Waited(late_s, woke_s, held_s)

    def _all_answered(self, timeout_s: float) -> bool:
        return self.inbox.wait_for(self.slots.held, timeout_s)


class Lockstep(TickClose):
    """`--lockstep`: period k ends as soon as every live robot has answered scan k - 1 (or after
    `run.lockstep_timeout_s`). No deadline, no window, no hold: fast, deterministic runs whose
    positions repeat bit for bit and equal the in-process reference (quietswarm.simulate)."""
    name = "lockstep"

    def __init__(self, truth: WorldCore, inbox: CommandInbox, slots: SlotTable, scans: ScanRound,
                 counts: RunCounts, timeout_s: float):
        super().__init__(truth, inbox, slots, scans, counts)
        self.timeout_s = timeout_s

    def wait(self, k: int, clock: PeriodClock) -> Waited:
        self.inbox.wait_for(self.slots.held, self.timeout_s)
        return Waited(0.0, 0.0, 0.0)


class FreeRunning:
    """Timing studies: every robot acts on its own clock and the world applies each command the
    moment it arrives, whatever scan it was based on (synchrony broken on purpose). A period only
    takes what the arrivals have done since the last one, senses, and publishes. `arrive` is the
    inbox's on_arrival (a Zenoh thread); per slot it keeps the last applied command's latency,
    compute, way out and way back for the period's entry."""
    name = "free_running"

    def __init__(self, truth: WorldCore, inbox: CommandInbox, slots: SlotTable, scans: ScanRound,
                 counts: RunCounts):
        self.truth, self.inbox, self.slots, self.scans, self.counts = truth, inbox, slots, scans, counts
        n = len(truth.positions)
        self._lock = threading.Lock()
        self._moves = np.zeros(n, dtype=int)                        # since the last step
        self._last = np.full((len(ARRIVAL_TIMES), n), np.nan)

    def arrive(self, cmd: Command, arrival: float, age: int) -> None:
        """Move this one body now (the inbox has checked the command and its slot)."""
        steps = np.zeros_like(self.truth.positions)
        steps[cmd.slot] = cmd.step
        with self._lock:
            self.truth.move(steps)
            self._moves[cmd.slot] += 1
            published = self.scans.scan_times.get(cmd.seq, np.nan)
            # The robot also held the scan until its own tick: latency = out + that + compute + back.
            tenant = self.slots.tenant(cmd.slot)
            shared = tenant is not None and tenant.same_clock
            self._last[:, cmd.slot] = (
                arrival - published, cmd.compute_s,
                cmd.heard_at - published if shared else np.nan,
                arrival - cmd.sent_at if shared else np.nan)
            self.counts.applied += 1
            self.counts.ages[age] += 1

    def wait(self, k: int, clock: PeriodClock) -> Waited:
        late_s = clock.wait_for_tick(k)
        return Waited(late_s, clock.woke_after(k), 0.0)

    def close(self, k: int, timing: PeriodTiming) -> Closed:
        t0 = time.perf_counter()
        self.inbox.close_period(next_seq=k)
        with self._lock:
            moves, self._moves = self._moves, np.zeros_like(self._moves)
            last, self._last = self._last, np.full_like(self._last, np.nan)
            t1 = time.perf_counter()
            obs = self.truth.observe()
        t2 = time.perf_counter()
        held = self.slots.held()
        self.counts.missing += int(np.sum(moves[held] == 0))
        self.counts.vacant += len(moves) - len(held)
        timing.apply_s, timing.move_s, timing.sense_s = t1 - t0, 0.0, t2 - t1
        timing.latency_s, timing.compute_s, timing.out_s, timing.back_s = last
        return Closed(obs, moves > 0, moves)
