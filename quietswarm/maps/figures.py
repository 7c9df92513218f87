"""Figures of the corridor study: a map with the paths its robots took (docs/autonomous.md).

Drawn with matplotlib's object API on the Agg canvas (no pyplot, no display), like
quietswarm/analysis/plots.py, whose colours it shares.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quietswarm.analysis.plots import DPI, FOLLOWER_COLOUR, LEADER_COLOUR
from quietswarm.maps.generator import HALF_HEIGHT, CorridorMap

MODE_TITLES = {"autonomous": "autonomous switching", "preloaded": "pre-loaded switches",
               "none": "amorphous only"}


def draw_map(ax, m: CorridorMap, positions: np.ndarray | None = None, title: str = "",
             line_mask: np.ndarray | None = None) -> None:
    """The map's walls, start and the leader's path; with ``positions`` (T, n, 2) every robot's
    track (followers thin, the leader bold) and the final positions as disks. ``line_mask``
    (T - 1, n) bool: where a follower was lined up, its track is drawn darker."""
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Circle

    walls = np.array(m.walls(), dtype=float)
    ax.add_collection(LineCollection(list(walls), colors="black", linewidths=1.6, zorder=2))
    path = np.array((m.start[-1],) + m.waypoints)
    ax.plot(path[:, 0], path[:, 1], ls=(0, (4, 3)), lw=0.8, color="0.55", zorder=1)
    leader = len(m.start) - 1
    if positions is not None:
        for i in range(positions.shape[1]):
            if i == leader:
                continue
            seg = np.stack([positions[:-1, i], positions[1:, i]], axis=1)     # (T-1, 2, 2)
            colours = np.where(line_mask[:, i], 0, 1) if line_mask is not None else np.ones(len(seg))
            ax.add_collection(LineCollection(list(seg), colors=[("#0b7a3e", "#7fa3d6")[int(c)] for c in colours],
                                             linewidths=0.5, zorder=3))
        ax.plot(positions[:, leader, 0], positions[:, leader, 1], "-", lw=1.2, color=LEADER_COLOUR,
                zorder=4)
        final = positions[-1]
    else:
        final = np.array(m.start)
    r = 0.75
    ax.add_collection(PatchCollection([Circle(p, r) for i, p in enumerate(final) if i != leader],
                                      facecolor="white", edgecolor=FOLLOWER_COLOUR, linewidth=0.8,
                                      zorder=5))
    ax.add_patch(Circle(final[leader], r, facecolor=LEADER_COLOUR, edgecolor=LEADER_COLOUR, zorder=6))
    ax.set_xlim(-100.0, m.x_max)
    ax.set_ylim(-HALF_HEIGHT, HALF_HEIGHT)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=6, length=2)
    if title:
        ax.set_title(title, fontsize=8, pad=2)


def plot_maps(maps: list[tuple[CorridorMap, dict]], out: Path, columns: int = 2) -> Path:
    """One panel per (map, {"positions":..., "line_mask":..., "title":...}); written to ``out``."""
    from matplotlib.figure import Figure

    rows = -(-len(maps) // columns)
    fig = Figure(figsize=(4.2 * columns, 2.1 * rows + 0.2), dpi=DPI, layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, columns, squeeze=False)).ravel()
    for ax, (m, extra) in zip(axes, maps):
        draw_map(ax, m, extra.get("positions"), extra.get("title", f"{m.family}, seed {m.seed}"),
                 extra.get("line_mask"))
    for ax in axes[len(maps):]:
        ax.set_visible(False)
    fig.savefig(out)
    return out


def line_mask(cost_names: list[list[str]], n: int) -> np.ndarray:
    """(T - 1, n) bool: slot i was lined up when it answered scan k (any cost but the initial
    amorphous one: the autonomous line or a pre-loaded line)."""
    if not cost_names:
        return np.zeros((0, n), dtype=bool)
    return np.array([[name not in ("", "amorphous") for name in step] for step in cost_names])


def mode_panels(m: CorridorMap) -> list[tuple[CorridorMap, dict]]:
    """The map run in-process in each switching mode (quietswarm.maps.study.run_map): panels."""
    from quietswarm.maps.generator import MODES
    from quietswarm.maps.study import run_map

    panels = []
    for mode in MODES:
        out, positions, names = run_map(m.family, m.seed, mode, keep=True)
        verdict = (f"leader at end, step {out.reached_step}" if out.reached
                   else "leader short of its end")
        panels.append((m, {"positions": positions, "line_mask": line_mask(names, positions.shape[1]),
                           "title": f"{m.family}, seed {m.seed}: {MODE_TITLES[mode]} ({verdict})"}))
    return panels


def draw_modes(m: CorridorMap, out: Path) -> Path:
    """One map, its three modes side by side."""
    return plot_maps(mode_panels(m), out, columns=3)


def draw_families(families, seed: int, out: Path) -> Path:
    """One map per family (``seed``), a row each, the three modes side by side."""
    from quietswarm.maps.generator import corridor_map
    return plot_maps([p for f in families for p in mode_panels(corridor_map(f, seed))], out,
                     columns=3)
