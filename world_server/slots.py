"""Who holds which slot: robots arrive without identity and the world hands out free slots.

A slot is one body in the world. A robot process holds at most one slot for as long as its
liveliness token lives; when the token goes (the process died, paused too long, or left) the
slot becomes vacant and its body stands still until a fresh process takes it. Each tenancy has
a random lease that every command must carry, so a stale process that wakes up after its slot
was handed on cannot steer the new tenant's body.

On the locked bus a robot joins as a newcomer and only then opens its slot's own session, so a
slot is first reserved for a tenancy (`reserve`) and held once that tenancy's token shows
(`confirm`); a reservation whose token never comes lapses (`lapse`), and a token that comes
late still takes its slot if nobody has reserved it since.
"""

from __future__ import annotations

import dataclasses
import secrets
import threading
import time
from dataclasses import dataclass
from collections.abc import Callable


@dataclass(frozen=True)
class Tenant:
    zid: str
    pid: int
    host: str
    lease: int
    same_clock: bool = False    # its monotonic clock is the world's (swarm_contract/clock_domain.py)
    tenancy: int | None = None  # locked bus: which time the slot is given out
    reserved_at: float | None = None    # locked bus: reserved then (monotonic), not held yet
    via: str | None = None      # locked bus, --hosts: the robot host whose own newcomer asked


class SlotTable:
    def __init__(self, n_slots: int):
        self._tenants: list[Tenant | None] = [None] * n_slots
        self._by_zid: dict[str, int] = {}
        self._lapsed: dict[str, tuple[int, Tenant]] = {}    # locked bus: user -> its lapsed reservation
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
                return slot, self._indexed(slot), False
            for slot, tenant in enumerate(self._tenants):
                if tenant is None:
                    new = Tenant(zid, pid, host, secrets.randbits(62), same_clock)
                    self._tenants[slot] = new
                    self._by_zid[zid] = slot
                    self._changed.notify_all()
                    return slot, new, True
            return None

    def reserve(self, pid: int, host: str, same_clock: bool, user_of: Callable[[int, int], str],
                tenancy_of: Callable[[int], int | None], max_pending: int,
                via: str | None = None) -> tuple[int, Tenant] | None:
        """Locked bus: the lowest free slot that has a tenancy left, reserved for the tenancy's
        user (`user_of(slot, tenancy)`); None if every slot is held, reserved or used up, or
        `max_pending` reservations wait already."""
        with self._lock:
            if self._pending() >= max_pending:
                return None
            for slot, tenant in enumerate(self._tenants):
                if tenant is None and (tenancy := tenancy_of(slot)) is not None:
                    user = user_of(slot, tenancy)
                    new = Tenant(user, pid, host, secrets.randbits(62), same_clock, tenancy,
                                 reserved_at=time.monotonic(), via=via)
                    self._tenants[slot] = new
                    self._by_zid[user] = slot
                    self._lapsed.pop(user, None)
                    return slot, new
            return None

    def taken_via(self, via: str) -> tuple[int, int]:
        """Locked bus, --hosts: (held, reserved) slots that robot host `via`'s newcomer asked for."""
        with self._lock:
            mine = [t for t in self._tenants if t is not None and t.via == via]
            reserved = sum(1 for t in mine if t.reserved_at is not None)
            return len(mine) - reserved, reserved

    def pending(self) -> int:
        """Locked bus: reservations waiting for their token now."""
        with self._lock:
            return self._pending()

    def _pending(self) -> int:
        return sum(1 for t in self._tenants if t is not None and t.reserved_at is not None)

    def confirm(self, user: str) -> tuple[int, Tenant] | None:
        """Locked bus: the reserved tenancy's token showed; the slot is held from now on. A
        lapsed reservation whose slot nobody took since is held too (its robot was slow).
        None if `user` holds no reservation (already held, lapsed and taken, or unknown)."""
        with self._lock:
            slot = self._by_zid.get(user)
            if slot is None and (late := self._lapsed.pop(user, None)) is not None:
                slot, tenant = late
                if self._tenants[slot] is not None:
                    return None
                self._tenants[slot], self._by_zid[user] = tenant, slot
            reserved = None if slot is None else self._tenants[slot]
            if slot is None or reserved is None or reserved.reserved_at is None:
                return None
            self._tenants[slot] = held = dataclasses.replace(reserved, reserved_at=None)
            self._changed.notify_all()
            return slot, held

    def lapse(self, older_than_s: float) -> list[int]:
        """Locked bus: free the slots reserved longer ago than this whose token never came."""
        cutoff = time.monotonic() - older_than_s
        with self._lock:
            gone = [s for s, t in enumerate(self._tenants)
                    if t is not None and t.reserved_at is not None and t.reserved_at < cutoff]
            for slot in gone:
                lapsed = self._tenants[slot]
                assert lapsed is not None
                del self._by_zid[lapsed.zid]
                self._lapsed[lapsed.zid] = (slot, lapsed)
                self._tenants[slot] = None
            return gone

    def holder(self, slot: int, lease: int) -> Tenant | None:
        """The tenant of `slot` if its lease is `lease` (a robot proving the slot is its own)."""
        tenant = self.tenant(slot)
        return tenant if tenant is not None and tenant.lease == lease else None

    def release(self, zid: str) -> tuple[int, Tenant] | None:
        """Vacate the slot held by this process; None if it held none. A reservation is not
        held: a token of the same user going (another session of a lapsed reservation) leaves
        it to its own token or its lapse."""
        with self._lock:
            slot = self._by_zid.get(zid)
            tenant = None if slot is None else self._tenants[slot]
            if slot is None or tenant is None or tenant.reserved_at is not None:
                return None
            del self._by_zid[zid]
            self._tenants[slot] = None
            self._changed.notify_all()
            return slot, tenant

    def _indexed(self, slot: int) -> Tenant:
        """The tenant of a slot found through `_by_zid` (which indexes only held slots)."""
        tenant = self._tenants[slot]
        assert tenant is not None
        return tenant

    def tenant(self, slot: int) -> Tenant | None:
        """Who holds `slot` now (a reservation is not yet a hold)."""
        with self._lock:
            tenant = self._tenants[slot] if 0 <= slot < len(self._tenants) else None
            return tenant if tenant is not None and tenant.reserved_at is None else None

    def lease_of(self, slot: int) -> int | None:
        tenant = self.tenant(slot)
        return None if tenant is None else tenant.lease

    def held(self) -> list[int]:
        """Slots that have a live robot now, ascending."""
        with self._lock:
            return [s for s, t in enumerate(self._tenants) if t is not None and t.reserved_at is None]

    def tenants(self) -> dict[int, Tenant]:
        with self._lock:
            return {s: t for s, t in enumerate(self._tenants) if t is not None and t.reserved_at is None}

    def wait_full(self, timeout_s: float) -> bool:
        """Block until every slot is held or the timeout passes; True if full."""
        with self._changed:
            return self._changed.wait_for(
                lambda: all(t is not None and t.reserved_at is None for t in self._tenants), timeout=timeout_s)

    def wait_empty(self, timeout_s: float) -> bool:
        """Block until no slot is held or the timeout passes; True if empty."""
        with self._changed:
            return self._changed.wait_for(lambda: not self._by_zid, timeout=timeout_s)
