"""The run's public state (swarm_contract/state.py) on ``{prefix}/state``, once a period.

Off the robots' critical path: the loop calls it after the period's scans are out and before
it writes the record, and the publisher is of low priority and drops rather than blocks
(a slow observer costs the world nothing but the put). Nobody listening (Zenoh's matching
listener says so), nothing is encoded: only the mode tracker runs, since switches fire in order and a
tracker that skipped periods would fall behind. The scene goes out with the first state an
observer can get and then once a second, for observers that come late.
"""

from __future__ import annotations

import os
import time

import numpy as np
import zenoh

from swarm_contract.keys import Keys
from swarm_contract.modes import ModeTracker, cost_names
from swarm_contract.scenario import Scenario
from swarm_contract.state import End, Scene, encode_end, encode_scene, pack_state
from swarm_contract.zenoh_config import on_network_thread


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
        self.publisher = None
        self.listening = False          # some observer matches the key (Zenoh tells us)
        self._since_scene = None        # periods since the scene last went out; None: never
        self.last_step = -1

    def declare(self, session: zenoh.Session) -> list:
        """The publisher and its matching listener (both to undeclare, listener first)."""
        self.publisher = session.declare_publisher(
            self.key, priority=zenoh.Priority.DATA_LOW,
            congestion_control=zenoh.CongestionControl.DROP)
        # Told, not asked: a call into Zenoh on the loop gives up the GIL, and on a busy world
        # (hundreds of commands decoding on Zenoh's threads) getting it back can take ms.
        listener = self.publisher.declare_matching_listener(
            on_network_thread(lambda status: setattr(self, "listening", bool(status.matching))))
        return [self.publisher, listener]

    def period(self, k: int, t_s: float, positions: np.ndarray, pairs: np.ndarray,
               applied: np.ndarray, held: list[int], timing: dict) -> float:
        """Step k's state, if anyone listens; returns the seconds it took (modes included)."""
        started = time.perf_counter()
        modes = self.tracker.update(positions)
        self.last_step = k
        if self.publisher is None or not self.listening:
            self._since_scene = None    # a new observer gets the scene with its first state
            return time.perf_counter() - started
        if self._since_scene is None or self._since_scene >= self.scene_every:
            self.publisher.put(self.scene)
            self._since_scene = 0
        self._since_scene += 1
        n = len(positions)
        held_flags = np.zeros(n, dtype=bool)
        held_flags[held] = True
        latency = timing.get("latency_s")
        self.publisher.put(pack_state(
            self.run, k, t_s, positions, pairs, applied, held_flags, modes,
            latency if latency is not None else np.full(n, np.nan),
            timing, len(timing.get("refused") or ())))
        return time.perf_counter() - started

    def end(self, reason: str) -> None:
        """The run is over (before the world's stop: an observer hears why)."""
        if self.publisher is not None and self.listening:
            self.publisher.put(encode_end(End(self.run, self.last_step, reason)))
