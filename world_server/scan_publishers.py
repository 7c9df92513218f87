"""A round of scans: every held slot's private scan of one period, on that slot's own key.

One publisher per slot (Zenoh's matching status of each tells the world when its robot listens),
declared when the world opens; on the locked bus, on the key of the slot's current tenancy,
declared again when the slot is given to someone else. A scan is packed straight from the observation's lists (the
world's hot path: no Scan object). With network faults on, each scan goes through their dice,
and a scan dropped on purpose excuses its slot from answering in lockstep.
"""

from __future__ import annotations

import time
from functools import partial
from collections.abc import Callable
from typing import Any

import numpy as np

from swarm_contract.keys import Keys
from swarm_contract.wire import pack_scan
from swarm_runtime.zenoh_session import undeclare_all
from world_server.ground_truth import Observation
from world_server.slots import Tenant

SCAN_TIMES_KEPT = 1000      # free running: ages beyond 1000 periods are moot


class ScanRound:
    def __init__(self, n: int, netfaults, excuse: Callable[[int, int], None]):
        self.publishers: list = []
        self._tenancy_of: list[int | None] = [None] * n     # the tenancy each publisher is on
        self._session: Any = None                  # a zenoh.Session once declared
        self._keys: Keys | None = None
        self.published_at = np.full(n, np.nan)      # (n,) monotonic time each slot's scan left
        self.scan_times: dict[int, float] = {}      # seq -> monotonic time its round began
        self.cpu_s = 0.0                            # the last round's CPU time on the loop's thread
        self._netfaults = netfaults
        self._excuse = excuse                       # (slot, seq): the inbox need not wait for it

    def declare(self, session, keys: Keys, n: int, tenancies: bool = False) -> None:
        """`tenancies`: the locked bus, where each publisher is declared with its tenant."""
        self._session, self._keys = session, keys
        self.publishers = [None if tenancies else session.declare_publisher(keys.scan(slot))
                           for slot in range(n)]

    def _publisher(self, slot: int, tenancy: int | None):
        publisher = self.publishers[slot]
        if publisher is None or self._tenancy_of[slot] != tenancy:
            if publisher is not None:
                undeclare_all([publisher])
            assert self._session is not None and self._keys is not None     # declared before a round
            publisher = self.publishers[slot] = self._session.declare_publisher(self._keys.scan(slot, tenancy))
            self._tenancy_of[slot] = tenancy
        return publisher

    def listening(self, tenants: dict[int, Tenant]) -> bool:
        """Every one of these slots' robots has its scan subscription in place."""
        return all(self._publisher(s, t.tenancy).matching_status.matching for s, t in tenants.items())

    def publish(self, seq: int, obs: Observation, tenants: dict[int, Tenant], t: float) -> float:
        """Scan `seq` (world clock `t`) to every held slot; returns the seconds it took."""
        started, cpu = time.perf_counter(), time.thread_time()
        self.scan_times[seq] = time.monotonic()
        self.scan_times.pop(seq - SCAN_TIMES_KEPT, None)
        fixes = obs.fixes.tolist()
        # Each period starts the round at another slot: putting hundreds of scans takes a few
        # ms, and no robot should always be the last to hear (and so the first to miss).
        held = list(tenants)
        start = seq % len(held) if held else 0
        order = held[start:] + held[:start]
        scans, stamps, now = obs.scans, [], time.monotonic
        ranges = obs.ranges         # (n, B) uint16 readings, None: no range finder (no field)
        for slot in order:
            payload = pack_scan(slot, seq, t, scans[slot].tolist(), fixes[slot],
                                None if ranges is None else ranges[slot].tobytes())
            publisher = self._publisher(slot, tenants[slot].tenancy)
            stamps.append(now())
            if self._netfaults is None:
                publisher.put(payload)
            elif not self._netfaults.deliver("scan", slot, seq, partial(publisher.put, payload)):
                self._excuse(slot, seq)
        self.published_at[order] = stamps      # one numpy write, not one per slot
        # On this thread's CPU: the rest of the wall time was spent waiting for a CPU (the
        # robots it has just woken, the world's own Zenoh threads sending what it put).
        self.cpu_s = time.thread_time() - cpu
        return time.perf_counter() - started

    def undeclare(self) -> None:
        undeclare_all([p for p in self.publishers if p is not None])
        self.publishers = []
