"""Who is in the run: liveliness tokens, join queries and slots.

Runs on Zenoh's threads; everything it learns goes to the world loop as events (`join`,
`leave`) through a thread-safe queue, so only the loop writes the record.

The open bus: a robot declares its token (its session id) and then asks; the world gives it the
lowest free slot. The locked bus (`bus` set, world_server/locked_bus.py): a newcomer may only
ask; the world reserves the lowest free slot that has a tenancy left and answers with that
tenancy's credential; the robot reopens its session as that user and declares the tenancy's
token, and only then holds the slot (the `join` event). A robot in its slot that asks again
proves which slot is its own by the slot's lease (a claim), and is given the same welcome back.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable

from swarm_runtime.drop_counter import DropCounter
from swarm_contract.clock_domain import boot_id, same_clock
from swarm_contract.keys import Keys
from swarm_contract.scenario import Scenario
from swarm_contract.wire import (JoinRequest, Refusal, Welcome, WireError, decode_join_request,
                                 encode_refusal, encode_welcome)
from world_server.slots import SlotTable, Tenant

# Locked bus: how long a reserved slot waits for its tenancy's token before another robot may
# have it (the robot closes its newcomer session and opens its slot's, a TLS handshake each; a
# token that comes later still takes the slot if nobody reserved it since). A lapse costs no
# tenancy: only a token spends one.
RESERVATION_S = 3.0


def max_pending(n_slots: int) -> int:
    """Locked bus: reservations that may wait for their token at once (a flood of joins holds
    at most these, each for RESERVATION_S)."""
    return max(8, n_slots // 4)


class Membership:
    def __init__(self, scenario: Scenario, keys: Keys, drops: DropCounter,
                 events: queue.SimpleQueue[dict], now: Callable[[], float],
                 on_leave: Callable[[int], None], bus=None):
        self.scenario = scenario
        self.keys = keys
        self.n = scenario.robots.count
        self.slots = SlotTable(self.n)
        self.drops = drops
        self.events = events
        self.now = now
        self.on_leave = on_leave
        self._alive: set[str] = set()
        self._lock = threading.Lock()
        self._quota_lock = threading.Lock()     # a host's count and its reservation, as one step
        self._boot_id = boot_id()
        self.bus = bus      # LockedBus or None

    def on_liveliness(self, sample) -> None:
        zid = self.keys.zid_of_robot_alive(str(sample.key_expr))
        if zid is None:
            return
        if str(sample.kind).endswith("PUT"):
            with self._lock:
                self._alive.add(zid)
            if self.bus is not None and (confirmed := self.slots.confirm(zid)):
                slot, tenant = confirmed
                self.bus.tenancies.count(slot, tenant.tenancy)
                self._joined(slot, tenant)
            return
        with self._lock:
            self._alive.discard(zid)
        released = self.slots.release(zid)
        if released:
            slot, tenant = released
            self.events.put({"type": "leave", "slot": slot, "pid": tenant.pid, "host": tenant.host,
                             "t": self.now(), "reason": "liveliness lost"})
            self.on_leave(slot)

    def on_join(self, query) -> None:
        def refuse(reason: str, retry: bool = False) -> None:
            query.reply(str(query.key_expr), encode_refusal(Refusal(reason, retry)))
        try:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            request = decode_join_request(payload)
        except WireError as exc:
            self.drops.drop(exc.kind, f"join request: {exc}")
            return refuse(f"malformed join request ({exc.kind})")
        same = same_clock(request.boot_id, self._boot_id)
        if self.bus is not None:
            via = self.bus.hosts.host_of(str(query.key_expr))
            with self._quota_lock:
                return self._join_locked(query, request, same, refuse, via)
        with self._lock:
            alive = request.zid in self._alive
        if not alive:
            return refuse("declare your liveliness token before joining")
        assigned = self.slots.assign(request.zid, request.pid, request.host, same)
        if assigned is None:
            return refuse(f"all {self.n} slots are held")
        slot, tenant, is_new = assigned
        query.reply(self.keys.join, encode_welcome(self._welcome(slot, tenant)))
        if is_new:
            self._joined(slot, tenant)

    def _join_locked(self, query, request: JoinRequest, same: bool, refuse, via: str | None) -> None:
        claim = request.claim
        answer_key = str(query.key_expr)
        if claim is not None and (tenant := self.slots.holder(claim.slot, claim.lease)):
            return query.reply(answer_key, encode_welcome(self._welcome(claim.slot, tenant)))
        self.slots.lapse(RESERVATION_S)
        quotas = self.bus.hosts.quotas
        if quotas and via is None:
            # a tenancy's user may ask here (its claim), but a new slot only comes by a host's quota
            return refuse(f"this run's robots join by their host's credential (swarm secure init --hosts "
                          f"{','.join(quotas)}); this one may only reclaim its own slot")
        if via is not None and sum(taken := self.slots.taken_via(via)) >= quotas[via]:
            held, waiting = taken
            # only a reservation of the host's that lapses frees room: then asking again helps
            return refuse(f"host {via}'s credential has its quota of {quotas[via]}: {held} slots are held by it, "
                          f"{waiting} reserved" + ("; retry" if waiting else ""), retry=waiting > 0)
        reserved = self.slots.reserve(request.pid, request.host, same, self.keys.tenancy_user,
                                      self.bus.tenancies.offer, max_pending(self.n), via)
        if reserved is None and (pending := self.slots.pending()):
            # a reservation lapses in seconds if its robot never comes: asking again may help
            return refuse(f"every free slot is reserved for a robot joining now ({pending} waiting "
                          f"for their token); retry", retry=True)
        if reserved is None:
            return refuse(f"all {self.n} slots are held or given out "
                          f"{self.bus.tenancies.per_slot} times (--tenancies)")
        query.reply(answer_key, encode_welcome(self._welcome(*reserved)))

    def command_route(self, offer: Callable[[int | None, bytes], None]) -> Callable:
        """The world's command subscription: each sample's slot and payload to `offer`
        (CommandInbox.offer). On the locked bus a command on a key of another tenancy than the
        slot's current one is dropped first (`wrong_tenancy`): an old tenant's key reaches
        nothing, whatever lease it carries."""
        def route(sample) -> None:
            key = str(sample.key_expr)
            slot = self.keys.slot_of_cmd(key)
            if self.bus is not None and slot is not None:
                tenant = self.slots.tenant(slot)
                if tenant is not None and key != self.keys.cmd(slot, tenant.tenancy):
                    self.drops.drop("wrong_tenancy", f"slot {slot}: command on {key}, the slot's tenancy is "
                                                     f"{tenant.tenancy}")
                    return
            offer(slot, sample.payload.to_bytes())
        return route

    def _welcome(self, slot: int, tenant: Tenant) -> Welcome:
        credential = None if tenant.tenancy is None else self.bus.credential(slot, tenant.tenancy)
        return Welcome(slot, tenant.lease, self.scenario.robot_params(slot), tenant.tenancy, credential)

    def _joined(self, slot: int, tenant: Tenant) -> None:
        self.events.put({"type": "join", "slot": slot, "pid": tenant.pid, "host": tenant.host,
                         "zid": tenant.zid, "same_clock": tenant.same_clock, "t": self.now()})
