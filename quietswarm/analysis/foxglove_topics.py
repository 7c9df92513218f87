"""The run's topics in Foxglove's own schemas (``foxglove-sdk``), one set for the MCAP file
(`swarm export --format mcap`) and the live server (`swarm view --foxglove`):

    /tf                    foxglove.FrameTransforms, a step: world -> slot_k (the robot's frame:
                           at its position, axes parallel to the world's, as the robots' own)
    /swarm/poses           foxglove.PosesInFrame, a step: every robot in slot order, heading as
                           its orientation (the direction it last moved)
    /swarm/leader          foxglove.PoseInFrame, a step: the leader's pose (to follow or plot)
    /swarm/robots          foxglove.SceneUpdate, a step: a sphere of the robot's diameter per
                           slot, coloured by mode (the leader red), its ID as a label
    /swarm/links           foxglove.SceneUpdate: the step's links as one line list
    /swarm/commands        foxglove.SceneUpdate: each robot's step asked, as an arrow of one
                           second at that speed (with --record-scans)
    /swarm/scans/slot_k    foxglove.PointCloud in frame slot_k: the points robot k was sent
    /swarm/beams/slot_k    foxglove.LaserScan in frame slot_k: its beams (range-finder runs)
    /swarm/arena           foxglove.SceneUpdate, once: the walls and the leader's waypoints
    /swarm/events          foxglove.Log: joins, leaves, faults (warning), refused answers
    /swarm/figures         JSON, a step: sim_t_s, wall_t_s, links, applied share, latency, slots
                           held, and the joins, leaves and faults so far (a late client's count)

Times: every message's time is the run's own, sim_t_s = step x dt (the page's, the Parquet's
`sim_t_s`); `wall_t_s` (the world's clock) rides in /swarm/figures.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swarm_contract.errors import BadInput

PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#bcbd22",
           "#17becf", "#7f7f7f", "#393b79", "#637939", "#8c6d31"]     # as the replay's
LEADER, NO_PLAN = "#d62728", "#aaaaaa"
FIGURES_SCHEMA = {"type": "object", "properties": {
    "step": {"type": "integer"}, "sim_t_s": {"type": "number"}, "wall_t_s": {"type": ["number", "null"]},
    "links": {"type": "integer"}, "applied_share": {"type": ["number", "null"]},
    "latency_p50_ms": {"type": ["number", "null"]}, "latency_p99_ms": {"type": ["number", "null"]},
    "refused": {"type": "integer"}, "held": {"type": "integer"}, "joins": {"type": "integer"},
    "leaves": {"type": "integer"}, "faults": {"type": "integer"}}}


def need_sdk():
    try:
        import foxglove
        from foxglove import messages
    except ImportError:
        raise BadInput("Foxglove output needs foxglove-sdk (pip install 'quietswarm[export]')") from None
    return foxglove, messages


def frame_of(slot: int) -> str:
    return f"slot_{slot}"


@dataclass
class StepView:
    """One step as the topics draw it."""
    step: int
    sim_t_s: float
    wall_t_s: float
    positions: np.ndarray               # (n, dim) world frame
    pairs: np.ndarray                   # (m, 2)
    applied: np.ndarray                 # (n,) bool
    modes: np.ndarray                   # (n,) index into mode names, >= len: no plan
    latency_s: np.ndarray               # (n,) NaN: no command
    figures: dict = field(default_factory=dict)
    scans: dict | None = None           # slot -> quietswarm.analysis.scan_data.Sensed
    commands: dict | None = None        # slot -> quietswarm.analysis.scan_data.Asked


def ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


class SwarmTopics:
    """The channels on one Foxglove context (declared at once, so a live client can subscribe
    before a run starts); `run` says what the run is, `step` logs a step on all of them."""

    def __init__(self, ctx, n: int = 0, leader: int = -1, mode_names: list[str] | None = None,
                 diameter: float = 1.5, dt: float = 1.0):
        foxglove, m = need_sdk()
        from foxglove.channels import (FrameTransformsChannel, LogChannel, PoseInFrameChannel,
                                       PosesInFrameChannel, SceneUpdateChannel)
        self.m, self.ctx = m, ctx
        self.run(n, leader, mode_names or [], diameter, dt)
        self.tf = FrameTransformsChannel("/tf", context=ctx)
        self.poses = PosesInFrameChannel("/swarm/poses", context=ctx)
        self.leader_pose = PoseInFrameChannel("/swarm/leader", context=ctx)
        self.robots = SceneUpdateChannel("/swarm/robots", context=ctx)
        self.links = SceneUpdateChannel("/swarm/links", context=ctx)
        self.arena = SceneUpdateChannel("/swarm/arena", context=ctx)
        self.commands = SceneUpdateChannel("/swarm/commands", context=ctx)
        self.log = LogChannel("/swarm/events", context=ctx)
        self.figures = foxglove.Channel("/swarm/figures", message_encoding="json", context=ctx, schema=foxglove.Schema(
            name="quietswarm.Figures", encoding="jsonschema", data=json.dumps(FIGURES_SCHEMA).encode()))
        self._scan_channels: dict[int, Any] = {}
        self._beam_channels: dict[int, Any] = {}

    def run(self, n: int, leader: int, mode_names: list[str], diameter: float, dt: float) -> None:
        """The run the next steps are of (a live server's next run: the same channels)."""
        self.n, self.leader, self.dt, self.names, self.size = n, leader, dt, list(mode_names), diameter
        self._heading = np.zeros(n)             # rad: the last direction each robot moved
        self._last: np.ndarray | None = None

    def close(self) -> None:
        """Every channel away (a live server's clients see them go)."""
        channels: list[Any] = [self.tf, self.poses, self.leader_pose, self.robots, self.links, self.arena,
                               self.commands, self.log, self.figures, *self._scan_channels.values(),
                               *self._beam_channels.values()]
        for channel in channels:
            channel.close()

    # ------------------------------------------------------------ primitives
    def colour(self, hex_: str, alpha: float = 1.0):
        return self.m.Color(r=int(hex_[1:3], 16) / 255, g=int(hex_[3:5], 16) / 255,
                            b=int(hex_[5:7], 16) / 255, a=alpha)

    def stamp(self, t_s: float):
        t = ns(t_s)
        return self.m.Timestamp(sec=t // 10**9, nsec=t % 10**9)

    @staticmethod
    def xyz(p) -> list[float]:
        return [float(x) for x in p][:3] + [0.0] * (3 - min(len(p), 3))

    def point(self, p):
        x, y, z = self.xyz(p)
        return self.m.Point3(x=x, y=y, z=z)

    def vector(self, p):
        x, y, z = self.xyz(p)
        return self.m.Vector3(x=x, y=y, z=z)

    def yaw(self, angle: float):
        return self.m.Quaternion(x=0.0, y=0.0, z=math.sin(angle / 2), w=math.cos(angle / 2))

    # ------------------------------------------------------------ once
    def log_arena(self, walls: np.ndarray, path_points: list, t_s: float = 0.0) -> None:
        m = self.m
        lines = [m.LinePrimitive(type=m.LinePrimitiveLineType.LineList, thickness=0.3,
                                 points=[self.point(p) for seg in walls for p in seg],
                                 color=self.colour("#111111"))] if len(walls) else []
        if len(path_points) > 1:
            lines.append(m.LinePrimitive(type=m.LinePrimitiveLineType.LineStrip, thickness=2.0,
                                         scale_invariant=True, points=[self.point(p) for p in path_points],
                                         color=self.colour("#8d8d92", 0.8)))
        self.arena.log(m.SceneUpdate(entities=[m.SceneEntity(
            id="arena", frame_id="world", timestamp=self.stamp(t_s), lines=lines)]), log_time=ns(t_s))

    def event(self, text: str, warning: bool, t_s: float) -> None:
        m = self.m
        self.log.log(m.Log(timestamp=self.stamp(t_s), level=m.LogLevel.Warning if warning else m.LogLevel.Info,
                           name="world", message=text), log_time=ns(t_s))

    # ------------------------------------------------------------ a step
    def step(self, v: StepView) -> None:
        m, n, t = self.m, self.n, ns(v.sim_t_s)
        stamp = self.stamp(v.sim_t_s)
        pos = v.positions
        if self._last is not None and self._last.shape == pos.shape:
            moved = pos - self._last
            go = np.hypot(moved[:, 0], moved[:, 1]) > 1e-12
            self._heading[go] = np.arctan2(moved[go, 1], moved[go, 0])
        self._last = pos.copy()
        ident = m.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
        self.tf.log(m.FrameTransforms(transforms=[m.FrameTransform(
            timestamp=stamp, parent_frame_id="world", child_frame_id=frame_of(i),
            translation=self.vector(pos[i]), rotation=ident) for i in range(n)]), log_time=t)
        poses = [m.Pose(position=self.vector(pos[i]), orientation=self.yaw(self._heading[i])) for i in range(n)]
        self.poses.log(m.PosesInFrame(timestamp=stamp, frame_id="world", poses=poses), log_time=t)
        if 0 <= self.leader < n:
            self.leader_pose.log(m.PoseInFrame(timestamp=stamp, frame_id="world", pose=poses[self.leader]),
                                 log_time=t)
        self.robots.log(m.SceneUpdate(entities=[self._robot(v, i, stamp) for i in range(n)]), log_time=t)
        self.links.log(m.SceneUpdate(entities=[m.SceneEntity(
            id="links", frame_id="world", timestamp=stamp,
            lines=[m.LinePrimitive(type=m.LinePrimitiveLineType.LineList, thickness=1.0, scale_invariant=True,
                                   points=[self.point(pos[j]) for pair in v.pairs for j in pair],
                                   color=self.colour("#6e6e73", 0.7))])]), log_time=t)
        if v.scans:
            for slot, sensed in v.scans.items():
                self._scan(slot, sensed, stamp, t)
        if v.commands is not None:
            self._commands(v, stamp, t)
        self.figures.log({"step": v.step, "sim_t_s": v.sim_t_s,
                          "wall_t_s": v.wall_t_s if math.isfinite(v.wall_t_s) else None, **v.figures},
                         log_time=t)

    def _robot(self, v: StepView, i: int, stamp):
        m = self.m
        mode, known = int(v.modes[i]), int(v.modes[i]) < len(self.names)
        hex_ = LEADER if i == self.leader else (PALETTE[mode % len(PALETTE)] if known else NO_PLAN)
        faded = not v.applied[i] and v.step > 0 and i != self.leader     # no command moved it
        x, y, z = self.xyz(v.positions[i])
        label = f"{i} leader" if i == self.leader else str(i)
        lat = v.latency_s[i]
        return m.SceneEntity(
            id=f"slot {i}", frame_id="world", timestamp=stamp,
            spheres=[m.SpherePrimitive(pose=m.Pose(position=m.Vector3(x=x, y=y, z=z),
                                                   orientation=m.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
                                       size=m.Vector3(x=self.size, y=self.size, z=self.size),
                                       color=self.colour(hex_, 0.35 if faded else 1.0))],
            texts=[m.TextPrimitive(pose=m.Pose(position=m.Vector3(x=x, y=y, z=z + self.size)),
                                   billboard=True, font_size=14.0, scale_invariant=True,
                                   color=self.colour(LEADER if i == self.leader else "#222222"), text=label)],
            metadata=[m.KeyValuePair(key="mode", value=self.names[mode] if known else "no plan"),
                      m.KeyValuePair(key="applied", value=str(bool(v.applied[i])).lower()),
                      m.KeyValuePair(key="latency_ms", value="" if not math.isfinite(lat) else f"{1e3 * lat:.3f}"),
                      m.KeyValuePair(key="leader", value=str(i == self.leader).lower())])

    def _scan(self, slot: int, sensed, stamp, t: int) -> None:
        from foxglove.channels import LaserScanChannel, PointCloudChannel
        m = self.m
        channel = self._scan_channels.get(slot)
        if channel is None:
            channel = self._scan_channels[slot] = PointCloudChannel(f"/swarm/scans/{frame_of(slot)}", context=self.ctx)
        pts = np.zeros((len(sensed.points), 3), dtype="<f4")
        pts[:, :min(3, sensed.points.shape[1])] = sensed.points[:, :3]
        f32 = m.PackedElementFieldNumericType.Float32
        channel.log(m.PointCloud(timestamp=stamp, frame_id=frame_of(slot), pose=m.Pose(), point_stride=12,
                                 fields=[m.PackedElementField(name=a, offset=4 * o, type=f32)
                                         for o, a in enumerate("xyz")], data=pts.tobytes()), log_time=t)
        if sensed.ranges is not None:
            beams = self._beam_channels.get(slot)
            if beams is None:
                beams = self._beam_channels[slot] = LaserScanChannel(f"/swarm/beams/{frame_of(slot)}",
                                                                     context=self.ctx)
            B = len(sensed.ranges)
            beams.log(m.LaserScan(timestamp=stamp, frame_id=frame_of(slot), pose=m.Pose(), start_angle=0.0,
                                  end_angle=2 * math.pi * (B - 1) / B, ranges=[float(r) for r in sensed.ranges]),
                      log_time=t)

    def _commands(self, v: StepView, stamp, t: int) -> None:
        m, entities = self.m, []
        for slot, c in (v.commands or {}).items():
            length = c.length
            if length == 0.0 or slot >= len(v.positions):
                continue
            angle = math.atan2(float(c.step[1]), float(c.step[0]))
            shaft = length / self.dt            # one second at the speed asked
            entities.append(m.SceneEntity(
                id=f"command {slot}", frame_id=frame_of(slot), timestamp=stamp,
                arrows=[m.ArrowPrimitive(pose=m.Pose(position=m.Vector3(x=0.0, y=0.0, z=0.0),
                                                     orientation=self.yaw(angle)),
                                         shaft_length=shaft, shaft_diameter=0.15, head_length=0.5,
                                         head_diameter=0.4,
                                         color=self.colour("#d62728" if c.at_clamp else "#111111"))],
                metadata=[m.KeyValuePair(key="step", value=" ".join(f"{x:.5g}" for x in c.step)),
                          m.KeyValuePair(key="seq", value=str(c.seq)),
                          m.KeyValuePair(key="clamp_bound", value=f"{c.bound:.5g}"),
                          m.KeyValuePair(key="at_clamp", value=str(c.at_clamp).lower())]))
        # The step's arrows replace the last step's (a robot that asked nothing has none).
        clear = [m.SceneEntityDeletion(timestamp=stamp, type=m.SceneEntityDeletionType.All)]
        self.commands.log(m.SceneUpdate(deletions=clear, entities=entities), log_time=t)

