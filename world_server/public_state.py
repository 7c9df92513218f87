"""The run's public state (swarm_contract/state.py) on ``{prefix}/state``, once a period.

Off the robots' critical path: the loop calls it after the period's scans are out and before
it writes the record, and hands the period to a thread of its own that encodes and puts it
(a put gives up the GIL, and on a busy world getting it back, with hundreds of commands
decoding on Zenoh's threads, took up to 26 ms of the loop's time at 300 robots). The thread
keeps only the newest period: one it has not sent yet when the next comes is dropped. The
publisher is of low priority and drops rather than blocks: a slow observer loses states.
Nobody listening (Zenoh's matching listener says so), nothing is encoded: only the mode tracker
runs, since switches fire in order and a
tracker that skipped periods would fall behind. The scene goes out with the first state an
observer can get and then once a second, for observers that come late.
"""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import zenoh

from swarm_contract.keys import Keys
from swarm_contract.mode_replay import ModeTracker, cost_names
from swarm_contract.scenario import Scenario
from swarm_contract.event_words import event_detail
from swarm_contract.state import (EVENT_TYPES, MAX_EVENTS, TIMING_KEYS, End, Event, Events, Scene, encode_end,
                                  encode_events, encode_scene, pack_state)
from swarm_runtime.zenoh_threads import on_network_thread
from world_server.period_timing import PeriodTiming


class StateOut:
    def __init__(self, scenario: Scenario, keys: Keys, mode: str):
        n = scenario.robots.count
        plans = {slot: scenario.group_of(slot).plan for slot in range(n)}
        names = cost_names(plans, list(scenario.costs))
        self.key = keys.state
        self.tracker = ModeTracker(n, plans, names)
        # One run from the next on the same prefix: an observer starts afresh on a new one.
        self.run = f"{scenario.name}:{os.getpid()}:{time.time_ns() // 1_000_000}"
        self.scene = encode_scene(Scene(
            run=self.run, name=scenario.name, n=n, dim=scenario.dim, leader=scenario.robots.leader,
            dt_s=scenario.run.dt_s, steps=scenario.run.steps, mode=mode,
            robot_diameter=scenario.sensing.robot_diameter,
            walls=np.array(scenario.walls, dtype=float).reshape(-1, 2, 2),
            waypoints=np.array(scenario.leader_path.waypoints, dtype=float),
            costs=tuple(names),
            kinds=tuple(scenario.costs[c].kind if c in scenario.costs else "" for c in names)))
        self.scene_every = max(1, round(1.0 / scenario.run.dt_s))     # periods: once a second
        self.publisher: zenoh.Publisher | None = None
        self.listening = False          # some observer matches the key (Zenoh tells us)
        self.last_step = -1
        self.sent = 0                   # states put (the thread's count)
        self.dropped = 0                # states superseded before the thread got to them
        self._cond = threading.Condition()
        self._job: tuple | None = None  # the newest period not yet put: a tuple, or ("end", ...)
        self._events: list[Event] = []  # joins, leaves, faults not yet put
        self._stopping = False
        self._thread: threading.Thread | None = None

    def declare(self, session: zenoh.Session) -> list:
        """The publisher, its matching listener and this (its thread): what the world
        undeclares at its close, newest first, so the thread ends before the publisher."""
        self.publisher = publisher = session.declare_publisher(
            self.key, priority=zenoh.Priority.DATA_LOW,
            congestion_control=zenoh.CongestionControl.DROP)
        # Told, not asked: a call into Zenoh on the loop would give up the GIL.
        listener = publisher.declare_matching_listener(
            on_network_thread(lambda status: setattr(self, "listening", bool(status.matching))))
        self._thread = threading.Thread(target=self._send, name="state-out", daemon=True)
        self._thread.start()
        return [self.publisher, listener, self]

    def period(self, k: int, t_s: float, positions: np.ndarray, pairs: np.ndarray,
               applied: np.ndarray, held: list[int], timing: PeriodTiming | None) -> float:
        """Step k's state to the thread, if anyone listens; returns the seconds the loop spent
        (the mode tracker included). The arrays are the period's own: none is changed later."""
        started = time.perf_counter()
        modes = self.tracker.update(positions).copy()
        self.last_step = k
        if self.publisher is not None and self.listening:
            job = (k, t_s, positions, pairs, applied, held, modes,
                   timing.latency_s if timing is not None else np.full(len(positions), np.nan),
                   timing.state_times(TIMING_KEYS) if timing is not None else {},
                   len(timing.refused) if timing is not None else 0)
            with self._cond:
                self.dropped += self._job is not None
                self._job = job
                self._cond.notify()
        return time.perf_counter() - started

    def note_event(self, entry: dict, now: float) -> None:
        """A join, leave or fault the world has just written to its record (the loop's thread):
        it goes out before the next state, to whoever listens then. Kept while nobody listens
        (the newest 2,000): the joins come before Zenoh has told us of an observer that was there."""
        if entry.get("type") not in EVENT_TYPES:
            return
        slot = entry.get("slot")
        t = entry.get("t")
        event = Event(entry["type"], str(entry.get("kind") or "") if entry["type"] == "fault" else "",
                      slot if isinstance(slot, int) else -1, float(t) if isinstance(t, (int, float)) else now,
                      event_detail(entry))
        with self._cond:
            self._events.append(event)
            if len(self._events) > 10 * MAX_EVENTS:
                del self._events[0]

    def _put_events(self, k: int) -> None:
        with self._cond:
            events, self._events = self._events, []
        assert self.publisher is not None
        for start in range(0, len(events), MAX_EVENTS):
            self.publisher.put(encode_events(Events(self.run, k, tuple(events[start:start + MAX_EVENTS]))))

    def _send(self) -> None:
        publisher = self.publisher
        assert publisher is not None    # the thread starts once it is declared
        since_scene = None              # periods since the scene last went out; None: never
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._job is not None or self._stopping)
                job, self._job = self._job, None
                if job is None:
                    return
            if job[0] == "end":
                self._put_events(self.last_step)
                publisher.put(encode_end(End(self.run, self.last_step, job[1])))
                job[2].set()
                continue
            if not self.listening:
                since_scene = None      # a new observer gets the scene with its first state
                continue
            if since_scene is None or since_scene >= self.scene_every:
                publisher.put(self.scene)
                since_scene = 0
            since_scene += 1
            k, t_s, positions, pairs, applied, held, modes, latency, timing, refused = job
            self._put_events(k)
            held_flags = np.zeros(len(positions), dtype=bool)
            held_flags[held] = True
            publisher.put(pack_state(self.run, k, t_s, positions, pairs, applied, held_flags,
                                     modes, latency, timing, refused))
            self.sent += 1

    def end(self, reason: str, timeout_s: float = 1.0) -> None:
        """The run is over: put after any state still waiting, before the world's stop."""
        if self.publisher is None or not self.listening or self._thread is None:
            return
        done = threading.Event()
        with self._cond:
            self._job = ("end", reason, done)
            self._cond.notify()
        done.wait(timeout_s)

    def undeclare(self) -> None:
        """Stop the thread (called by the world's close, before the publisher goes)."""
        with self._cond:
            self._stopping = True
            self._job = None
            self._cond.notify()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
