"""The swarm's public state as ROS 2 messages, CDR-encoded: what `swarm ros2` puts and what
`swarm export --format ros2bag` writes, built here once for both.

    /swarm/poses    geometry_msgs/msg/PoseArray: every slot's position, in slot order
    /swarm/markers  visualization_msgs/msg/MarkerArray: the robots as one sphere list per mode
                    (ns "mode/<cost>", coloured as the replay colours them), the leader (ns
                    "leader", red), the links (line list), the walls and the leader's path
    /tf             tf2_msgs/msg/TFMessage: world -> slot_k, one transform a slot
    /clock          rosgraph_msgs/msg/Clock: the simulated time, step x dt

Everything is in the frame "world" (a 2-D run at z = 0; robots have no heading, so the
orientation is the identity), stamped with the simulated time: run RViz2 with use_sim_time.
Encoding is little-endian CDR behind its 4-byte encapsulation header (00 01 00 00), by
`rosbags`' serializer against the distribution's standard definitions (quietswarm/ros2/type_hash.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quietswarm.analysis.foxglove_topics import LEADER, NO_PLAN, PALETTE
from quietswarm.ros2.type_hash import rihs01, type_store

FRAME = "world"
POSES, MARKERS, TF, CLOCK = "/swarm/poses", "/swarm/markers", "/tf", "/clock"
TOPICS = {POSES: "geometry_msgs/msg/PoseArray", MARKERS: "visualization_msgs/msg/MarkerArray",
          TF: "tf2_msgs/msg/TFMessage", CLOCK: "rosgraph_msgs/msg/Clock"}
SPHERE, LINE_STRIP, LINE_LIST, SPHERE_LIST = 2, 4, 5, 7        # visualization_msgs/Marker
ADD, DELETEALL = 0, 3
NO_MODE = 255


@dataclass(frozen=True)
class Arena:
    """What does not change in a run (the public state's scene, or a record's header)."""
    n: int
    leader: int
    dt_s: float
    robot_diameter: float
    walls: np.ndarray           # (w, 2, 2) world frame
    waypoints: np.ndarray       # (p, dim) the leader's path
    costs: tuple[str, ...]      # what a mode index names


@dataclass(frozen=True)
class Period:
    step: int
    positions: np.ndarray       # (n, dim) ground truth
    links: np.ndarray           # (m, 2) i < j
    modes: np.ndarray           # (n,) index into Arena.costs, 255: no plan


def xyz(points: np.ndarray) -> np.ndarray:
    """(k, dim) -> (k, 3) float64, zeros for the missing axes."""
    points = np.asarray(points, dtype=float).reshape(len(points), -1)[:, :3]
    return np.pad(points, ((0, 0), (0, 3 - points.shape[1])))


def sim_time_ns(arena: Arena, step: int, t_s: float) -> int:
    """The simulated time of a period: step x dt (the world clock where dt is 0)."""
    seconds = step * arena.dt_s if arena.dt_s > 0 else t_s
    return int(round(seconds * 1e9)) if np.isfinite(seconds) else 0


def topic_hashes(store) -> dict[str, str]:
    return {topic: rihs01(store, ros_type) for topic, ros_type in TOPICS.items()}


class Ros2Messages:
    """CDR messages of one run, for one ROS 2 distribution's definitions (type_store(distro))."""

    def __init__(self, arena: Arena, store=None):
        self.arena, self.store = arena, store if store is not None else type_store()
        self.run = ""                   # the run these are for (the live bridge's business)
        self.types = self.store.types
        t = self.types
        self._identity = t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
        self._zero_pose = self._pose(0.0, 0.0, 0.0)
        self._colours = [self._rgba(PALETTE[i % len(PALETTE)]) for i in range(len(arena.costs))]
        self._arena_markers = self._scenery

    def msgdef(self, topic: str) -> str:
        """The message definition text (ros2msg) of a topic's type, for a bag's schema."""
        return self.store.generate_msgdef(TOPICS[topic], ros_version=2)[0]

    def encode(self, topic: str, message) -> bytes:
        return bytes(self.store.serialize_cdr(message, TOPICS[topic]))

    # ------------------------------------------------------------ the four topics

    def all(self, period: Period, stamp_ns: int) -> dict[str, bytes]:
        return {POSES: self.pose_array(period, stamp_ns), MARKERS: self.marker_array(period, stamp_ns),
                TF: self.tf(period, stamp_ns), CLOCK: self.clock(stamp_ns)}

    def pose_array(self, period: Period, stamp_ns: int) -> bytes:
        poses = [self._pose(*p) for p in xyz(period.positions).tolist()]
        return self.encode(POSES, self.types[TOPICS[POSES]](header=self._header(stamp_ns), poses=poses))

    def tf(self, period: Period, stamp_ns: int) -> bytes:
        t = self.types
        header = self._header(stamp_ns)
        transforms = [t["geometry_msgs/msg/TransformStamped"](
            header=header, child_frame_id=f"slot_{k}",
            transform=t["geometry_msgs/msg/Transform"](
                translation=t["geometry_msgs/msg/Vector3"](x=x, y=y, z=z), rotation=self._identity))
            for k, (x, y, z) in enumerate(xyz(period.positions).tolist())]
        return self.encode(TF, t[TOPICS[TF]](transforms=transforms))

    def clock(self, stamp_ns: int) -> bytes:
        return self.encode(CLOCK, self.types[TOPICS[CLOCK]](clock=self._time(stamp_ns)))

    def marker_array(self, period: Period, stamp_ns: int) -> bytes:
        a = self.arena
        header = self._header(stamp_ns)
        pos = xyz(period.positions)
        d = float(a.robot_diameter) or 1.0
        markers = [self._marker(header, "", 0, SPHERE, action=DELETEALL)]     # last period's go
        modes = np.asarray(period.modes).astype(int)
        followers = np.arange(len(pos)) != a.leader
        for mode in sorted(set(modes[followers].tolist())):
            known = mode < len(a.costs)
            name = a.costs[mode] if known else "no plan"
            colour = self._colours[mode] if known else self._rgba(NO_PLAN)
            markers.append(self._marker(header, f"mode/{name}", 0, SPHERE_LIST, scale=d, colour=colour,
                                        points=pos[followers & (modes == mode)]))
        if 0 <= a.leader < len(pos):
            markers.append(self._marker(header, "leader", 0, SPHERE, scale=d, colour=self._rgba(LEADER),
                                        pose=self._pose(*pos[a.leader].tolist())))
        links = np.asarray(period.links, dtype=int).reshape(-1, 2)
        if len(links):
            markers.append(self._marker(header, "links", 0, LINE_LIST, scale=0.08 * d,
                                        colour=self._rgba("#6e6e73", 0.7), points=pos[links.ravel()]))
        markers += self._arena_markers(header, d)
        return self.encode(MARKERS, self.types[TOPICS[MARKERS]](markers=markers))

    # ------------------------------------------------------------ parts

    def _scenery(self, header, d: float) -> list:
        a, out = self.arena, []
        walls = np.asarray(a.walls, dtype=float).reshape(-1, 2)
        if len(walls):
            out.append(self._marker(header, "walls", 0, LINE_LIST, scale=0.3 * d,
                                    colour=self._rgba("#111111"), points=xyz(walls)))
        if len(a.waypoints) > 1:
            out.append(self._marker(header, "leader path", 0, LINE_STRIP, scale=0.15 * d,
                                    colour=self._rgba("#8d8d92", 0.8), points=xyz(a.waypoints)))
        return out

    def _marker(self, header, ns: str, id_: int, kind: int, *, action: int = ADD, scale: float = 1.0,
                colour=None, pose=None, points: np.ndarray | None = None):
        t = self.types
        point = t["geometry_msgs/msg/Point"]
        return t["visualization_msgs/msg/Marker"](
            header=header, ns=ns, id=id_, type=kind, action=action, pose=pose or self._zero_pose,
            scale=t["geometry_msgs/msg/Vector3"](x=scale, y=scale, z=scale),
            color=colour or self._rgba("#000000", 0.0),
            lifetime=t["builtin_interfaces/msg/Duration"](sec=0, nanosec=0), frame_locked=False,
            points=[] if points is None else [point(x=x, y=y, z=z) for x, y, z in points.tolist()],
            colors=[], texture_resource="",
            texture=t["sensor_msgs/msg/CompressedImage"](
                header=header, format="", data=np.zeros(0, dtype=np.uint8)),
            uv_coordinates=[], text="", mesh_resource="",
            mesh_file=t["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, dtype=np.uint8)),
            mesh_use_embedded_materials=False)

    def _pose(self, x: float, y: float, z: float):
        return self.types["geometry_msgs/msg/Pose"](
            position=self.types["geometry_msgs/msg/Point"](x=x, y=y, z=z), orientation=self._identity)

    def _time(self, ns: int):
        return self.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)

    def _header(self, stamp_ns: int):
        return self.types["std_msgs/msg/Header"](stamp=self._time(stamp_ns), frame_id=FRAME)

    def _rgba(self, hex_: str, alpha: float = 1.0):
        return self.types["std_msgs/msg/ColorRGBA"](
            r=int(hex_[1:3], 16) / 255, g=int(hex_[3:5], 16) / 255, b=int(hex_[5:7], 16) / 255, a=alpha)
