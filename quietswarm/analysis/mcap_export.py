"""A record as an MCAP file that opens in Foxglove (`swarm export RECORD --format mcap`).

Written with Foxglove's own SDK (``foxglove-sdk``: its protobuf schemas, the ones its panels
know), in an isolated context so nothing else logs into it:

    /swarm/robots    foxglove.SceneUpdate, one a step: an entity per robot ("slot k"), a
                     sphere of the robot's diameter coloured by its mode (the leader red), its
                     mode, whether its command was applied and its latency as metadata
    /swarm/links     foxglove.SceneUpdate: the step's links as one line list
    /swarm/arena     foxglove.SceneUpdate, once: the walls and the leader's waypoint path
    /swarm/events    foxglove.Log: joins, leaves, faults (warning), refused answers
    /swarm/figures   JSON, one a step: links, applied share, latency p50 / p99 (Plot panel)

Times are the world's wall clock: the header's started_at plus each step's world time.
Everything sits in the frame "world" (3-D runs in x, y, z; 2-D ones at z = 0).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from quietswarm.analysis.frames import Frames
from swarm_contract.errors import BadInput

PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#bcbd22",
           "#17becf", "#7f7f7f", "#393b79", "#637939", "#8c6d31"]     # as the replay's
LEADER, NO_PLAN = "#d62728", "#aaaaaa"
FIGURES_SCHEMA = {"type": "object", "properties": {
    "step": {"type": "integer"}, "links": {"type": "integer"},
    "applied_share": {"type": ["number", "null"]}, "latency_p50_ms": {"type": ["number", "null"]},
    "latency_p99_ms": {"type": ["number", "null"]}, "refused": {"type": "integer"}}}


def _need_sdk():
    try:
        import foxglove
        from foxglove import messages
    except ImportError:
        raise BadInput("--format mcap needs foxglove-sdk (pip install 'quietswarm[export]')") from None
    return foxglove, messages


def log_times_ns(frames: Frames) -> list[int]:
    """Each recorded step's time on the world's wall clock, ns since the epoch: the header's
    started_at plus the step's world time (step x dt where the record has none)."""
    h = frames.run.header
    started = float(h.get("started_at") or 0.0)
    t_s = np.where(np.isfinite(frames.t_s), frames.t_s, frames.step * float(h.get("dt", 0.0)))
    return [int(round((started + t) * 1e9)) for t in t_s]


