"""The world's period clock: absolute deadlines on a monotonic clock, so periods never drift.

Period k ends at t0 + k * dt. If the world's own work for a period is not done by the next
deadline, that is an overrun: it is counted and the next tick runs at once; deadlines stay
where they were (no slipping of the whole schedule, no hidden catch-up).
"""

from __future__ import annotations

import math
import time
from typing import Callable


class PeriodClock:
    def __init__(self, dt_s: float, now: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep):
        if not math.isfinite(dt_s) or dt_s <= 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        self.dt_s = dt_s
        self._now = now
        self._sleep = sleep
        self.t0 = now()
        self.overruns = 0

    def deadline(self, k: int) -> float:
        return self.t0 + k * self.dt_s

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
