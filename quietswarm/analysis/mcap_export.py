"""A record as an MCAP file that opens in Foxglove (`swarm export --format mcap`), and the
layout beside it that opens the run from above (`<name>.layout.json`).

Written with Foxglove's own SDK (``foxglove-sdk``: its protobuf schemas, the ones its panels
know), in an isolated context so nothing else logs into it. The topics are
quietswarm/analysis/foxglove_topics.py's (the live server's too): poses, transforms world ->
slot_k, robots with their IDs, links, the arena, events, figures; with --record-scans also each
robot's scan (a PointCloud per robot, toggled per topic), its beams and its command.

Log time is the run's own, sim_t_s = step x dt: the page's time, the Parquet's `sim_t_s`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from quietswarm.analysis.foxglove_topics import StepView, SwarmTopics, frame_of, need_sdk
from quietswarm.analysis.frames import Frames
from quietswarm.analysis.scan_data import Seen
from swarm_contract.event_words import event_sentence


def figures_of(frames: Frames, k: int, so_far: dict[str, int]) -> dict:
    nothing = lambda x: None if not math.isfinite(x) else float(x)
    return {"links": int(frames.link_counts[k]), "applied_share": nothing(frames.applied_share[k]),
            "latency_p50_ms": nothing(1e3 * frames.latency_p50_s[k]),
            "latency_p99_ms": nothing(1e3 * frames.latency_p99_s[k]), "refused": int(frames.refused[k]),
            "held": int(frames.held[k].sum()), **so_far}


def event_text(e: dict) -> str:
    """An event in words: "step 12: slot 3 left (liveliness lost)"."""
    return event_sentence(int(e["step"]), e["type"], e.get("kind") or "", e.get("slot"), e.get("detail") or "")


def log_times_ns(frames: Frames) -> list[int]:
    """Each recorded step's time on the world's wall clock, ns since the epoch: the header's
    started_at plus the step's world time (step x dt where the record has none)."""
    h = frames.run.header
    started = float(h.get("started_at") or 0.0)
    t_s = np.where(np.isfinite(frames.t_s), frames.t_s, frames.step * float(h.get("dt", 0.0)))
    return [int(round((started + t) * 1e9)) for t in t_s]


def write_mcap(frames: Frames, events: list[dict], path: Path, seen: Seen | None = None) -> Path:
    foxglove, _m = need_sdk()
    h = frames.run.header
    T, n = frames.applied.shape
    dim = frames.positions.shape[-1]
    dt = float(h.get("dt", 0.0))
    leader = int(h.get("leader", -1))
    ctx = foxglove.Context()
    with foxglove.open_mcap(path, allow_overwrite=True, context=ctx):
        topics = SwarmTopics(ctx, n, leader, frames.mode_names, float(h.get("robot_diameter", 1.5)), dt)
        walls = np.array(h.get("walls") or [], dtype=float).reshape(-1, 2, 2)
        start = h.get("initial_positions", [[0.0] * dim] * n)
        path_points = ([start[leader]] if 0 <= leader < n else []) + list(h.get("leader_path") or [])
        if T:
            topics.log_arena(walls, path_points, 0.0)
        so_far, pending = {"joins": 0, "leaves": 0, "faults": 0}, sorted(events, key=lambda e: e["step"])
        for k in range(T):
            step = int(frames.step[k])
            while pending and pending[0]["step"] <= step:
                kind = {"join": "joins", "leave": "leaves", "fault": "faults"}.get(pending.pop(0)["type"])
                if kind:
                    so_far[kind] += 1
            topics.step(StepView(
                step, step * dt, float(frames.t_s[k]), frames.positions[k], frames.run.links[k],
                frames.applied[k], frames.modes[k], frames.latency_s[k], figures_of(frames, k, dict(so_far)),
                scans=None if seen is None else seen.scans.get(step),
                commands=None if seen is None else seen.commands.get(step, {})))
        for e in events:
            topics.event(event_text(e), e["type"] in ("fault", "leave"), int(e["step"]) * dt)
    layout_path = path.with_suffix(".layout.json")
    layout_path.write_text(foxglove_layout(frames, seen) + "\n")
    return path


def foxglove_layout(frames: Frames, seen: Seen | None = None) -> str:
    """A Foxglove layout (the SDK's own types): a 3D panel from above on the arena, frame world,
    a grid of 10 length units, the robots, links, poses and the first robot's scan shown; the
    other robots' scans listed, off. Beside it the events' Log and the links against time."""
    import foxglove.layouts as fl
    pos = frames.positions.reshape(-1, frames.positions.shape[-1])[:, :2] if len(frames) else np.zeros((1, 2))
    lo, hi = np.nanmin(pos, axis=0), np.nanmax(pos, axis=0)
    centre, span = (lo + hi) / 2, float(max(hi - lo)) + 10.0
    cells = math.ceil(span / 10)        # grid cells of 10 length units
    topics: dict = {t: fl.BaseRendererSceneUpdateTopicSettings(visible=True)
                    for t in ("/swarm/robots", "/swarm/links", "/swarm/arena", "/swarm/commands")}
    topics["/swarm/poses"] = fl.BaseRendererPosesTopicSettings(visible=False)
    if seen is not None:
        first = min((s for row in seen.scans.values() for s in row), default=0)
        for slot in range(frames.n):
            topics[f"/swarm/scans/{frame_of(slot)}"] = fl.BaseRendererPointCloudTopicSettings(
                visible=slot == first, point_size=6.0, decay_time=0.0, color_mode="flat", flat_color="#d62728")
            if seen.beams:
                topics[f"/swarm/beams/{frame_of(slot)}"] = fl.BaseRendererLaserScanTopicSettings(
                    visible=slot == first, point_size=3.0, decay_time=0.0, color_mode="flat", flat_color="#17becf")
    three = fl.ThreeDeePanel(title="swarm from above", config=fl.ThreeDeeConfig(
        camera_state=fl.ThreeDeeCameraState(perspective=False, distance=span * 1.2, phi=0.0, theta_offset=0.0,
                                            target_offset=(float(centre[0]), float(centre[1]), 0.0)),
        follow_mode="follow-none", follow_tf="world", topics=topics,
        layers={"grid": fl.BaseRendererGridLayerSettings(
            visible=True, frame_id="world", size=10.0 * cells, divisions=cells,
            position=(float(centre[0]), float(centre[1]), 0.0))}))
    side = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=1, content=fl.LogPanel(
            title="events", config=fl.LogConfig(topic_to_render="/swarm/events"))),
        fl.SplitItem(proportion=1, content=fl.PlotPanel(title="links", config=fl.PlotConfig(
            paths=[fl.PlotSeries(value="/swarm/figures.links", label="links")])))])
    layout = fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=three), fl.SplitItem(proportion=1, content=side)]))
    return json.dumps(json.loads(layout.to_json()), indent=1)
