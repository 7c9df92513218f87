"""The replay's data: a recorded run packed small enough to inline at 1,000 robots x 1,000 steps.

Each array is gzip-compressed and base64'd into the page; the browser inflates it with its own
DecompressionStream (no library, no network). The encodings (docs/seeing.md has the figures):

    pos       uint16 x, y per (step, robot) on the run's bounding box (a quantum of 1/65,535 of
              it: 0.003 units across the paper's 200-unit arena), each the difference from the
              robot's previous step modulo 2^16: small numbers, which gzip packs tightly; all
              the low bytes first, then all the high ones (mostly 0 or 255: 12 % smaller)
    modes     uint8 per (step, robot): index into the cost names (255: no plan)
    latency   uint8 per (step, robot): 0 no command, else 1 + latency in hundredths of dt
              (capped at 2.54 dt): enough to colour by; the strip's figures are exact
    applied   bits per (step, robot); held likewise
    links     per step, the link set as sorted ids i * n + j (i < j): a full set every
              KEYFRAME steps, else what changed since the step before (their symmetric
              difference); each set is its length then the gaps between ids, as LEB128 varints

3-D runs are drawn from above (x, y), as in `swarm plot`.
"""

from __future__ import annotations

import base64
import gzip
import math

import numpy as np

from quietswarm.analysis.frames import Frames
from quietswarm.analysis.plots import _xy      # the x-y plane, as swarm plot draws it

KEYFRAME = 64               # a seek inflates at most 63 link differences
LATENCY_STEPS = 100         # latency quanta per dt


def _blob(data: bytes | np.ndarray) -> str:
    raw = data.tobytes() if isinstance(data, np.ndarray) else data
    return base64.b64encode(gzip.compress(raw, compresslevel=9, mtime=0)).decode("ascii")


def varints(values: np.ndarray) -> bytes:
    """LEB128 unsigned varints of (m,) non-negative integers below 2^35, vectorised."""
    v = np.asarray(values, dtype=np.int64)
    if len(v) and (v.min() < 0 or v.max() >= 1 << 35):
        raise ValueError("varints: values must be in [0, 2^35)")
    size = np.ones(len(v), dtype=np.int64)     # bytes per value: one more per 7 bits past the first
    for b in range(1, 5):
        size += v >= 1 << (7 * b)
    start = np.concatenate([[0], np.cumsum(size)[:-1]]).astype(np.int64)
    out = np.zeros(int(size.sum()), dtype=np.uint8)
    for b in range(5):
        has = size > b
        more = (size[has] > b + 1).astype(np.uint8) << 7
        out[start[has] + b] = ((v[has] >> (7 * b)) & 0x7F).astype(np.uint8) | more
    return out.tobytes()


def bounds(frames: Frames) -> tuple[float, float, float, float]:
    """(x0, y0, x1, y1) holding every position and wall, a diameter of margin (the leader's
    waypoints are drawn, not boxed: scale.toml's lies 1,000 units off)."""
    h = frames.run.header
    parts = [_xy(frames.positions).reshape(-1, 2)]
    walls = np.array(h.get("walls") or [], dtype=float).reshape(-1, 2)
    if len(walls):
        parts.append(walls)
    pts = np.vstack(parts) if any(len(p) for p in parts) else np.zeros((1, 2))
    pad = float(h.get("robot_diameter", 1.5))
    (x0, y0), (x1, y1) = pts.min(axis=0) - pad, pts.max(axis=0) + pad
    return float(x0), float(y0), float(x1), float(y1)



def quantized_positions(frames: Frames, box) -> np.ndarray:
    """(T, n, 2) uint16 on the box, as differences from the previous step modulo 2^16."""
    x0, y0, x1, y1 = box
    scale = np.array([max(x1 - x0, 1e-9), max(y1 - y0, 1e-9)]) / 65535
    q = np.rint((_xy(frames.positions) - [x0, y0]) / scale).clip(0, 65535).astype(np.uint16)
    delta = q.copy()
    delta[1:] = q[1:] - q[:-1]          # uint16 arithmetic wraps: exact modulo 2^16
    return delta


def byte_planes(values: np.ndarray) -> np.ndarray:
    """uint16 values as every low byte, then every high byte."""
    flat = values.ravel()
    return np.concatenate([(flat & 0xFF).astype(np.uint8), (flat >> 8).astype(np.uint8)])


