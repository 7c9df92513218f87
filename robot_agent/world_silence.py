"""How long the world has said nothing to a robot, which is when the robot asks it whether its
slot is still its own (and, with no world answering for long enough, gives up).

Before the first scan a world may still be waiting for robots to join: that quiet is expected,
so it counts only once it has lasted `first_scan_grace_s`. A world killed before it began
would otherwise leave its robots waiting for ever.
"""

from __future__ import annotations

import math
import time


class Silence:
    def __init__(self, first_scan_grace_s: float = math.inf, now: float | None = None):
        self.first_scan_grace_s = first_scan_grace_s
        self._since = time.monotonic() if now is None else now   # the slot was taken
        self._heard_any = False

    def heard(self, at: float | None = None) -> None:
        """A scan arrived."""
        self._since = time.monotonic() if at is None else at
        self._heard_any = True

    def restart(self, at: float | None = None) -> None:
        """The world was asked: count again from here, as before (a first scan still owed
        gets its grace again)."""
        self._since = time.monotonic() if at is None else at

    def length(self, now: float | None = None) -> float:
        """Seconds of silence that count: since the last scan or ask; before the first scan,
        only what lies past the grace."""
        quiet = (time.monotonic() if now is None else now) - self._since
        return quiet if self._heard_any else max(0.0, quiet - self.first_scan_grace_s)
