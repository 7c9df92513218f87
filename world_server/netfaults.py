"""Network faults, injected by the world in the application (no netem on this kernel).

Every scan the world publishes and every command it receives goes through ``fate``: a list of
delays in seconds, one per copy to deliver. ``[]`` drops the message, ``[0.0]`` delivers it as
is, two entries duplicate it, a delay longer than the next message's reorders it. Delayed
copies are delivered by one timer thread. A command delivered after its period closed is
refused as stale by the inbox, like any late command: the fault layer never bypasses the
world's own checks.
"""

from __future__ import annotations

import heapq
import itertools
import threading
import time
from collections.abc import Callable

from swarm_contract.faults import Delay, FaultDice, FaultSpec


class DelayedDelivery:
    """Runs callables at their due time on one thread (delays are short: milliseconds)."""

    def __init__(self) -> None:
        self._heap: list = []
        self._order = itertools.count()
        self._cond = threading.Condition()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="delayed-delivery", daemon=True)
        self._thread.start()

    def after(self, delay_s: float, action: Callable[[], None]) -> None:
        with self._cond:
            heapq.heappush(self._heap, (time.monotonic() + delay_s, next(self._order), action))
            self._cond.notify()

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._closed and (not self._heap or self._heap[0][0] > time.monotonic()):
                    timeout = self._heap[0][0] - time.monotonic() if self._heap else None
                    self._cond.wait(timeout)
                if self._closed:
                    return
                _, _, action = heapq.heappop(self._heap)
            try:
                action()
            except Exception:       # a closed publisher at shutdown: nothing left to deliver to
                pass

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify()
        self._thread.join(timeout=1.0)


class NetworkFaults:
    def __init__(self, spec: FaultSpec, seed: int, dt_s: float, report: Callable[[dict], None]):
        self.spec = spec
        self.dice = FaultDice(seed)
        self.dt_s = dt_s
        self.report = report            # thread-safe sink of `fault` events
        self.delivery = DelayedDelivery()
        self.injected: dict[str, int] = {}
        self._lock = threading.Lock()

    def _note(self, kind: str, channel: str, slot: int, seq: int, **detail) -> None:
        with self._lock:
            self.injected[kind] = self.injected.get(kind, 0) + 1
        self.report({"type": "fault", "kind": kind, "channel": channel, "slot": slot,
                     "step": seq, **detail})

    def fate(self, channel: str, slot: int, seq: int) -> list[float]:
        """Delays (s) of the copies of this message to deliver; [] drops it."""
        spec = self.spec
        if spec.slots is not None and slot not in spec.slots:
            return [0.0]
        u = lambda draw: self.dice.uniform(channel, slot, seq, draw)
        drop = spec.drop_scan if channel == "scan" else spec.drop_command
        if u(0) < drop:
            self._note(f"drop_{channel}", channel, slot, seq)
            return []
        delay_spec: Delay | None = spec.delay_scan if channel == "scan" else spec.delay_command
        delay = 0.0
        if delay_spec is not None and u(1) < delay_spec.probability:
            delay = delay_spec.min_s + u(2) * (delay_spec.max_s - delay_spec.min_s)
            self._note(f"delay_{channel}", channel, slot, seq, delay_s=delay)
        if u(3) < spec.reorder:
            delay += 1.5 * self.dt_s     # past the next period's message of this slot
            self._note(f"reorder_{channel}", channel, slot, seq, delay_s=delay)
        copies = [delay]
        if u(4) < spec.duplicate:
            copies.append(delay + u(5) * self.dt_s)
            self._note(f"duplicate_{channel}", channel, slot, seq, delay_s=copies[-1])
        return copies

    def deliver(self, channel: str, slot: int, seq: int, action: Callable[[], None]) -> bool:
        """Deliver per this message's fate; False if it was dropped."""
        copies = self.fate(channel, slot, seq)
        for delay in copies:
            if delay <= 0.0:
                action()
            else:
                self.delivery.after(delay, action)
        return bool(copies)

    def close(self) -> None:
        self.delivery.close()