def link_stream(frames: Frames) -> bytes:
    """Each step's link set (a full one every KEYFRAME steps, else the change), as varints."""
    n = frames.n
    parts, previous = [], np.zeros(0, dtype=np.int64)
    for k, pairs in enumerate(frames.run.links):
        ids = np.unique(pairs[:, 0].astype(np.int64) * n + pairs[:, 1]) if len(pairs) else np.zeros(0, np.int64)
        change = ids if k % KEYFRAME == 0 else np.setxor1d(previous, ids, assume_unique=True)
        gaps = np.diff(change, prepend=-1) - 1 if len(change) else change
        parts.append(np.concatenate([[len(change)], gaps]))
        previous = ids
    return varints(np.concatenate(parts)) if parts else b""


def _bits(flags: np.ndarray) -> np.ndarray:
    return np.packbits(flags.astype(bool), axis=-1, bitorder="little")


def _latency_codes(frames: Frames, dt: float) -> np.ndarray:
    lat = frames.latency_s
    codes = np.zeros(lat.shape, dtype=np.uint8)
    ok = np.isfinite(lat)
    codes[ok] = 1 + np.clip(np.rint(lat[ok] / dt * LATENCY_STEPS), 0, 254).astype(np.uint8)
    return codes


def _number(x) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else round(float(x), 6)


def replay_data(frames: Frames, events: list[dict]) -> dict:
    """Everything the page needs, as JSON-ready values (blobs as base64 gzip strings)."""
    run, h = frames.run, frames.run.header
    n, T = frames.n, len(frames)
    dt = float(h.get("dt") or 1.0)
    box = bounds(frames)
    leader = h.get("leader")
    summary = run.summary or {}
    start = _xy(frames.positions[0])                  # (n, 2): the leader's path starts here
    path = np.array(h.get("leader_path") or [], dtype=float)
    scenario = h.get("scenario") or {}
    return {
        "format": "quietswarm-replay", "version": 1,
        "scene": {
            "name": scenario.get("name") or run.path.stem, "description": scenario.get("description", ""),
            "record": run.path.name, "n": n, "dim": int(h.get("dim", 2)),
            "leader": int(leader) if isinstance(leader, int) and 0 <= leader < n else -1,
            "dt_s": dt, "steps_planned": int(h.get("steps", T - 1)), "mode": h.get("mode", ""),
            "seed": h.get("seed"), "robot_diameter": float(h.get("robot_diameter", 1.5)),
            "walls": np.array(h.get("walls") or [], dtype=float).reshape(-1, 4).round(4).tolist(),
            "waypoints": _xy(path).round(4).tolist() if path.ndim == 2 and len(path) else [],
            "leader_start": start[leader].round(4).tolist() if isinstance(leader, int) and 0 <= leader < n else None,
            "costs": frames.mode_names, "kinds": frames.mode_kinds, "box": [round(b, 6) for b in box],
        },
        "record": {"truncated": bool(run.truncated), "summary": summary.get("reason"),
                   "last_step": int(frames.step[-1]) if T else -1,
                   "leader_reached_end_step": summary.get("leader_reached_end_step")},
        "steps": frames.step.tolist(), "t_s": [_number(t) for t in frames.t_s],
        "series": {"links": frames.link_counts.tolist(),
                   "applied_share": [_number(x) for x in frames.applied_share],
                   "latency_p50_ms": [_number(1e3 * x) for x in frames.latency_p50_s],
                   "latency_p99_ms": [_number(1e3 * x) for x in frames.latency_p99_s],
                   "refused": frames.refused.tolist(),
                   "held": frames.held.sum(axis=1).tolist()},
        "events": [{"step": e["step"], "type": e["type"], "kind": e["kind"],
                    "slot": e["slot"] if isinstance(e["slot"], int) else None,
                    "detail": e["detail"]} for e in events],
        "latency_quantum_s": dt / LATENCY_STEPS,
        "blobs": {"pos": _blob(byte_planes(quantized_positions(frames, box))),
                  "modes": _blob(np.ascontiguousarray(frames.modes, dtype=np.uint8)),
                  "latency": _blob(_latency_codes(frames, dt)),
                  "applied": _blob(_bits(frames.applied)), "held": _blob(_bits(frames.held)),
                  "links": _blob(link_stream(frames))},
        "keyframe": KEYFRAME,
    }
