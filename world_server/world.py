"""The world server: owner of ground truth, the router of the run, and its clock.

One period, k = 1 .. steps (docs/architecture.md draws it):
    wait for the deadline of period k (real time) or for every live robot's answer (lockstep)
    take the commands that answered scan k-1; stale and missing ones move nobody
    integrate them (capped at dm/2, stopped at contact), sense the new ground truth
    record step k, publish scan k to every held slot

Zenoh threads only decode and hand on (joins, liveliness, commands); every record write and every
change of positions happens on the loop's thread.
"""

from __future__ import annotations

import os
import queue
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from quietswarm.drops import DropCounter
from quietswarm.keys import Keys
from quietswarm.record import RecordWriter
from quietswarm.scenario import Scenario
from quietswarm.wire import (JoinRequest, Refusal, RobotParams, Scan, Stop, Welcome, WireError,
                             decode_join_request, encode_refusal, encode_scan, encode_stop,
                             encode_welcome)
from quietswarm.zenoh_config import ZenohArgs, open_session
from world_server.clock import PeriodClock
from world_server.header import record_header
from world_server.inbox import CommandInbox
from world_server.core import Observation, WorldCore
from world_server.slots import SlotTable


@dataclass(frozen=True)
class WorldOptions:
    record_path: Path
    zenoh: ZenohArgs
    keys: Keys = Keys()
    lockstep: bool = False
    require_all_joined: bool = True


@dataclass
class Progress:
    step: int
    steps: int
    links: int
    applied: int
    live: int


@dataclass
class Tally:
    applied: int = 0
    stale: int = 0
    missing: int = 0      # a live robot sent no fresh command in a period
    vacant: int = 0       # a slot had no robot in a period
    links_min: int | None = None
    links_max: int | None = None
    leader_reached_step: int | None = None
    extra: dict = field(default_factory=dict)


