"""The world's period clock: absolute deadlines on a monotonic clock, so periods never drift.

Period k ends at t0 + k * dt + slip. If the world's own work for a period is not done by the
next deadline, that is an overrun: it is counted and the next tick runs at once; deadlines are
never moved earlier to catch up (no hidden catch-up). On a strict clock a late world still
leaves the robots less of their period; that is what the answer window is for.

The answer window. Every period owes the robots ``answer_window * dt`` to answer, counted from
the moment the world's last scan of the period is out. When the world itself is late (its
thread woke late, its sensing was held off the CPU, it overran), the deadline is moved out by
what is missing and the schedule stays moved: the period stretches instead of cutting the
robots' time, so the world's own lateness never leaves the robots less than their window.
``slipped_s`` is the total; ``real_time_factor`` says what that did to the run.
``answer_window = 0`` is a strict wall clock: the deadlines never move.

Holding for the host. A period may also be held open past its deadline for time the host took
from the robots (world_server/host_stalls.py); ``hold`` moves the schedule by that much too,
and ``held_s`` is its part of ``slipped_s``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable


class PeriodClock:
    def __init__(self, dt_s: float, now: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep, answer_window: float = 0.0):
        if not math.isfinite(dt_s) or dt_s <= 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        if not 0.0 <= answer_window < 1.0:
            raise ValueError(f"answer_window must be in [0, 1), got {answer_window}")
        self.dt_s = dt_s
        self.answer_window_s = answer_window * dt_s
        self._now = now
        self._sleep = sleep
        self.t0 = now()
        self.overruns = 0
        self.slipped_s = 0.0
        self.held_s = 0.0
        self.scans_out_at = self.t0     # when the last period's scans were all out

    def deadline(self, k: int) -> float:
        return self.t0 + k * self.dt_s + self.slipped_s

    def elapsed(self) -> float:
        return self._now() - self.t0

    def wait_for_tick(self, k: int) -> float:
        """Sleep until period k's deadline; returns how late we are (0 if on time)."""
        late = self._now() - self.deadline(k)
        if late > 0:
            self.overruns += 1
            return late
        while True:
            remaining = self.deadline(k) - self._now()
            if remaining <= 0:
                return 0.0
            self._sleep(remaining)

    def woke_after(self, k: int) -> float:
        """How long after period k's deadline it is now (the OS's wake-up delay included)."""
        return max(0.0, self._now() - self.deadline(k))

    def scans_out(self, k: int) -> float:
        """Period k's scans are all out: keep the robots' answer window before deadline k + 1.
        Returns the slip this caused (0 when the window was there)."""
        self.scans_out_at = now = self._now()
        short = self.answer_window_s - (self.deadline(k + 1) - now)
        if self.answer_window_s == 0 or short <= 0:     # a strict clock never moves
            return 0.0
        self.slipped_s += short
        return short

    def hold(self, held_s: float) -> None:
        """The period was held open `held_s` past its close: later deadlines move as far."""
        if held_s > 0:
            self.slipped_s += held_s
            self.held_s += held_s


def real_time_factor(scheduled_s: float, slipped_s: float) -> float:
    """Scheduled time over scheduled time plus the stretch: 1.0 when real time was kept."""
    return scheduled_s / (scheduled_s + slipped_s) if scheduled_s > 0 else 1.0
