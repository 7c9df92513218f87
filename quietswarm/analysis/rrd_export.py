"""A record as a Rerun recording (`swarm export RECORD --format rrd`; needs rerun-sdk, the
`rerun` extra): open it with `rerun FILE.rrd`. Two timelines, `step` and `sim_t` (step x dt).

    world/arena, world/leader_path   static: the walls, the leader's waypoints
    world/robots                     a step: a point per robot of its radius, coloured by mode
                                     (the leader red), its ID as a label
    world/links                      a step: the links as line strips
    world/scans/slot_k               --record-scans: robot k's points, drawn from where it stood
    world/commands                   --record-scans: each step asked, one second at that speed
    events                           joins, leaves, faults as text log lines
    figures/links, figures/latency_p99_ms   a step, scalars

3-D runs are drawn from above (x, y), as in the replay.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from quietswarm.analysis.foxglove_topics import LEADER, NO_PLAN, PALETTE
from quietswarm.analysis.frames import Frames
from quietswarm.analysis.mcap_export import event_text
from quietswarm.analysis.plots import _xy
from quietswarm.analysis.scan_data import Seen


def _rgb(hex_: str) -> list[int]:
    return [int(hex_[i:i + 2], 16) for i in (1, 3, 5)]


def write_rrd(frames: Frames, events: list[dict], path: Path, seen: Seen | None = None) -> Path:
    try:
        import rerun as rr
    except ImportError:
        raise ValueError("--format rrd needs rerun-sdk (pip install 'quietswarm[rerun]')") from None
    h = frames.run.header
    n, dt = frames.n, frames.run.dt_s
    leader = int(h.get("leader", -1))
    rec = rr.RecordingStream("quietswarm", recording_id=str(path.stem))
    rec.save(path)
    walls = np.array(h.get("walls") or [], dtype=float).reshape(-1, 2, 2)
    if len(walls):
        rec.log("world/arena", rr.LineStrips2D(walls, colors=[17, 17, 17], radii=0.15), static=True)
    start = h.get("initial_positions") or []
    waypoints = [start[leader]] if 0 <= leader < len(start) else []
    waypoints += list(h.get("leader_path") or [])
    if len(waypoints) > 1:
        rec.log("world/leader_path", rr.LineStrips2D([_xy(np.array(waypoints, float))], colors=[141, 141, 146]),
                static=True)
    palette = [_rgb(PALETTE[i % len(PALETTE)]) for i in range(len(frames.mode_names))]
    labels = [f"{i} leader" if i == leader else str(i) for i in range(n)]
    radius = float(h.get("robot_diameter", 1.5)) / 2
    pos = _xy(frames.positions)
    for k in range(len(frames)):
        step = int(frames.step[k])
        rec.set_time("step", sequence=step)
        rec.set_time("sim_t", duration=step * dt)
        modes = frames.modes[k]
        colours = [_rgb(LEADER) if i == leader else palette[m] if m < len(palette) else _rgb(NO_PLAN)
                   for i, m in enumerate(modes.tolist())]
        rec.log("world/robots", rr.Points2D(pos[k], radii=radius, colors=colours, labels=labels))
        pairs = frames.run.links[k]
        segments = (pos[k][pairs] if len(pairs) else np.zeros((0, 2, 2))).astype(np.float32)
        rec.log("world/links", rr.LineStrips2D(list(segments), colors=[110, 110, 115], radii=0.05))
        p99 = frames.latency_p99_s[k]
        rec.log("figures/links", rr.Scalars(float(frames.link_counts[k])))
        if math.isfinite(p99):
            rec.log("figures/latency_p99_ms", rr.Scalars(1e3 * float(p99)))
        if seen is not None:
            for slot, s in seen.scans.get(step, {}).items():
                rec.log(f"world/scans/slot_{slot}", rr.Points2D(pos[k, slot] + s.points[:, :2], radii=0.4,
                                                                colors=[230, 0, 126]))
            asked = seen.commands.get(step, {})
            slots = sorted(asked)
            rec.log("world/commands", rr.Arrows2D(origins=pos[k, slots] if slots else np.zeros((0, 2)),
                                                  vectors=[asked[s].step[:2] / dt for s in slots] or np.zeros((0, 2))))
    for e in events:
        step = int(e["step"])
        rec.set_time("step", sequence=step)
        rec.set_time("sim_t", duration=step * dt)
        rec.log("events", rr.TextLog(event_text(e), level="WARN" if e["type"] in ("fault", "leave") else "INFO"))
    rec.flush()
    return path
