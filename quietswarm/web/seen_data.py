"""What each robot sensed and asked for, packed for the replay page (a record made with
`--record-scans`; quietswarm/analysis/scan_data.py reads it). Click a robot on the page: its
scan of that step is drawn from where it stood, with each point's cone of bearing and range
error, its sensing range, its beams, and the command it answered the scan with.

    counts   uint16 per (step, robot): points in its scan (65535: no scan that step)
    points   int16 x, y per point, robot frame (= world axes), in (step, robot) order, in quanta
             of `points_quantum` (the farthest coordinate / 32,767: 0.001 units at d_max 30)
    fix      float32 x, y per (step, robot): its noisy own position (NaN: no scan)
    answer   float32 per (step, robot): step x, y asked in answer to that scan, the clamp's
             bound along it, 1 if the step reached it, its latency in s (NaN: no answer)
    beams    float32 per (step, robot, beam): its reading, length (absent: no beams)
"""

from __future__ import annotations

import numpy as np

from quietswarm.analysis.frames import Frames
from quietswarm.analysis.scan_data import Seen
from quietswarm.web.replay_data import _blob

NO_SCAN = 0xFFFF


def seen_data(frames: Frames, seen: Seen) -> dict:
    h = frames.run.header
    T, n = len(frames), frames.n
    row_of = {int(k): i for i, k in enumerate(frames.step)}
    counts = np.full((T, n), NO_SCAN, dtype="<u2")
    fix = np.full((T, n, 2), np.nan, dtype="<f4")
    answer = np.full((T, n, 5), np.nan, dtype="<f4")
    beams = np.full((T, n, seen.beams), np.nan, dtype="<f4") if seen.beams else None
    chunks = []
    for i, k in enumerate(frames.step.tolist()):
        row = seen.scans.get(k, {})
        for slot in range(n):
            s = row.get(slot)
            if s is None:
                continue
            counts[i, slot] = min(len(s.points), NO_SCAN - 1)
            chunks.append(s.points[:NO_SCAN - 1, :2].astype("<f4"))
            fix[i, slot] = s.fix[:2]
            if beams is not None and s.ranges is not None:
                beams[i, slot] = s.ranges
    for k, answers in seen.commands.items():
        at = row_of.get(int(k) - 1)     # the scan it answered was sent at the step before
        for slot, c in answers.items():
            if at is not None and c.seq == int(k) - 1:
                answer[at, slot] = (c.step[0], c.step[1], c.bound, float(c.at_clamp), c.latency_s)
    points = np.concatenate(chunks) if chunks else np.zeros((0, 2), "<f4")
    reach = float(np.abs(points).max()) if len(points) else 1.0
    quantum = max(reach, 1e-9) / 32767
    packed = np.rint(points / quantum).clip(-32767, 32767).astype("<i2")
    out = {"counts": _blob(counts), "points": _blob(packed), "points_quantum": quantum,
           "fix": _blob(fix), "answer": _blob(answer),
           "beam_count": seen.beams, "dmax": float(h.get("dmax", 0.0)),
           "range_error": float(h.get("range_error", 0.0)), "angle_error_deg": float(h.get("angle_error_deg", 0.0))}
    if beams is not None:
        out["beams"] = _blob(beams)
    return out
