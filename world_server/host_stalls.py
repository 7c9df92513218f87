"""What the world does with the host's stalls: records them per period and, where it may, gives
the robots back the time the host took from them.

Giving back. At a deadline with answers still missing, the world holds the period open for as
long as some CPU was held by the host since the period's scans went out (less what the world's
own late wake-up already gave), answers arriving all the while; then the schedule moves by the
hold, as it does for the answer window (world_server/clock.py). Only then: a period in which
every robot answered, or no CPU stalled, closes on time, so a slow robot is still late. Only
with a real-time watcher (a "normal" one's lateness may be the guest's own load, which is the
study, not the host) and only on a clock with an answer window (a strict one never moves).
At most `hold_cap` (three periods, a quarter second at least) past the deadline, however long
the host keeps stalling: a stall of 200 ms during which the world's own thread was held too
(with the GIL: the robots' commands waited in Zenoh for the callback thread) made the world
wake 144 ms late, and a cap of one period left nothing to give back for the 190 commands that
had reached the world in time.
"""

from __future__ import annotations

import time

from world_server.stallwatch import StallWatch


def hold_cap(dt_s: float) -> float:
    """The longest a period is held open for the host, past its deadline."""
    return max(3 * dt_s, 0.25)


def give_back(stalled_s, answered_within, now, since_s: float, cap_s: float) -> float:
    """Hold a period open while answers are missing and the host took time from the robots.

    `stalled_s()`: host-stall time since the period's scans went out (ongoing stalls included);
    `answered_within(t)`: True once every held slot has answered, waiting up to t s; `since_s`:
    the scheduled close. Holds until `since_s` + the stall time (at most `cap_s`); a stall
    during the hold extends it. Returns how long it held, from the call (0 if it did not).
    """
    start, held = now(), False
    while not answered_within(0.0):
        owed = min(stalled_s(), cap_s) - (now() - since_s)
        if owed <= 0.0:
            break
        held = True
        if answered_within(owed):
            break
    return now() - start if held else 0.0


class HostStalls:
    """The world's watch on the host, for one run: `setting` from [timing] host_stalls."""

    def __init__(self, setting: str, watched: bool, may_give_back: bool):
        """`watched`: a real-time run (lockstep time is not the wall's); `may_give_back`: on a
        clock with an answer window."""
        self.watch = StallWatch.start() if watched and setting != "off" else None
        self.giving_back = (setting == "give-back" and may_give_back and self.watch is not None
                            and self.watch.mode == "realtime")
        self.stalled_s = 0.0       # in all, over the periods recorded
        self._since: float | None = None

    def header(self) -> dict:
        """For the record's `timing` header: what was done, and how the host was watched."""
        done = "give-back" if self.giving_back else "record" if self.watch is not None else "off"
        return {"host_stalls": done, "stall_watch": self.watch.mode if self.watch else None}

    def hold(self, since_s: float, scans_out_at: float, answered_within, cap_s: float) -> float:
        """At a deadline (`since_s`): how long the period was held open for the host (0: none)."""
        watch = self.watch
        if not self.giving_back or watch is None or watch.mode != "realtime":   # a watcher died: no more
            return 0.0
        return give_back(lambda: watch.stalled_between(scans_out_at), answered_within,
                         time.monotonic, since_s, cap_s)

    def begin(self, t: float) -> None:
        """The run's clock starts: period 1 counts its stalls from here."""
        self._since = t

    def period(self, closed_at: float) -> float:
        """Host-stall time since the previous period's close, which is what step k's entry says."""
        if self.watch is None:
            return 0.0
        since, self._since = self._since, closed_at
        stalled = self.watch.stalled_between(since, closed_at) if since is not None else 0.0
        self.stalled_s += stalled
        return stalled

    def close(self) -> None:
        if self.watch is not None:
            self.watch.close()
