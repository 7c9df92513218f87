"""Who holds which slot: robots arrive without identity and the world hands out free slots.

A slot is one body in the world. A robot process holds at most one slot for as long as its
liveliness token lives; when the token goes (the process died, paused too long, or left) the
slot becomes vacant and its body stands still until a fresh process takes it. Each tenancy has
a random lease that every command must carry, so a stale process that wakes up after its slot
was handed on cannot steer the new tenant's body.
"""

from __future__ import annotations

import secrets
import threading
from dataclasses import dataclass


@dataclass(frozen=True)
class Tenant:
    zid: str
    pid: int
    host: str
    lease: int
    same_clock: bool = False    # its monotonic clock is the world's (swarm_contract/hostclock.py)


class SlotTable:
    def __init__(self, n_slots: int):
        self._tenants: list[Tenant | None] = [None] * n_slots
        self._by_zid: dict[str, int] = {}
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)

    def assign(self, zid: str, pid: int, host: str,
               same_clock: bool = False) -> tuple[int, Tenant, bool] | None:
        """The lowest free slot for this process (or the one it already holds), or None if full.

        Returns (slot, tenant, is_new): a retried join gets the same slot and lease back.
        """
        with self._lock:
            if zid in self._by_zid:
                slot = self._by_zid[zid]
                return slot, self._tenants[slot], False
            for slot, tenant in enumerate(self._tenants):
                if tenant is None:
                    new = Tenant(zid, pid, host, secrets.randbits(62), same_clock)
                    self._tenants[slot] = new
                    self._by_zid[zid] = slot
                    self._changed.notify_all()
                    return slot, new, True
            return None

    def release(self, zid: str) -> tuple[int, Tenant] | None:
        """Vacate the slot held by this process; None if it held none."""
        with self._lock:
            slot = self._by_zid.pop(zid, None)
            if slot is None:
                return None
            tenant = self._tenants[slot]
            self._tenants[slot] = None
            self._changed.notify_all()
            return slot, tenant

    def tenant(self, slot: int) -> Tenant | None:
        with self._lock:
            return self._tenants[slot] if 0 <= slot < len(self._tenants) else None

    def lease_of(self, slot: int) -> int | None:
        tenant = self.tenant(slot)
        return None if tenant is None else tenant.lease

    def held(self) -> list[int]:
        """Slots that have a live robot now, ascending."""
        with self._lock:
            return [s for s, t in enumerate(self._tenants) if t is not None]

    def tenants(self) -> dict[int, Tenant]:
        with self._lock:
            return {s: t for s, t in enumerate(self._tenants) if t is not None}

    def wait_full(self, timeout_s: float) -> bool:
        """Block until every slot is held or the timeout passes; True if full."""
        with self._changed:
            return self._changed.wait_for(lambda: None not in self._tenants, timeout=timeout_s)

    def wait_empty(self, timeout_s: float) -> bool:
        """Block until no slot is held or the timeout passes; True if empty."""
        with self._changed:
            return self._changed.wait_for(lambda: not self._by_zid, timeout=timeout_s)
