"""The figures of `swarm timing`: distributions and time series of a run's period timing.

Split from ``quietswarm.analysis.timing_stats`` (the numbers); matplotlib's object API on the Agg
canvas, imported lazily, like ``quietswarm.analysis.plots``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from quietswarm.analysis.timing_stats import PHASES, timing_series
from swarm_contract.record import Record

PHASE_COLOURS = {"apply": "#1f77b4", "move": "#ff7f0e", "sense": "#2ca02c",
                 "publish": "#9467bd", "state": "#e377c2", "record": "#8c564b"}
LATENCY_COLOUR = "#1f4e9c"
COMPUTE_COLOUR = "#2ca02c"
BUSY_COLOUR = "#555555"
LATE_COLOUR = "#d62728"
MISS_COLOUR = "#ff7f0e"
DT_COLOUR = "black"
DPI = 150


def _plain_log_labels(axis) -> None:
    """Tick labels on a log axis as plain numbers (0.1, 1, 10), small like the rest; the minor
    ticks at 2 and 5 (and 3 within one decade) labelled too when the axis spans two decades or
    less."""
    from matplotlib.ticker import FuncFormatter

    def minor(v: float, _pos) -> str:
        lo, hi = sorted(axis.get_view_interval())
        if not (v > 0 and lo > 0) or math.log10(hi / lo) > 2:
            return ""
        mantissa = round(v / 10 ** math.floor(math.log10(v) + 1e-9))
        keep = (2, 3, 5) if math.log10(hi / lo) <= 1 else (2, 5)
        return f"{v:g}" if mantissa in keep else ""

    axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    axis.set_minor_formatter(FuncFormatter(minor))
    axis.set_tick_params(which="both", labelsize=7)


def _hist_panel(ax, values_s: np.ndarray, dt: float, colour: str, title: str,
                beside: tuple = ()) -> None:
    """A histogram of times on a log axis (so sub-millisecond and Δt-sized times both show),
    Δt as a vertical line, p50 and p99 as dotted ones. `beside`: (values_s, colour, label)
    of more distributions drawn over it, on the same bins, with no percentiles."""
    v = np.asarray(values_s, dtype=float).ravel()
    v = v[np.isfinite(v)] * 1e3
    extra = [(np.asarray(b, dtype=float).ravel() * 1e3, c, label) for b, c, label in beside]
    extra = [(b[np.isfinite(b) & (b > 0)], c, label) for b, c, label in extra]
    dt_ms = dt * 1e3
    ax.set_title(title, fontsize=9, loc="left")
    ax.set_xscale("log")
    ax.tick_params(labelsize=7.5)
    ax.grid(True, which="major", lw=0.3, color="0.85")
    ax.set_xlabel("ms (log scale)", fontsize=8)
    ax.set_ylabel("count", fontsize=8)
    positive = v[v > 0]
    if len(positive):
        everything = np.concatenate([positive, *(b for b, _, _ in extra)])
        lo = max(everything.min() * 0.8, 1e-4)
        hi = max(everything.max(), dt_ms) * 1.3
        bins = np.logspace(np.log10(lo), np.log10(hi), 60)
        ax.hist(positive, bins=bins, color=colour, alpha=0.85, zorder=2,
                label="total" if beside else None)
        for b, c, label in extra:
            ax.hist(b, bins=bins, histtype="step", color=c, lw=1.2, zorder=3, label=label)
        for q, ls, c in ((50, ":", MISS_COLOUR), (99, "--", LATE_COLOUR)):
            x = float(np.percentile(v, q))
            if x > 0:
                ax.axvline(x, color=c, lw=1.1, ls=ls, zorder=3,
                           label=f"p{q} = {x:.3g} ms")
        ax.set_xlim(lo, hi)
    else:
        ax.text(0.5, 0.5, "no samples", transform=ax.transAxes, ha="center", va="center",
                fontsize=9, color="0.4")
        ax.set_xlim(dt_ms / 100, dt_ms * 2)
    ax.axvline(dt_ms, color=DT_COLOUR, lw=1.3, zorder=4, label=f"dt = {dt_ms:.3g} ms")
    _plain_log_labels(ax.xaxis)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)


def plot_timing_hist(record: Record, out: Path, series: dict | None = None) -> Path:
    from matplotlib.figure import Figure

    s = series if series is not None else timing_series(record)
    dt = float(record.header["dt"])
    fig = Figure(figsize=(7.5, 7.2), dpi=DPI, layout="constrained")
    axes = fig.subplots(3, 1)
    n_lat = int(np.isfinite(s["latency"]).sum())
    n_cmp = int(np.isfinite(s["compute"]).sum())
    # On one machine the latency's parts are known too (robots on the world's own clock).
    parts = ((s["out"], COMPUTE_COLOUR, "scan out"), (s["back"], LATE_COLOUR, "command back"))
    split = any(np.isfinite(p).any() for p, _, _ in parts)
    _hist_panel(axes[0], s["latency"], dt, LATENCY_COLOUR,
                f"scan -> command latency, all slots pooled ({n_lat} commands)"
                + (", and its parts" if split else ""), beside=parts if split else ())
    _hist_panel(axes[1], s["compute"], dt, COMPUTE_COLOUR,
                f"robot compute time, scan arrival -> publish ({n_cmp} commands)")
    _hist_panel(axes[2], s["busy"], dt, BUSY_COLOUR,
                f"world busy time per period: apply + move + sense + publish + record "
                f"({len(s['busy'])} periods)")
    fig.suptitle(f"{record.header.get('mode', '')} run, {record.n_robots} robots: "
                 "timing distributions", fontsize=10)
    fig.savefig(out)
    return out


MAX_POINTS = 250        # longer runs are drawn in bins of several steps


def _bins(count: int) -> tuple[int, np.ndarray]:
    """(w, bin index of each row): w consecutive steps per bin, at most MAX_POINTS bins."""
    w = max(1, -(-count // MAX_POINTS))
    return w, np.arange(count) // w


def _binned(values: np.ndarray, index: np.ndarray, how) -> np.ndarray:
    """``how`` of the finite values of each bin (rows of ``values`` pooled); NaN where none."""
    out = np.full(int(index[-1]) + 1 if len(index) else 0, np.nan)
    for b in range(len(out)):
        v = np.asarray(values[index == b], dtype=float).ravel()
        v = v[np.isfinite(v)]
        if len(v):
            out[b] = how(v)
    return out


def plot_timing_series(record: Record, out: Path, series: dict | None = None) -> Path:
    from matplotlib.figure import Figure
    from matplotlib.transforms import blended_transform_factory

    s = series if series is not None else timing_series(record)
    dt_ms = float(record.header["dt"]) * 1e3
    w, index = _bins(len(s["step"]))
    x = _binned(s["step"], index, np.mean)
    per = "per step" if w == 1 else f"per bin of {w} steps"
    mean, peak = (lambda v: float(v.mean())), (lambda v: float(v.max()))
    fig = Figure(figsize=(7.5, 7.8), dpi=DPI, layout="constrained")
    ax_busy, ax_lat, ax_late = fig.subplots(3, 1, sharex=True)
    line = dict(lw=0.8, drawstyle="steps-mid")

    # world busy time by phase, lines on a log axis (sub-ms phases next to the dt line)
    busy_max = _binned(s["busy"] * 1e3, index, peak)
    ax_busy.plot(x, busy_max, color="0.6", label="busy, max" if w > 1 else "_", lw=0.6,
                 drawstyle="steps-mid", zorder=1)
    ax_busy.plot(x, _binned(s["busy"] * 1e3, index, mean), color="black",
                 label="busy = sum" + (", mean" if w > 1 else ""), zorder=3, **line)
    for p in PHASES:
        ax_busy.plot(x, _binned(s[p] * 1e3, index, mean), color=PHASE_COLOURS[p], label=p,
                     zorder=2, **line)
    ax_busy.axhline(dt_ms, color=DT_COLOUR, lw=1.1, ls="--", label=f"dt = {dt_ms:.3g} ms",
                    zorder=4)
    ax_busy.set_yscale("log")
    _plain_log_labels(ax_busy.yaxis)
    ax_busy.set_ylabel("world time (ms, log scale)", fontsize=8)
    ax_busy.set_title(f"world busy time by phase ({'mean ' if w > 1 else ''}{per})", fontsize=9,
                      loc="left")

    # scan -> command latency over the slots (pooled within a bin)
    p50 = _binned(s["latency"] * 1e3, index, lambda v: float(np.percentile(v, 50)))
    p99 = _binned(s["latency"] * 1e3, index, lambda v: float(np.percentile(v, 99)))
    pmax = _binned(s["latency"] * 1e3, index, peak)
    ax_lat.plot(x, pmax, color="0.6", label="max", lw=0.6, drawstyle="steps-mid", zorder=1)
    ax_lat.plot(x, p99, color=LATE_COLOUR, label="p99", zorder=2, **line)
    ax_lat.plot(x, p50, color=LATENCY_COLOUR, label="p50", zorder=3, **line)
    ax_lat.axhline(dt_ms, color=DT_COLOUR, lw=1.1, ls="--", label=f"dt = {dt_ms:.3g} ms",
                   zorder=4)
    misses = s["miss"].sum(axis=1)
    miss_steps = s["step"][misses > 0]
    if len(miss_steps):
        ax_lat.plot(miss_steps, np.full(len(miss_steps), 0.025), ls="none", marker="|",
                    markersize=8, markeredgewidth=0.8, color=MISS_COLOUR,
                    transform=blended_transform_factory(ax_lat.transData, ax_lat.transAxes),
                    label=f"deadline miss ({int(misses.sum())} in {len(miss_steps)} steps)",
                    zorder=5)
    ax_lat.set_yscale("log")
    _plain_log_labels(ax_lat.yaxis)
    ax_lat.set_ylabel("latency (ms, log scale)", fontsize=8)
    ax_lat.set_title(f"scan -> command latency over the slots, {per}", fontsize=9, loc="left")

    # how late each deadline was met (real time) / how long the world waited (lockstep)
    late_ms = _binned(s["late"] * 1e3, index, peak)
    overruns = int((s["late"] > 0).sum())
    if record.header.get("mode") == "lockstep":
        ax_late.plot(x, _binned(s["wait"] * 1e3, index, peak), color=BUSY_COLOUR,
                     label="wait for the answers" + (", max" if w > 1 else ""), **line)
        ax_late.set_ylabel("wait (ms)", fontsize=8)
        ax_late.set_title("lockstep: no deadlines, no overruns; the world's wait for the answers"
                          + ("" if w == 1 else f" (max {per})"), fontsize=9, loc="left")
    else:
        peak_of = ", max" if w > 1 else ""
        ax_late.plot(x, _binned(s["woke"] * 1e3, index, peak), color=BUSY_COLOUR,
                     label=f"woke after deadline{peak_of}", **line)
        ax_late.plot(x, late_ms, color=LATE_COLOUR,
                     label=f"late{peak_of} ({overruns} overrun{'' if overruns == 1 else 's'})", **line)
        stretched = int((s["slip"] > 0).sum())
        ax_late.plot(x, _binned(s["slip"] * 1e3, index, peak), color=MISS_COLOUR,
                     label=f"period stretched{peak_of} ({stretched})", **line)
        ax_late.set_ylabel("ms", fontsize=8)
        ax_late.set_title("the world's lateness at each deadline, and the stretch it cost"
                          + ("" if w == 1 else f" (max {per})"), fontsize=9, loc="left")
    ax_late.set_ylim(bottom=0, top=max(float(ax_late.get_ylim()[1]), 1.0))
    ax_late.set_xlabel("step", fontsize=8)
    for ax in (ax_busy, ax_lat, ax_late):
        ax.tick_params(which="both", labelsize=7)
        ax.grid(True, lw=0.3, color="0.85")
        ax.legend(fontsize=6.5, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    ax_late.set_xlim(s["step"][0] - 0.5, s["step"][-1] + 0.5)
    fig.suptitle(f"{record.header.get('mode', '')} run, {record.n_robots} robots: timing over "
                 "the run", fontsize=10)
    fig.savefig(out)
    return out


def plot_timing(record: Record, record_path: str | Path, out_dir: str | Path | None = None,
                series: dict | None = None) -> list[Path]:
    """Write ``<stem>-timing-hist.png`` and ``<stem>-timing-series.png`` (into ``out_dir``, by
    default the record's folder) and return their paths."""
    record_path = Path(record_path)
    out = Path(out_dir) if out_dir is not None else record_path.parent
    out.mkdir(parents=True, exist_ok=True)
    s = series if series is not None else timing_series(record)
    stem = record_path.stem
    return [plot_timing_hist(record, out / f"{stem}-timing-hist.png", s),
            plot_timing_series(record, out / f"{stem}-timing-series.png", s)]
