"""`swarm ros2`: the world's public state republished as a ROS 2 node would, in rmw_zenoh's layout.

It reads what `swarm view` reads, the one exact key `{prefix}/state` (so the observer
credential of a locked bus is enough: quietswarm.web.live.Observer, reused), and for every
period it puts /swarm/poses, /swarm/markers, /tf and /clock (quietswarm/ros2/messages.py) on
rmw_zenoh's data keys, each put with rmw_zenoh's attachment, and declares the graph's
liveliness tokens: one node, one publisher a topic (quietswarm/ros2/graph.py).

Where it puts them: on the bus it reads from (the world's router is then the ROS 2 nodes'
router: RViz2 connects to it), or, with --ros-listen / --ros-connect, on a second session of
its own: what a locked bus needs, whose observer credential may read the state and nothing more.

The Zenoh callback only decodes and hands the newest period on; encoding (about 25 ms a period
at 300 robots) runs on a thread of its own, which skips to the newest period when behind, so a
slow bridge loses periods and never holds the bus.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import zenoh

from quietswarm.ros2.graph import Node, Qos, attachment, gid_of, topic_key
from quietswarm.ros2.messages import (CLOCK, MARKERS, POSES, TF, TOPICS, Arena, Period, Ros2Messages,
                                      sim_time_ns, topic_hashes)
from quietswarm.ros2.type_hash import type_store
from quietswarm.web.live import Observer, endpoint_of
from swarm_contract.keys import Keys
from swarm_contract.state import End, Scene, State
from swarm_runtime.zenoh_session import ZenohArgs, close_session, open_session

# History depths as ROS 2 tools declare them: tf2's broadcaster keeps 100, a clock 1.
DEPTHS = {POSES: 10, MARKERS: 10, TF: 100, CLOCK: 1}


@dataclass(frozen=True)
class RosSide:
    domain: int = 0
    node: str = "quietswarm"
    namespace: str = "/"
    distro: str = "jazzy"


@dataclass
class Latest:
    """The observer's feed, as Observer expects one: the scene and the newest state only."""
    endpoint: str
    say: Callable[[str], None] = print
    scene: Scene | None = None
    state: State | None = None
    heard_periods: int = 0
    cond: threading.Condition = field(default_factory=threading.Condition)

    def set_status(self, text: str, cls: str, connected: bool) -> None:
        pass                    # the observer's own lines say it on stderr

    def heard(self, message) -> None:
        with self.cond:
            if isinstance(message, Scene):
                self.scene = message
            elif isinstance(message, State) and self.scene is not None and message.run == self.scene.run:
                self.state = message
                self.heard_periods += 1
                self.cond.notify_all()
            elif isinstance(message, End) and self.scene is not None and message.run == self.scene.run:
                self.say(f"swarm ros2: the run {message.run} is over ({message.reason}); waiting for the next")


class Publishers:
    """One node's publishers on one session: rmw_zenoh's keys, tokens and attachments."""

    def __init__(self, session, side: RosSide, hashes: dict[str, str]):
        self.session = session
        node = Node(side.domain, str(session.info.zid()), side.node, side.namespace)
        liveliness = session.liveliness()
        self.tokens = [liveliness.declare_token(node.token())]
        self.out: dict[str, tuple] = {}
        for entity_id, (topic, ros_type) in enumerate(TOPICS.items(), start=node.node_id + 1):
            token = node.publisher_token(entity_id, topic, ros_type, hashes[topic], Qos(depth=DEPTHS[topic]))
            key = topic_key(side.domain, topic, ros_type, hashes[topic])
            self.tokens.append(liveliness.declare_token(token))
            publisher = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.DROP)
            self.out[topic] = (publisher, gid_of(token), [0])
        self.keys = {topic: str(pub.key_expr) for topic, (pub, _, _) in self.out.items()}

    def put(self, topic: str, payload: bytes) -> None:
        publisher, gid, sequence = self.out[topic]
        sequence[0] += 1
        publisher.put(payload, attachment=attachment(sequence[0], time.time_ns(), gid),
                      timestamp=self.session.new_timestamp())

    def close(self) -> None:
        for publisher, _, _ in self.out.values():
            _quietly(publisher.undeclare)
        for token in self.tokens:
            _quietly(token.undeclare)


