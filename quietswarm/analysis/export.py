"""A record as tidy tables for notebooks: `swarm export RECORD --format parquet|csv --out DIR`
(`--format mcap`: quietswarm/analysis/mcap_export.py; `--format ros2bag`: quietswarm/ros2/bag.py).

    slots.*    one row per (recorded step, slot): (steps + 1) x robots rows
    links.*    one row per (step, link)
    events.*   one row per event: joins, leaves, faults, answers refused as stale
    steps.*    one row per recorded step: the strip's figures and the world's own times
    scans.*, beams.*, commands.*   with --record-scans only: each point sensed, each beam, each
               command applied (quietswarm/analysis/scan_data.py)
    run.json   what the run was (scenario, n, dt, mode, seed, how it ended)

Every table has `sim_t_s` (step x dt, the run's own time) and `wall_t_s` (the world's clock when
the step was recorded); the Parquet files carry each column's unit in their metadata.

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
from quietswarm.analysis.scan_data import Seen, beam_table, command_table, run_seen, scan_table
from swarm_contract.errors import BadInput

FORMATS = ("parquet", "csv", "mcap", "ros2bag", "rrd")
STEP_PHASES = ("apply", "move", "sense", "publish", "state", "record", "busy", "wait", "late",
               "woke", "slip", "hold", "stall")


# Each column's unit, in the Parquet files' metadata (b"units": JSON); a column not named has none.
UNITS = {"sim_t_s": "s", "wall_t_s": "s", "latency_s": "s", "compute_s": "s", "x": "length", "y": "length",
         "z": "length", "vx": "length/s", "vy": "length/s", "vz": "length/s", "speed": "length/s",
         "heading_deg": "deg (from +x, counter-clockwise)", "angle_deg": "deg (from +x, counter-clockwise)",
         "range": "length", "length": "length", "clamp_bound": "length",
         **{f"{p}_s": "s" for p in STEP_PHASES},
         **{f"{p}{a}": "length" for p in ("step_", "rx", "world_", "fix_") for a in ("x", "y", "z")}}


def mode_names_of(frames: Frames) -> np.ndarray:
    """(T, n) each robot's mode name per step ("" where it has no plan)."""
    names = np.array([*frames.mode_names, ""], dtype=object)
    modes = frames.modes.astype(int)
    return names[np.where(modes == 255, len(names) - 1, modes)]


def slot_table(frames: Frames, seen: Seen | None = None) -> dict[str, np.ndarray]:
    T, n = frames.applied.shape
    dim = frames.positions.shape[-1]
    dt = frames.run.dt_s
    table = {"step": np.repeat(frames.step, n), "sim_t_s": np.repeat(frames.step * dt, n),
             "wall_t_s": np.repeat(frames.t_s, n), "slot": np.tile(np.arange(n), T)}
    for axis, name in zip(range(dim), "xyz"):
        table[name] = frames.positions[:, :, axis].ravel()
    # The true motion of the step (step 0: none yet), and its heading where it moved.
    moved = np.diff(frames.positions, axis=0, prepend=frames.positions[:1]) / dt
    moved[0] = np.nan
    for axis, name in zip(range(dim), "xyz"):
        table[f"v{name}"] = moved[:, :, axis].ravel()
    speed = np.linalg.norm(moved, axis=-1)
    table["speed"] = speed.ravel()
    heading = np.degrees(np.arctan2(moved[:, :, 1], moved[:, :, 0]))
    table["heading_deg"] = np.where(speed > 0, heading, np.nan).ravel()
    asked = np.full((T, n, dim), np.nan)        # the commanded step (with --record-scans)
    if seen is not None:
        row_of = {int(k): i for i, k in enumerate(frames.step)}
        for k, by_slot in seen.commands.items():
            if int(k) in row_of:
                for slot, c in by_slot.items():
                    asked[row_of[int(k)], slot] = c.step
    for axis, name in zip(range(dim), "xyz"):
        table[f"step_{name}"] = asked[:, :, axis].ravel()
    leader = int(frames.run.header.get("leader", -1))
    table.update(applied=frames.applied.ravel(), held=frames.held.ravel(),
                 latency_s=frames.latency_s.ravel(), compute_s=frames.compute_s.ravel(),
                 mode=mode_names_of(frames).ravel(), leader=np.tile(np.arange(n) == leader, T))
    return table


def link_table(frames: Frames) -> dict[str, np.ndarray]:
    counts = frames.link_counts
    pairs = np.concatenate(frames.run.links) if len(frames.run.links) else np.zeros((0, 2), int)
    return {"step": np.repeat(frames.step, counts), "sim_t_s": np.repeat(frames.step * frames.run.dt_s, counts),
            "wall_t_s": np.repeat(frames.t_s, counts), "i": pairs[:, 0], "j": pairs[:, 1]}


def event_table(events: list[dict], dt: float = math.nan) -> dict[str, np.ndarray]:
    def column(key, kind):
        return np.array([e[key] if e[key] is not None else kind() for e in events], dtype=object)
    step = np.array([e["step"] for e in events], dtype=int)
    return {"step": step, "sim_t_s": step * dt,
            "wall_t_s": np.array([np.nan if e["t_s"] is None else float(e["t_s"]) for e in events]),
            "type": column("type", str), "kind": column("kind", str),
            "slot": np.array([e["slot"] if isinstance(e["slot"], int) else -1 for e in events], dtype=int),
            "detail": column("detail", str)}


def step_table(frames: Frames) -> dict[str, np.ndarray]:
    timing = frames.run.timing
    table = {"step": frames.step, "sim_t_s": frames.step * frames.run.dt_s, "wall_t_s": frames.t_s,
             "links": frames.link_counts,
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
            "modes": frames.mode_names, "mode_kinds": frames.mode_kinds,
            "record_scans": bool(h.get("record_scans", False)),
            "time": {"sim_t_s": "step x dt_s, s", "wall_t_s": "the world's clock since it started, s "
                     "(unix time: + started_at)"}}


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
    units = {name: UNITS[name] for name in table if name in UNITS}
    pq.write_table(pa.table(columns).replace_schema_metadata({"units": json.dumps(units)}), path,
                   compression="zstd")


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
    frames, events, seen = run_frames(run), run_events(run), run_seen(run)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if fmt == "mcap":
        from quietswarm.analysis.mcap_export import write_mcap
        return [write_mcap(frames, events, out / f"{Path(record_path).stem}.mcap", seen)]
    if fmt == "ros2bag":            # a bag folder: metadata.yaml and its MCAP file
        from quietswarm.ros2.bag import write_ros2bag
        return [write_ros2bag(frames, out / Path(record_path).stem)]
    if fmt == "rrd":
        from quietswarm.analysis.rrd_export import write_rrd
        return [write_rrd(frames, events, out / f"{Path(record_path).stem}.rrd", seen)]
    write = _parquet if fmt == "parquet" else _csv
    paths = []
    tables = [("slots", slot_table(frames, seen)), ("links", link_table(frames)),
              ("events", event_table(events, run.dt_s)), ("steps", step_table(frames))]
    if seen is not None:
        modes = mode_names_of(frames)
        tables += [("scans", scan_table(run, seen)), *([("beams", beam_table(run, seen))] if seen.beams else []),
                   ("commands", command_table(run, seen, lambda i, slot: modes[i, slot]))]
    for name, table in tables:
        path = out / f"{name}.{fmt}"
        write(table, path)
        paths.append(path)
    info = out / "run.json"
    info.write_text(json.dumps(run_info(frames), indent=1) + "\n")
    return [*paths, info]