class WorldServer:
    def __init__(self, scenario: Scenario, options: WorldOptions,
                 on_progress: Callable[[Progress], None] | None = None):
        self.scenario = scenario
        self.options = options
        self.keys = options.keys
        self.on_progress = on_progress
        self.n = scenario.robots.count
        self.core = WorldCore(scenario)
        self.slots = SlotTable(self.n)
        self.drops = DropCounter("world")
        self.inbox = CommandInbox(scenario.dim, self.slots.lease_of, self.drops)
        self.events: queue.SimpleQueue[dict] = queue.SimpleQueue()   # from Zenoh threads
        self._alive: set[str] = set()
        self.tally = Tally()
        self.t_start = time.monotonic()
        self.record: RecordWriter | None = None
        self.clock: PeriodClock | None = None
        self.last_step = -1
        self.session = None
        self._held: list = []        # every declared Zenoh entity: dropping one undeclares it

    # ------------------------------------------------------------ wiring
    def open(self) -> None:
        self.record = RecordWriter(self.options.record_path)
        self.record.write(record_header(self.scenario, self.core.positions, os.getpid(),
                                        "lockstep" if self.options.lockstep else "realtime"))
        self.session = open_session(self.options.zenoh)
        s, k = self.session, self.keys
        self._held.append(s.liveliness().declare_token(k.world_alive))
        self._held.append(s.liveliness().declare_subscriber(k.robot_alive_all, self._on_liveliness,
                                                            history=True))
        self._held.append(s.declare_queryable(k.join, self._on_join))
        self._held.append(s.declare_subscriber(
            k.cmd_all, lambda sample: self.inbox.offer(k.slot_of_cmd(str(sample.key_expr)),
                                                       sample.payload.to_bytes())))
        self.publishers = [s.declare_publisher(k.scan(slot)) for slot in range(self.n)]

    def now(self) -> float:
        return time.monotonic() - self.t_start

    def _on_liveliness(self, sample) -> None:
        zid = self.keys.zid_of_robot_alive(str(sample.key_expr))
        if zid is None:
            return
        if str(sample.kind).endswith("PUT"):
            self._alive.add(zid)
            return
        self._alive.discard(zid)
        released = self.slots.release(zid)
        if released:
            slot, tenant = released
            self.events.put({"type": "leave", "slot": slot, "pid": tenant.pid, "host": tenant.host,
                             "t": self.now(), "reason": "liveliness lost"})
            self.inbox.wake()

    def _on_join(self, query) -> None:
        def refuse(reason: str) -> None:
            query.reply(self.keys.join, encode_refusal(Refusal(reason)))
        try:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            request = decode_join_request(payload)
        except WireError as exc:
            self.drops.drop(exc.kind, f"join request: {exc}")
            return refuse(f"malformed join request ({exc.kind})")
        if request.zid not in self._alive:
            return refuse("declare your liveliness token before joining")
        assigned = self.slots.assign(request.zid, request.pid, request.host)
        if assigned is None:
            return refuse(f"all {self.n} slots are held")
        slot, tenant, is_new = assigned
        query.reply(self.keys.join, encode_welcome(Welcome(slot, tenant.lease, self.params_for(slot))))
        if is_new:
            self.events.put({"type": "join", "slot": slot, "pid": request.pid,
                             "host": request.host, "zid": request.zid, "t": self.now()})

    def params_for(self, slot: int) -> RobotParams:
        return self.scenario.robot_params(slot)

    # ------------------------------------------------------------ the run
    def wait_for_robots(self) -> bool:
        """Wait (with the scenario's deadline) until every slot is held and listening.

        Listening is Zenoh's own matching status of the slot's scan publisher: a robot that has
        its slot but whose subscriber has not reached the router yet would miss scan 0.
        """
        deadline = time.monotonic() + self.scenario.run.join_timeout_s
        while time.monotonic() < deadline:
            self._drain_events()
            if self.slots.wait_full(min(0.05, max(0.0, deadline - time.monotonic()))) and \
                    all(self.publishers[s].matching_status.matching for s in range(self.n)):
                self._drain_events()
                return True
        self._drain_events()
        return False

    def run(self) -> dict:
        """All periods, then the summary (also written on Ctrl-C and SIGTERM)."""
        steps = self.scenario.run.steps
        clock = self.clock = PeriodClock(self.scenario.run.dt_s)
        reason = "completed"
        try:
            obs = self.core.observe()
            self._record_step(0, np.zeros(self.n, bool), obs)
            self._publish(0, obs)
            for k in range(1, steps + 1):
                if self.options.lockstep:
                    self.inbox.wait_for(self.slots.held, self.scenario.run.lockstep_timeout_s)
                else:
                    clock.wait_for_tick(k)
                obs = self._tick(k)
                if k < steps:
                    self._publish(k, obs)
        except KeyboardInterrupt:
            reason = "interrupted"
        return self.finish(reason)

    def _tick(self, k: int) -> Observation:
        answers = self.inbox.close_period(next_seq=k)
        steps = np.zeros_like(self.core.positions)  # (n, dim): no command, no motion
        applied = np.zeros(self.n, dtype=bool)
        held = set(self.slots.held())
        for slot, (cmd, _arrival) in answers.items():
            if slot in held:
                steps[slot] = cmd.step
                applied[slot] = True
        self.tally.applied += int(applied.sum())
        self.tally.missing += len(held) - int(applied[list(held)].sum()) if held else 0
        self.tally.vacant += self.n - len(held)
        self.core.move(steps)
        obs = self.core.observe()
        self._record_step(k, applied, obs)
        return obs

    def _publish(self, seq: int, obs: Observation) -> None:
        t = self.now()
        for slot in self.slots.held():
            scan = Scan(slot=slot, seq=seq, t_s=t, points=tuple(map(tuple, obs.scans[slot].tolist())),
                        fix=tuple(obs.fixes[slot].tolist()))
            self.publishers[slot].put(encode_scan(scan))

    def _record_step(self, k: int, applied: np.ndarray, obs: Observation) -> None:
        self._drain_events()
        n_links = len(obs.pairs)
        t = self.tally
        t.links_min = n_links if t.links_min is None else min(t.links_min, n_links)
        t.links_max = n_links if t.links_max is None else max(t.links_max, n_links)
        if t.leader_reached_step is None and self.core.leader_at_end():
            t.leader_reached_step = k
        self.last_step = k
        self.record.write({"type": "step", "step": k, "t": self.now(),
                           "positions": self.core.positions.tolist(), "applied": applied.tolist(),
                           "links": obs.pairs.tolist()})
        if self.on_progress:
            self.on_progress(Progress(k, self.scenario.run.steps, n_links, int(applied.sum()),
                                      len(self.slots.held())))

    def _drain_events(self) -> None:
        while True:
            try:
                event = self.events.get_nowait()
            except queue.Empty:
                return
            self.record.write(event)

    def _summary(self, reason: str) -> dict:
        t = self.tally
        overruns = self.clock.overruns if self.clock is not None else 0
        return {"type": "summary", "reason": reason, "steps": self.last_step,
                "commands_applied": t.applied, "commands_stale": self.inbox.stale,
                "commands_missing": t.missing, "commands_duplicate": self.inbox.duplicates,
                "slot_periods_vacant": t.vacant, "overruns": overruns,
                "links_min": t.links_min, "links_max": t.links_max,
                "leader_reached_end_step": t.leader_reached_step,
                "dropped": self.drops.counts(), "duration_s": self.now(), **t.extra}

    def finish(self, reason: str) -> dict:
        """Tell robots the run is over and close the record with its summary."""
        summary = self._summary(reason)
        if self.session is not None:
            try:
                self.session.put(self.keys.stop, encode_stop(Stop(summary["reason"])))
            except Exception:
                pass
        self._drain_events()
        self.record.write(summary)
        self.record.close()
        return summary

    def close(self) -> None:
        self._held.clear()
        self.publishers = []
        if self.session is not None:
            session, self.session = self.session, None
            session.close()
        if self.record is not None and not self.record.closed:
            self.record.close()
