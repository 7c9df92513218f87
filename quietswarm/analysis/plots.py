"""Figures from a run record, drawn like the paper's (section V):

* ``<stem>-snapshots.png`` -- Fig. 3 / Fig. 5: the arena at a few steps, one panel each, robots
  as disks of their true diameter (the leader filled, followers hollow), walls, the leader's
  trajectory so far (solid) and its waypoint path (dashed), links as thin grey lines.
* ``<stem>-links.png`` -- Fig. 4: the number of links per iteration against the N-1 connected
  minimum, fault events (if the record has any) ticked along the bottom.

Reads only the record. Drawn with matplotlib's object API on the Agg canvas (no pyplot, no
display, no global backend switch), so it is safe inside tests and other tools.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from swarm_contract.errors import BadInput
from swarm_contract.record import Record, read_record

DEFAULT_SNAPSHOTS = 5
LEADER_COLOUR = "#d62728"
FOLLOWER_COLOUR = "#1f4e9c"
LINK_COLOUR = "0.7"
DPI = 150


def _xy(points: np.ndarray) -> np.ndarray:
    """The x-y plane of (..., dim) points (dim 1 sits on y = 0; dim 3 is seen from above)."""
    points = np.asarray(points, dtype=float)
    if points.shape[-1] >= 2:
        return points[..., :2]
    return np.concatenate([points, np.zeros_like(points)], axis=-1)


def _leader(record: Record) -> int | None:
    leader = record.header.get("leader")
    return int(leader) if leader is not None and 0 <= int(leader) < record.n_robots else None


def arena_limits(record: Record, positions: np.ndarray) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1): the walls' bounding box if any, else the robots' with a margin."""
    walls = np.array(record.header.get("walls") or [], dtype=float).reshape(-1, 2)
    if len(walls):
        (x0, y0), (x1, y1) = walls.min(axis=0), walls.max(axis=0)
        pad = 0.02 * max(x1 - x0, y1 - y0, 1.0)
    else:
        pts = _xy(positions).reshape(-1, 2)
        path = np.array(record.header.get("leader_path") or [], dtype=float).reshape(-1, 2)
        pts = np.vstack([pts, path]) if len(path) else pts
        (x0, y0), (x1, y1) = pts.min(axis=0), pts.max(axis=0)
        pad = 0.08 * max(x1 - x0, y1 - y0, 1.0) + float(record.header.get("robot_diameter", 1.0))
    return x0 - pad, x1 + pad, y0 - pad, y1 + pad


def snapshot_indices(record: Record, steps: list[int] | None = None,
                     count: int = DEFAULT_SNAPSHOTS) -> list[int]:
    """Indices into ``record.steps``: the recorded steps asked for, or ``count`` evenly spaced
    ones including the first and the last."""
    numbers = np.array([s["step"] for s in record.steps])
    if not len(numbers):
        raise BadInput("the record has no steps to plot")
    if steps is None:
        if count < 1:
            raise BadInput(f"--snapshots must be at least 1, got {count}")
        return sorted(set(np.linspace(0, len(numbers) - 1, count).round().astype(int).tolist()))
    out = []
    for step in steps:
        if not numbers[0] <= step <= numbers[-1]:
            raise BadInput(f"step {step} is outside the record (steps {numbers[0]}..{numbers[-1]})")
        out.append(int(np.abs(numbers - step).argmin()))     # the nearest recorded step
    return out


def _panel(ax, record: Record, positions: np.ndarray, index: int, limits, links: bool) -> None:
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Circle

    h = record.header
    leader = _leader(record)
    pos = _xy(positions[index])
    radius = float(h.get("robot_diameter", 1.5)) / 2
    walls = np.array(h.get("walls") or [], dtype=float).reshape(-1, 2, 2)
    if len(walls):
        ax.add_collection(LineCollection(list(walls), colors="black", linewidths=2.5, zorder=2,
                                         capstyle="projecting"))
    if links:
        pairs = np.array(record.steps[index]["links"], dtype=int).reshape(-1, 2)
        if len(pairs):
            ax.add_collection(LineCollection(pos[pairs], colors=LINK_COLOUR, linewidths=0.5,
                                             zorder=1))
    if leader is not None:
        path = np.array(h.get("leader_path") or [], dtype=float).reshape(-1, 2)
        start = _xy(np.array(h.get("initial_positions") or positions[0], dtype=float))[leader]
        path = np.vstack([start, _xy(path)]) if len(path) else start[None]
        ax.plot(path[:, 0], path[:, 1], ls=(0, (4, 3)), lw=0.8, color="0.55", zorder=1)
        trail = _xy(positions[: index + 1, leader])
        ax.plot(trail[:, 0], trail[:, 1], "-", lw=1.1, color=LEADER_COLOUR, zorder=3)
    followers = [i for i in range(len(pos)) if i != leader]
    ax.add_collection(PatchCollection([Circle(pos[i], radius) for i in followers], zorder=4,
                                      facecolor="white", edgecolor=FOLLOWER_COLOUR, linewidth=0.9))
    if leader is not None:
        ax.add_patch(Circle(pos[leader], radius, facecolor=LEADER_COLOUR,
                            edgecolor=LEADER_COLOUR, linewidth=0.9, zorder=5))
    x0, x1, y0, y1 = limits
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x", labelpad=1)
    ax.set_ylabel("y", labelpad=1)
    ax.tick_params(labelsize=7, length=2.5)
    step = record.steps[index]
    ax.set_title(f"step {step['step']}  ({len(step['links'])} links)", fontsize=9, pad=3)


