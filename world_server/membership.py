"""Who is in the run: liveliness tokens, join queries and slots.

Runs on Zenoh's threads; everything it learns goes to the world loop as events (`join`,
`leave`) through a thread-safe queue, so only the loop writes the record.
"""

from __future__ import annotations

import queue
import threading
from typing import Callable

from swarm_contract.drops import DropCounter
from swarm_contract.hostclock import boot_id, same_clock
from swarm_contract.keys import Keys
from swarm_contract.scenario import Scenario
from swarm_contract.wire import (Refusal, Welcome, WireError, decode_join_request, encode_refusal,
                                 encode_welcome)
from world_server.slots import SlotTable


class Membership:
    def __init__(self, scenario: Scenario, keys: Keys, drops: DropCounter,
                 events: "queue.SimpleQueue[dict]", now: Callable[[], float],
                 on_leave: Callable[[int], None]):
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
        self._boot_id = boot_id()

    def on_liveliness(self, sample) -> None:
        zid = self.keys.zid_of_robot_alive(str(sample.key_expr))
        if zid is None:
            return
        if str(sample.kind).endswith("PUT"):
            with self._lock:
                self._alive.add(zid)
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
        def refuse(reason: str) -> None:
            query.reply(self.keys.join, encode_refusal(Refusal(reason)))
        try:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            request = decode_join_request(payload)
        except WireError as exc:
            self.drops.drop(exc.kind, f"join request: {exc}")
            return refuse(f"malformed join request ({exc.kind})")
        with self._lock:
            alive = request.zid in self._alive
        if not alive:
            return refuse("declare your liveliness token before joining")
        assigned = self.slots.assign(request.zid, request.pid, request.host,
                                     same_clock(request.boot_id, self._boot_id))
        if assigned is None:
            return refuse(f"all {self.n} slots are held")
        slot, tenant, is_new = assigned
        welcome = Welcome(slot, tenant.lease, self.scenario.robot_params(slot))
        query.reply(self.keys.join, encode_welcome(welcome))
        if is_new:
            self.events.put({"type": "join", "slot": slot, "pid": request.pid,
                             "host": request.host, "zid": request.zid,
                             "same_clock": tenant.same_clock, "t": self.now()})