def _quietly(undo) -> None:
    try:
        undo()
    except Exception:       # a session already gone: nothing left to undo
        pass


class Ros2Observer(Observer):
    """The observer of `swarm view`; with no ROS 2 session of its own it publishes on the one it reads."""

    NAME = "swarm ros2"

    def __init__(self, zargs: ZenohArgs, keys: Keys, feed: Latest, bridge: Bridge, say=print):
        super().__init__(zargs, keys, feed, say)  # type: ignore[arg-type]  # a Feed by its duck type
        self.bridge = bridge

    def _watch(self, session) -> None:
        if self.bridge.ros_zargs is not None:
            super()._watch(session)
            return
        self.bridge.attach(session)
        try:
            super()._watch(session)
        finally:
            self.bridge.detach()


class Bridge:
    """The encoding thread: the newest period -> the four topics' puts."""

    def __init__(self, feed: Latest, side: RosSide, ros_zargs: ZenohArgs | None, say=print):
        self.feed, self.side, self.ros_zargs, self.say = feed, side, ros_zargs, say
        self.store = type_store(side.distro)
        self.hashes = topic_hashes(self.store)
        self.publishers: Publishers | None = None
        self.lock = threading.Lock()
        self.stopping = threading.Event()
        self.published = 0

    def attach(self, session) -> None:
        with self.lock:
            self.publishers = Publishers(session, self.side, self.hashes)
        self.say(f"swarm ros2: publishing {', '.join(TOPICS)} as node {self.side.namespace.rstrip('/')}/"
                 f"{self.side.node} on ROS domain {self.side.domain} ({self.side.distro}'s types)")

    def detach(self) -> None:
        with self.lock:
            if self.publishers is not None:
                self.publishers.close()
            self.publishers = None

    def run(self) -> None:
        messages: Ros2Messages | None = None
        feed, seen = self.feed, 0
        while not self.stopping.is_set():
            with feed.cond:
                if feed.heard_periods == seen:
                    feed.cond.wait(timeout=0.5)
                if feed.heard_periods == seen or feed.state is None or feed.scene is None:
                    continue
                scene, state, seen = feed.scene, feed.state, feed.heard_periods
            if messages is None or messages.run != scene.run:
                messages = Ros2Messages(arena_of(scene), self.store)
                messages.run = scene.run
            period = Period(state.step, state.positions, state.links, state.modes)
            payloads = messages.all(period, sim_time_ns(messages.arena, state.step, state.t_s))
            with self.lock:
                if self.publishers is None:
                    continue
                for topic in (CLOCK, TF, POSES, MARKERS):     # the clock first: RViz2 stamps by it
                    self.publishers.put(topic, payloads[topic])
            self.published += 1


def arena_of(scene: Scene) -> Arena:
    return Arena(n=scene.n, leader=scene.leader, dt_s=scene.dt_s, robot_diameter=scene.robot_diameter,
                 walls=scene.walls, waypoints=scene.waypoints, costs=scene.costs)


def serve(zargs: ZenohArgs, keys: Keys, side: RosSide, ros_zargs: ZenohArgs | None, say=print) -> int:
    """Republish until Ctrl-C or SIGTERM; returns the exit status."""
    feed = Latest(endpoint_of(zargs), say)
    bridge = Bridge(feed, side, ros_zargs, say)
    ros_session = None
    if ros_zargs is not None:
        ros_session = open_session(ros_zargs)       # ours, listening or connecting: it must work now
        bridge.attach(ros_session)
    observer = Ros2Observer(zargs, keys, feed, bridge, say)
    worker = threading.Thread(target=bridge.run, name="ros2-encode", daemon=True)
    worker.start()
    try:
        observer.run_until_stopped()
    finally:
        bridge.stopping.set()
        with feed.cond:
            feed.cond.notify_all()
        worker.join(timeout=5)
        bridge.detach()
        if ros_session is not None:
            close_session(ros_session, 3.0)
    say(f"swarm ros2: stopped after {bridge.published} periods published")
    return 0