def plot_snapshots(record: Record, out: Path, indices: list[int], links: bool = True) -> Path:
    from matplotlib.figure import Figure
    from matplotlib.layout_engine import ConstrainedLayoutEngine
    from matplotlib.lines import Line2D

    positions = record.positions()
    limits = arena_limits(record, positions)
    aspect = (limits[1] - limits[0]) / max(limits[3] - limits[2], 1e-9)
    k = len(indices)
    cols = 1 if aspect >= 1.6 or k == 1 else min(k, 2 if aspect >= 0.8 else 3)
    rows = -(-k // cols)
    width = 6.5 if cols == 1 else 3.6 * cols
    panel_h = (width / cols - 0.6) / aspect + 0.6        # the axes box, then title and x axis
    fig = Figure(figsize=(width, rows * panel_h + 0.3), dpi=DPI,
                 layout=ConstrainedLayoutEngine(h_pad=0.02, hspace=0.0))
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax, index in zip(axes, indices):
        _panel(ax, record, positions, index, limits, links)
    for ax in axes[k:]:
        ax.set_visible(False)
    dot: dict[str, Any] = dict(ls="none", marker="o", markersize=6, markeredgewidth=1.0)
    handles = [Line2D([], [], color=LEADER_COLOUR, markerfacecolor=LEADER_COLOUR,
                      label="leader robot", **dot),
               Line2D([], [], color=FOLLOWER_COLOUR, markerfacecolor="white",
                      label="follower robots", **dot),
               Line2D([], [], color=LEADER_COLOUR, lw=1.1, label="leader trajectory"),
               Line2D([], [], color="0.55", lw=0.8, ls=(0, (4, 3)), label="leader path")]
    if links:
        handles.append(Line2D([], [], color=LINK_COLOUR, lw=0.8, label="links"))
    fig.legend(handles=handles, loc="outside upper center", ncol=len(handles), fontsize=7.5,
               frameon=False, handlelength=1.8, columnspacing=1.2)
    fig.savefig(out)
    return out


def plot_links(record: Record, out: Path) -> Path:
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator
    from matplotlib.transforms import blended_transform_factory

    steps = np.array([s["step"] for s in record.steps], dtype=int)
    counts = record.link_counts()
    n = record.n_robots
    fig = Figure(figsize=(6.5, 3.0), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    ax.plot(steps, counts, "-", lw=0.9, color=FOLLOWER_COLOUR, label="links", zorder=3)
    ax.axhline(n - 1, ls="--", lw=1.0, color="black", label=f"N-1 = {n - 1}: connected minimum",
               zorder=2)
    faults = [e for e in record.events.get("fault", []) if isinstance(e.get("step"), (int, float))]
    if faults:
        kinds = sorted({str(e.get("kind", "fault")) for e in faults})
        ax.plot([e["step"] for e in faults], [0.0] * len(faults), ls="none", marker=2,
                markersize=7, markeredgewidth=1.2, color=LEADER_COLOUR, clip_on=False,
                transform=blended_transform_factory(ax.transData, ax.transAxes),
                label=f"faults ({', '.join(kinds)})")
    top = max(int(counts.max()) if len(counts) else 0, n - 1)
    ax.set_ylim(0, top * 1.25 + 1)      # room for the legend above the curve
    ax.set_xlim(steps[0] if len(steps) else 0, max(steps[-1] if len(steps) else 1, 1))
    ax.set_xlabel("iterations")
    ax.set_ylabel("number of links")
    ax.tick_params(labelsize=8)
    ax.yaxis.set_major_locator(MaxNLocator(integer=True, steps=[1, 2, 5, 10]))
    ax.grid(True, lw=0.3, color="0.85")
    ax.legend(loc="best", fontsize=8, framealpha=0.9)
    fig.savefig(out)
    return out


def plot_record(record_path: str | Path, out_dir: str | Path | None = None,
                snapshot_steps: list[int] | None = None, links: bool = True,
                snapshots: int = DEFAULT_SNAPSHOTS) -> list[Path]:
    """Write ``<stem>-snapshots.png`` and ``<stem>-links.png`` (into ``out_dir``, by default the
    record's folder) and return their paths. ``snapshot_steps`` picks the snapshot steps (the
    nearest recorded ones); otherwise ``snapshots`` evenly spaced steps, first and last included.
    ``links`` draws the links in the snapshots."""
    record_path = Path(record_path)
    record = read_record(record_path)
    indices = snapshot_indices(record, snapshot_steps, snapshots)
    out = Path(out_dir) if out_dir is not None else record_path.parent
    out.mkdir(parents=True, exist_ok=True)
    stem = record_path.stem
    return [plot_snapshots(record, out / f"{stem}-snapshots.png", indices, links),
            plot_links(record, out / f"{stem}-links.png")]