def write_mcap(frames: Frames, events: list[dict], path: Path) -> Path:
    foxglove, m = _need_sdk()
    from foxglove.channels import LogChannel, SceneUpdateChannel

    h = frames.run.header
    T, n = frames.applied.shape
    dim = frames.positions.shape[-1]
    stamp_ns = log_times_ns(frames)
    stamps = [m.Timestamp(sec=ns // 10**9, nsec=ns % 10**9) for ns in stamp_ns]

    def colour(hex_: str, alpha: float = 1.0):
        return m.Color(r=int(hex_[1:3], 16) / 255, g=int(hex_[3:5], 16) / 255,
                       b=int(hex_[5:7], 16) / 255, a=alpha)

    def xyz(p) -> list[float]:
        return [float(x) for x in p][:3] + [0.0] * (3 - min(len(p), 3))

    def point(p):
        x, y, z = xyz(p)
        return m.Point3(x=x, y=y, z=z)

    mode_colours = [colour(PALETTE[i % len(PALETTE)]) for i in range(len(frames.mode_names))]
    leader = int(h.get("leader", -1))
    size = float(h.get("robot_diameter", 1.5))
    orientation = m.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
    ctx = foxglove.Context()
    with foxglove.open_mcap(path, allow_overwrite=True, context=ctx):
        robots = SceneUpdateChannel("/swarm/robots", context=ctx)
        links = SceneUpdateChannel("/swarm/links", context=ctx)
        arena = SceneUpdateChannel("/swarm/arena", context=ctx)
        log = LogChannel("/swarm/events", context=ctx)
        figures = foxglove.Channel("/swarm/figures", schema=FIGURES_SCHEMA, context=ctx)
        if T:
            walls = np.array(h.get("walls") or [], dtype=float).reshape(-1, 2, 2)
            path_points = [h.get("initial_positions", [[0.0] * dim] * n)[leader]] if 0 <= leader < n else []
            path_points += list(h.get("leader_path") or [])
            lines = [m.LinePrimitive(type=m.LinePrimitiveLineType.LineList, thickness=0.3,
                                     points=[point(p) for seg in walls for p in seg],
                                     color=colour("#111111"))] if len(walls) else []
            if len(path_points) > 1:
                lines.append(m.LinePrimitive(type=m.LinePrimitiveLineType.LineStrip, thickness=2.0,
                                             scale_invariant=True, points=[point(p) for p in path_points],
                                             color=colour("#8d8d92", 0.8)))
            arena.log(m.SceneUpdate(entities=[m.SceneEntity(
                id="arena", frame_id="world", timestamp=stamps[0], lines=lines)]), log_time=stamp_ns[0])
        names = frames.mode_names
        for k in range(T):
            pos, modes, applied, lat = (frames.positions[k], frames.modes[k], frames.applied[k],
                                        frames.latency_s[k])
            entities = []
            for i in range(n):
                mode = int(modes[i])
                fill = colour(LEADER) if i == leader else (mode_colours[mode] if mode < len(names) else colour(NO_PLAN))
                if not applied[i] and k > 0 and i != leader:      # no command applied: faded
                    fill = colour(PALETTE[mode % len(PALETTE)] if mode < len(names) else NO_PLAN, 0.35)
                x, y, z = xyz(pos[i])
                entities.append(m.SceneEntity(
                    id=f"slot {i}", frame_id="world", timestamp=stamps[k],
                    spheres=[m.SpherePrimitive(pose=m.Pose(position=m.Vector3(x=x, y=y, z=z),
                                                           orientation=orientation),
                                               size=m.Vector3(x=size, y=size, z=size), color=fill)],
                    metadata=[m.KeyValuePair(key="mode", value=names[mode] if mode < len(names) else "no plan"),
                              m.KeyValuePair(key="applied", value=str(bool(applied[i])).lower()),
                              m.KeyValuePair(key="latency_ms",
                                             value="" if not math.isfinite(lat[i]) else f"{1e3 * lat[i]:.3f}"),
                              m.KeyValuePair(key="leader", value=str(i == leader).lower())]))
            robots.log(m.SceneUpdate(entities=entities), log_time=stamp_ns[k])
            pairs = frames.run.links[k]
            links.log(m.SceneUpdate(entities=[m.SceneEntity(
                id="links", frame_id="world", timestamp=stamps[k],
                lines=[m.LinePrimitive(type=m.LinePrimitiveLineType.LineList, thickness=1.0,
                                       scale_invariant=True, points=[point(pos[v]) for pair in pairs for v in pair],
                                       color=colour("#6e6e73", 0.7))])]), log_time=stamp_ns[k])
            nothing = lambda x: None if not math.isfinite(x) else float(x)
            figures.log({"step": int(frames.step[k]), "links": int(frames.link_counts[k]),
                         "applied_share": nothing(frames.applied_share[k]),
                         "latency_p50_ms": nothing(1e3 * frames.latency_p50_s[k]),
                         "latency_p99_ms": nothing(1e3 * frames.latency_p99_s[k]),
                         "refused": int(frames.refused[k])}, log_time=stamp_ns[k])
        row_of = {int(s): i for i, s in enumerate(frames.step)}
        levels = {"fault": m.LogLevel.Warning, "leave": m.LogLevel.Warning}
        for e in events:
            i = row_of.get(int(e["step"]), 0)
            slot = f" slot {e['slot']}" if isinstance(e["slot"], int) else ""
            log.log(m.Log(timestamp=stamps[i] if T else m.Timestamp(sec=0, nsec=0),
                          level=levels.get(e["type"], m.LogLevel.Info), name="world",
                          message=f"step {e['step']}: {e['type']} {e['kind']}{slot}"
                                  + (f" ({e['detail']})" if e["detail"] else "")),
                    log_time=stamp_ns[i] if T else 0)
    return path
