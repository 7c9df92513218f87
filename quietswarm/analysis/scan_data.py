"""What each robot sensed and asked for, from a record made with `--record-scans`
(world_server/scan_log.py writes it): the replay page, the Parquet tables and the MCAP read it here.

    seen = run_seen(quietswarm.load_record(path))      # None: the record has no scans
    seen.scans[k][slot]      # Sensed: scan k as sent (points in the robot's frame, its fix, beams)
    seen.commands[k][slot]   # Asked: the command applied in period k (the last, free running)

A command's clamp is what the record can tell of it: the longest step Theorem 1's constraints
(1) and (2) allow along its direction on the scan it answered (robot_agent/constraints.py), and
whether the step asked reached it (then the clamp shortened it, or the gradient stopped there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quietswarm.analysis.run_data import RunData
from robot_agent.constraints import max_step_length
from swarm_contract.wall_specs import dequantize_ranges

AT_CLAMP = 1e-9     # a step this close to its bound (relative) is at it


@dataclass(frozen=True)
class Sensed:
    points: np.ndarray              # (m, dim) relative positions sensed, robot frame (= world axes)
    fix: np.ndarray                 # (dim,) its own noisy position, world frame
    ranges: np.ndarray | None       # (B,) beam b at angle 2 pi b / B, world length; None: no beams


@dataclass(frozen=True)
class Asked:
    seq: int                        # the scan it answered
    step: np.ndarray                # (dim,) displacement asked for, robot frame
    compute_s: float                # the robot's own time on it
    latency_s: float                # scan published -> command arrived (world clock)
    bound: float                    # the longest step (1) and (2) allow along it on scan `seq`
    at_clamp: bool                  # |step| reached `bound`

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.step))


@dataclass(frozen=True)
class Seen:
    scans: dict[int, dict[int, Sensed]]
    commands: dict[int, dict[int, Asked]]
    beams: int                      # 0: no range finder


def clamp_bound(step: np.ndarray, points: np.ndarray, dm: float) -> float:
    """The longest step along `step`'s direction that (1) and (2) allow on `points` (inf: no step)."""
    length = float(np.linalg.norm(step))
    if length == 0.0 or not math.isfinite(length):
        return math.inf
    return max_step_length((step / length).tolist(), points.tolist(), dm)


def run_seen(run: RunData) -> Seen | None:
    scan_entries = run.record.events.get("scans", [])
    command_entries = run.record.events.get("commands", [])
    if not scan_entries and not command_entries:
        return None
    dim, dm = int(run.header["dim"]), float(run.header["dm"])
    scans: dict[int, dict[int, Sensed]] = {}
    beams = 0
    for e in scan_entries:
        row: dict[int, Sensed] = {}
        ranges = e.get("ranges")
        for i, slot in enumerate(e["slots"]):
            readings = None
            if ranges is not None:
                beams = len(ranges[i]) // 2
                readings = np.array(dequantize_ranges(ranges[i], beams, float(e["range_max"])))
            row[int(slot)] = Sensed(np.array(e["points"][i], dtype=float).reshape(-1, dim),
                                    np.array(e["fixes"][i], dtype=float), readings)
        scans[int(e["step"])] = row
    published = {int(s["step"]): float(s["t"]) for s in scan_entries}
    commands: dict[int, dict[int, Asked]] = {}
    for e in command_entries:
        row_c: dict[int, Asked] = commands.setdefault(int(e["step"]), {})
        for i, slot in enumerate(e["slots"]):
            seq, step = int(e["seq"][i]), np.array(e["step_asked"][i], dtype=float)
            sensed = scans.get(seq, {}).get(int(slot))
            bound = clamp_bound(step, sensed.points, dm) if sensed is not None else math.nan
            length = float(np.linalg.norm(step))
            row_c[int(slot)] = Asked(seq, step, float(e["compute_s"][i]),
                                     float(e["arrival_t"][i]) - published.get(seq, math.nan), bound,
                                     bool(math.isfinite(bound) and length >= bound * (1 - AT_CLAMP)))
    return Seen(scans, commands, beams)


def scan_table(run: RunData, seen: Seen) -> dict[str, np.ndarray]:
    """One row per (scan, slot, point sensed): where it was in the robot's frame and in the
    world's (from where the robot truly stood when scanned)."""
    dim, dt = int(run.header["dim"]), run.dt_s
    row_of = {int(k): i for i, k in enumerate(run.step)}
    rows: list[tuple] = []
    for k, by_slot in sorted(seen.scans.items()):
        i = row_of.get(k)
        if i is None:
            continue
        for slot, s in sorted(by_slot.items()):
            origin = run.positions[i, slot]
            for j, p in enumerate(s.points):
                rows.append((k, k * dt, float(run.t_s[i]), slot, j, *p, *(origin + p), *s.fix))
    names = ["step", "sim_t_s", "wall_t_s", "slot", "point", *(f"r{a}" for a in "xyz"[:dim]),
             *(f"world_{a}" for a in "xyz"[:dim]), *(f"fix_{a}" for a in "xyz"[:dim])]
    return _columns(names, rows, ints=("step", "slot", "point"))


def beam_table(run: RunData, seen: Seen) -> dict[str, np.ndarray]:
    """One row per (scan, slot, beam): its angle and reading (empty without a range finder)."""
    dt, rows = run.dt_s, []
    row_of = {int(k): i for i, k in enumerate(run.step)}
    for k, by_slot in sorted(seen.scans.items()):
        if k not in row_of:
            continue
        for slot, s in sorted(by_slot.items()):
            if s.ranges is None:
                continue
            B = len(s.ranges)
            rows += [(k, k * dt, float(run.t_s[row_of[k]]), slot, b, 360.0 * b / B, float(r))
                     for b, r in enumerate(s.ranges)]
    return _columns(["step", "sim_t_s", "wall_t_s", "slot", "beam", "angle_deg", "range"], rows,
                    ints=("step", "slot", "beam"))


def command_table(run: RunData, seen: Seen, mode_of) -> dict[str, np.ndarray]:
    """One row per command applied: the step asked, its length, its clamp bound, and the cost
    (`mode_of(k, slot)`) it was asked under."""
    dim, dt, rows = int(run.header["dim"]), run.dt_s, []
    row_of = {int(k): i for i, k in enumerate(run.step)}
    for k, by_slot in sorted(seen.commands.items()):
        i = row_of.get(k)
        if i is None:
            continue
        for slot, c in sorted(by_slot.items()):
            rows.append((k, k * dt, float(run.t_s[i]), slot, c.seq, *c.step, c.length, c.bound, c.at_clamp,
                         bool(run.applied[i, slot]), c.latency_s, c.compute_s, mode_of(i, slot)))
    names = ["step", "sim_t_s", "wall_t_s", "slot", "seq", *(f"step_{a}" for a in "xyz"[:dim]), "length",
             "clamp_bound", "at_clamp", "applied", "latency_s", "compute_s", "mode"]
    return _columns(names, rows, ints=("step", "slot", "seq"), flags=("at_clamp", "applied"), text=("mode",))


def _columns(names: list[str], rows: list[tuple], ints=(), flags=(), text=()) -> dict[str, np.ndarray]:
    cols = list(zip(*rows)) if rows else [()] * len(names)
    out = {}
    for name, values in zip(names, cols):
        dtype = int if name in ints else bool if name in flags else object if name in text else float
        out[name] = np.array(values, dtype=dtype)
    return out
