"""`swarm view --foxglove [PORT]`: the running world in Foxglove, live, over Foxglove's own
WebSocket protocol (the SDK's server, ws://HOST:PORT), with the MCAP file's channels
(quietswarm/analysis/foxglove_topics.py): transforms world -> slot_k, poses, robots with their
IDs, links, the arena, events and figures. The live state carries no scans, so neither do these.

It is fed by the same observer as the browser view (quietswarm/web/live.py): the world's public
state on `{prefix}/state`, nothing else. The channels are declared when it starts, so
Foxglove may connect before the run does and get every join; one that comes later reads the
counts so far in /swarm/figures.
"""

from __future__ import annotations

import math
import threading

import numpy as np

from quietswarm.analysis.foxglove_topics import StepView, SwarmTopics, need_sdk
from quietswarm.analysis.frames import period_figures
from swarm_contract.errors import BadInput
from swarm_contract.event_words import event_sentence
from swarm_contract.state import End, Events, Scene, State


class FoxgloveFeed:
    """Public-state messages in, Foxglove messages out (on the observer's thread)."""

    def __init__(self, bind: str, port: int):
        foxglove, _ = need_sdk()
        self.ctx = foxglove.Context()
        try:
            self.server = foxglove.start_server(name="quietswarm", host=bind, port=port, context=self.ctx)
        except Exception as exc:        # the SDK's own error type: the port is taken, say
            raise BadInput(f"--foxglove {port}: cannot serve Foxglove's WebSocket on {bind} ({exc})") from None
        self.port = self.server.port
        self.topics = SwarmTopics(self.ctx)     # declared now: a client may subscribe before the run
        self.run: str | None = None
        self.scene: Scene | None = None
        self.periods = 0
        self.counts = {"joins": 0, "leaves": 0, "faults": 0}
        self._lock = threading.Lock()

    def heard(self, message) -> None:
        with self._lock:
            if isinstance(message, Scene):
                if message.run != self.run:
                    self._new_run(message)
            elif self.scene is None or getattr(message, "run", None) != self.run:
                return                      # its scene comes within a second
            elif isinstance(message, State):
                self._state(message)
            elif isinstance(message, Events) and self.scene is not None:
                for e in message.events:
                    self.counts[{"join": "joins", "leave": "leaves"}.get(e.type, "faults")] += 1
                    self.topics.event(event_sentence(message.step, e.type, e.kind, e.slot, e.detail),
                                      e.type != "join", message.step * self.scene.dt_s)
            elif isinstance(message, End) and self.scene is not None:
                self.topics.event(f"step {message.step}: the run is over ({message.reason})", False,
                                  max(message.step, 0) * self.scene.dt_s)

    def _new_run(self, scene: Scene) -> None:
        self.run, self.scene = scene.run, scene
        self.counts = dict.fromkeys(self.counts, 0)
        self.topics.run(scene.n, scene.leader, list(scene.costs), scene.robot_diameter, scene.dt_s)
        self.topics.log_arena(np.asarray(scene.walls, float).reshape(-1, 2, 2),
                              [list(p) for p in np.asarray(scene.waypoints, float)], 0.0)

    def _state(self, m: State) -> None:
        assert self.scene is not None
        latency = m.latency_s.astype(float)
        fig = period_figures(len(m.links), m.applied, m.held, latency)
        ms = lambda x: None if x is None or not math.isfinite(x) else 1e3 * x
        figures = {"links": fig["links"], "applied_share": None if m.step == 0 else fig["applied_share"],
                   "latency_p50_ms": ms(fig["latency_p50_s"]), "latency_p99_ms": ms(fig["latency_p99_s"]),
                   "refused": int(m.refused), "held": int(np.count_nonzero(m.held)), **self.counts}
        self.topics.step(StepView(m.step, m.step * self.scene.dt_s, m.t_s, m.positions.astype(float),
                                  m.links.astype(int), m.applied, m.modes, latency, figures))
        self.periods += 1

    def close(self) -> None:
        self.server.stop()
