"""A record as tidy tables for notebooks: `swarm export RECORD --format parquet|csv --out DIR`
(`--format mcap`: quietswarm/analysis/mcap_export.py; `--format ros2bag`: quietswarm/ros2/bag.py).

    slots.*    one row per (recorded step, slot): (steps + 1) x robots rows
    links.*    one row per (step, link)
    events.*   one row per event: joins, leaves, faults, answers refused as stale
    steps.*    one row per recorded step: the strip's figures and the world's own times
    run.json   what the run was (scenario, n, dt, mode, seed, how it ended)

Columns and units are in docs/seeing.md. Parquet needs pyarrow (the `export` extra); CSV
needs nothing beyond the standard library. Numbers missing (no command in a step, step 0's
timing) are null in Parquet and empty in CSV.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from quietswarm.analysis.frames import Frames, run_events, run_frames
from quietswarm.analysis.run_data import load_record
from swarm_contract.errors import BadInput

FORMATS = ("parquet", "csv", "mcap", "ros2bag")
STEP_PHASES = ("apply", "move", "sense", "publish", "state", "record", "busy", "wait", "late",
               "woke", "slip", "hold", "stall")


def slot_table(frames: Frames) -> dict[str, np.ndarray]:
    T, n = frames.applied.shape
    dim = frames.positions.shape[-1]
    names = np.array([*frames.mode_names, ""], dtype=object)
    modes = frames.modes.astype(int)
    table = {"step": np.repeat(frames.step, n), "t_s": np.repeat(frames.t_s, n),
             "slot": np.tile(np.arange(n), T)}
    for axis, name in zip(range(dim), "xyz"):
        table[name] = frames.positions[:, :, axis].ravel()
    leader = int(frames.run.header.get("leader", -1))
    table.update(applied=frames.applied.ravel(), held=frames.held.ravel(),
                 latency_s=frames.latency_s.ravel(), compute_s=frames.compute_s.ravel(),
                 mode=names[np.where(modes == 255, len(names) - 1, modes)].ravel(),
                 leader=np.tile(np.arange(n) == leader, T))
    return table


def link_table(frames: Frames) -> dict[str, np.ndarray]:
    counts = frames.link_counts
    pairs = np.concatenate(frames.run.links) if len(frames.run.links) else np.zeros((0, 2), int)
    return {"step": np.repeat(frames.step, counts), "i": pairs[:, 0], "j": pairs[:, 1]}


def event_table(events: list[dict]) -> dict[str, np.ndarray]:
    def column(key, kind):
        return np.array([e[key] if e[key] is not None else kind() for e in events], dtype=object)
    return {"step": np.array([e["step"] for e in events], dtype=int),
            "t_s": np.array([np.nan if e["t_s"] is None else float(e["t_s"]) for e in events]),
            "type": column("type", str), "kind": column("kind", str),
            "slot": np.array([e["slot"] if isinstance(e["slot"], int) else -1 for e in events], dtype=int),
            "detail": column("detail", str)}


def step_table(frames: Frames) -> dict[str, np.ndarray]:
    timing = frames.run.timing
    table = {"step": frames.step, "t_s": frames.t_s, "links": frames.link_counts,
             "held": frames.held.sum(axis=1), "applied": frames.applied.sum(axis=1),
             "applied_share": frames.applied_share, "latency_p50_s": frames.latency_p50_s,
             "latency_p99_s": frames.latency_p99_s, "refused": frames.refused}
    row_of = {int(k): i for i, k in enumerate(frames.step)}
    for phase in STEP_PHASES:
        column = np.full(len(frames), np.nan)
        for j, k in enumerate(timing.get("step", [])):
            if int(k) in row_of:
                column[row_of[int(k)]] = timing[phase][j]
        table[f"{phase}_s"] = column
    return table


def run_info(frames: Frames) -> dict:
    h, run = frames.run.header, frames.run
    summary = run.summary or {}
    return {"record": str(run.path), "scenario": (h.get("scenario") or {}).get("name"),
            "n_robots": frames.n, "dim": h.get("dim"), "leader": h.get("leader"),
            "dt_s": h.get("dt"), "steps_planned": h.get("steps"), "steps_recorded": len(frames),
            "seed": h.get("seed"), "mode": h.get("mode"), "started_at": h.get("started_at"),
            "truncated": bool(run.truncated), "ended": summary.get("reason"),
            "leader_reached_end_step": summary.get("leader_reached_end_step"),
            "modes": frames.mode_names, "mode_kinds": frames.mode_kinds}


def _parquet(table: dict[str, np.ndarray], path: Path) -> None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise BadInput("--format parquet needs pyarrow (pip install 'quietswarm[export]'), "
                         "or use --format csv") from None
    columns = {}
    for name, values in table.items():
        if values.dtype == object:       # text: dictionary-encoded, a handful of distinct values
            columns[name] = pa.array(values.tolist(), type=pa.string()).dictionary_encode()
        elif values.dtype.kind == "f":
            columns[name] = pa.array(values, mask=np.isnan(values))
        else:
            columns[name] = pa.array(values)
    pq.write_table(pa.table(columns), path, compression="zstd")


def _csv(table: dict[str, np.ndarray], path: Path) -> None:
    names = list(table)
    cells = []
    for name in names:
        values = table[name]
        if values.dtype.kind == "f":
            cells.append(["" if not math.isfinite(x) else repr(x) for x in values.tolist()])
        elif values.dtype.kind == "b":
            cells.append(["true" if x else "false" for x in values.tolist()])
        else:
            cells.append(["" if x is None else str(x) for x in values.tolist()])
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(names)
        writer.writerows(zip(*cells))


def export_record(record_path: str | Path, out_dir: str | Path, fmt: str) -> list[Path]:
    """Write the tables (or the MCAP file) into `out_dir`; returns the paths written."""
    if fmt not in FORMATS:
        raise BadInput(f"--format {fmt}: must be one of {', '.join(FORMATS)}")
    run = load_record(record_path)
    frames, events = run_frames(run), run_events(run)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if fmt == "mcap":
        from quietswarm.analysis.mcap_export import write_mcap
        return [write_mcap(frames, events, out / f"{Path(record_path).stem}.mcap")]
    if fmt == "ros2bag":            # a bag folder: metadata.yaml and its MCAP file
        from quietswarm.ros2.bag import write_ros2bag
        return [write_ros2bag(frames, out / Path(record_path).stem)]
    write = _parquet if fmt == "parquet" else _csv
    paths = []
    for name, table in (("slots", slot_table(frames)), ("links", link_table(frames)),
                        ("events", event_table(events)), ("steps", step_table(frames))):
        path = out / f"{name}.{fmt}"
        write(table, path)
        paths.append(path)
    info = out / "run.json"
    info.write_text(json.dumps(run_info(frames), indent=1) + "\n")
    return [*paths, info]
