"""A round of scans: every held slot's private scan of one period, on that slot's own key.

One publisher per slot, declared when the world opens (Zenoh's matching status of each tells
the world when its robot listens). A scan is packed straight from the observation's lists (the
world's hot path: no Scan object). With network faults on, each scan goes through their dice,
and a scan dropped on purpose excuses its slot from answering in lockstep.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from swarm_contract.keys import Keys
from swarm_contract.wire import pack_scan
from swarm_contract.zenoh_config import undeclare_all
from world_server.core import Observation

SCAN_TIMES_KEPT = 1000      # free running: ages beyond 1000 periods are moot


class ScanRound:
    def __init__(self, n: int, netfaults, excuse: Callable[[int, int], None]):
        self.publishers: list = []
        self.published_at = np.full(n, np.nan)      # (n,) monotonic time each slot's scan left
        self.scan_times: dict[int, float] = {}      # seq -> monotonic time its round began
        self._netfaults = netfaults
        self._excuse = excuse                       # (slot, seq): the inbox need not wait for it

    def declare(self, session, keys: Keys, n: int) -> None:
        self.publishers = [session.declare_publisher(keys.scan(slot)) for slot in range(n)]

    def listening(self, slots: list[int]) -> bool:
        """Every one of these slots' robots has its scan subscription in place."""
        return all(self.publishers[s].matching_status.matching for s in slots)

    def publish(self, seq: int, obs: Observation, held: list[int], t: float) -> float:
        """Scan `seq` (world clock `t`) to every held slot; returns the seconds it took."""
        started = time.perf_counter()
        self.scan_times[seq] = time.monotonic()
        self.scan_times.pop(seq - SCAN_TIMES_KEPT, None)
        fixes = obs.fixes.tolist()
        # Each period starts the round at another slot: putting hundreds of scans takes a few
        # ms, and no robot should always be the last to hear (and so the first to miss).
        start = seq % len(held) if held else 0
        for slot in held[start:] + held[:start]:
            payload = pack_scan(slot, seq, t, obs.scans[slot].tolist(), fixes[slot])
            publisher = self.publishers[slot]
            self.published_at[slot] = time.monotonic()
            if self._netfaults is None:
                publisher.put(payload)
            elif not self._netfaults.deliver("scan", slot, seq, lambda: publisher.put(payload)):
                self._excuse(slot, seq)
        return time.perf_counter() - started

    def undeclare(self) -> None:
        undeclare_all(self.publishers)
        self.publishers = []
