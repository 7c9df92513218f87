"""One period of the run, in one place: `Period` runs scan 0 and then every period k through
the clock mode's strategy (world_server/period_modes.py), with its parts passed in narrowly.

    start     scan 0 out, the period clock starts, step 0 recorded
    wait      the mode's: a deadline (perhaps held for the host), every answer, or the deadline alone
    close     the mode's: the answers move their bodies (or arrivals did), then sense
    end       process faults due now, scan k out, the public state (world_server/public_state.py),
              and the step recorded: `_record`, the one place a period's record entry is written

Every check on a command is the inbox's, behind `CommandInbox.offer` (world_server/inbox.py).
Timing and counts are typed (world_server/period_timing.py). Everything here runs on the loop's
thread; Zenoh threads only hand commands to the inbox and events to the log.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from world_server.clock import PeriodClock
from world_server.ground_truth import Observation, WorldCore
from world_server.host_stalls import HostStalls
from world_server.inbox import CommandInbox
from world_server.memory_policy import freeze_setup_objects
from world_server.period_modes import ClockMode, FreeRunning, Lockstep, RealTime
from world_server.period_timing import PeriodTiming, RunCounts
from world_server.public_state import StateOut
from world_server.run_log import RunLog
from world_server.scan_log import ScanLog
from world_server.scan_publishers import ScanRound
from world_server.slots import SlotTable

# Called once a step is recorded: (k, applied, observation), on the loop's thread.
OnStep = Callable[[int, np.ndarray, Observation], None]


@dataclass(frozen=True)
class PeriodParts:
    """What a period works on."""
    truth: WorldCore            # ground truth: observe, move
    inbox: CommandInbox         # the commands, checked, waiting for the close
    scans: ScanRound            # one publisher per slot
    log: RunLog                 # the record
    slots: SlotTable            # who holds which slot
    host: HostStalls            # the watch on the host's stalls
    state: StateOut             # the public state
    now: Callable[[], float]    # the record's clock: seconds since the world started
    scan_log: ScanLog           # what each robot was sent and answered (--record-scans; else off)


def clock_mode(name: str, parts: PeriodParts, counts: RunCounts, dt_s: float,
               lockstep_timeout_s: float) -> ClockMode:
    """The strategy for `name` (realtime, lockstep, free_running)."""
    p = parts
    if name == "realtime":
        return RealTime(p.truth, p.inbox, p.slots, p.scans, counts, p.host, dt_s)
    if name == "lockstep":
        return Lockstep(p.truth, p.inbox, p.slots, p.scans, counts, lockstep_timeout_s)
    if name == "free_running":
        free = FreeRunning(p.truth, p.inbox, p.slots, p.scans, counts)
        p.inbox.on_arrival = free.arrive        # commands move bodies as they come
        return free
    raise ValueError(f"no clock mode {name!r}")


@dataclass
class Schedule:
    """The run's shape as the period sees it."""
    steps: int
    dt_s: float
    answer_window: float                # share of dt the robots are owed (world_server/clock.py)
    kill_world_at: int | None = None    # a world fault: SIGKILL itself once step k is recorded


class Period:
    def __init__(self, parts: PeriodParts, mode: ClockMode, counts: RunCounts, schedule: Schedule,
                 hooks: list[Callable[[int], None]], on_step: OnStep | None = None):
        self.parts, self.mode, self.counts, self.schedule = parts, mode, counts, schedule
        self.hooks = hooks                  # process faults due at step k (run before scan k)
        self.on_step = on_step
        self.clock: PeriodClock | None = None   # from scan 0 on

    def run(self) -> None:
        """Scan 0, then every period."""
        clock = self.start()
        for k in range(1, self.schedule.steps + 1):
            self.one(k, clock)

    def start(self) -> PeriodClock:
        """Scan 0 out, then the clock: period 1 is a whole period for the robots."""
        p = self.parts
        freeze_setup_objects()
        obs = p.truth.observe()
        self._publish(0, obs)
        self.clock = clock = PeriodClock(self.schedule.dt_s, answer_window=self.schedule.answer_window)
        p.host.begin(clock.t0)
        nobody = np.zeros(len(p.truth.positions), bool)
        self._state(0, obs, nobody, None)
        self._record(0, nobody, obs, None, None)
        return clock

    def one(self, k: int, clock: PeriodClock) -> None:
        """Period k: wait, close, end."""
        t_wait = time.monotonic()
        waited = self.mode.wait(k, clock)
        timing = PeriodTiming(wait_s=time.monotonic() - t_wait, late_s=waited.late_s, woke_s=waited.woke_s,
                              held_s=waited.held_s, stall_s=self.parts.host.period(time.monotonic()))
        obs, applied, moves = self.mode.close(k, timing)
        self._end(k, clock, obs, applied, timing, moves)

    def _end(self, k: int, clock: PeriodClock, obs: Observation, applied: np.ndarray, timing: PeriodTiming,
             moves: np.ndarray | None) -> None:
        """The rest of period k: faults due at k, scan k out (not after the last step), step k
        recorded. The scans go first: they are what the robots wait for; the public state and the
        record can wait."""
        self._faults_due(k, obs, applied, timing, moves)
        if k != self.schedule.steps:
            timing.publish_s = self._publish(k, obs)
            timing.publish_cpu_s = self.parts.scans.cpu_s
            timing.slip_s = clock.scans_out(k)      # 0: no window
        else:
            timing.publish_cpu_s = 0.0
        timing.state_s = self._state(k, obs, applied, timing)
        self._record(k, applied, obs, timing, moves)

    def _faults_due(self, k: int, obs: Observation, applied: np.ndarray, timing: PeriodTiming,
                    moves: np.ndarray | None) -> None:
        """Process faults due at step k act before scan k goes out (a robot crashed at k never
        sees scan k); a world killed at k records step k first."""
        for hook in self.hooks:
            hook(k)
        if self.schedule.kill_world_at == k:
            log = self.parts.log
            self._record(k, applied, obs, timing, moves)
            log.drain()
            log.write({"type": "fault", "kind": "kill_world", "step": k, "t": self.parts.now()})
            os.kill(os.getpid(), signal.SIGKILL)

    def _publish(self, seq: int, obs: Observation) -> float:
        """Scan `seq` to every held slot; returns the seconds it took."""
        p = self.parts
        tenants, t = p.slots.tenants(), p.now()
        p.scan_log.sent(seq, obs, tenants, t)
        return p.scans.publish(seq, obs, tenants, t)

    def _state(self, k: int, obs: Observation, applied: np.ndarray, timing: PeriodTiming | None) -> float:
        """Step k's public state (once the scans are out); returns the seconds it took."""
        p = self.parts
        return p.state.period(k, p.now(), p.truth.positions, obs.pairs, applied, p.slots.held(), timing)

    def _record(self, k: int, applied: np.ndarray, obs: Observation, timing: PeriodTiming | None,
                moves: np.ndarray | None) -> None:
        """Step k's record entry and (past step 0) its timing: the one place they are written."""
        p = self.parts
        p.log.step(k, p.truth.positions, applied, obs.pairs, timing, moves, p.truth.leader_at_end())
        for entry in p.scan_log.entries(k):
            p.log.write(entry)
        if self.on_step is not None:
            self.on_step(k, applied, obs)
