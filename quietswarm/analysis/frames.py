"""A recorded run step by step, every per-slot series aligned on the recorded steps: what the
replay page, the animation and the exports draw or write, from one reading.

    frames = run_frames(quietswarm.load_record(path))
    frames.positions[k]       # (n, dim) ground truth of recorded step k
    frames.latency_s[k]       # (n,) scan -> command latency of the commands applied in step k
    frames.modes[k]           # (n,) uint8 index into frames.mode_names (255: no plan)
    frames.applied_share[k]   # applied / held in step k (NaN at step 0)

Step 0 has no timing (nothing was commanded yet): its latencies are NaN and its slots count as
held as at step 1. A record cut short gives the steps up to its last whole entry; a step whose
timing entry was cut off has NaN latencies and is held as its applied flags say. The mode of a
robot is its plan replayed on its true track (swarm_contract/mode_replay.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quietswarm.analysis.formation import plans_from_header
from quietswarm.analysis.run_data import RunData
from swarm_contract.event_words import event_detail
from swarm_contract.mode_replay import cost_names, replay_modes

LEADER_MODE = "leader"      # the leader's plan is replayed too; this names the leader itself


@dataclass(frozen=True)
class Frames:
    run: RunData
    step: np.ndarray            # (T,) recorded step numbers
    t_s: np.ndarray             # (T,) world clock, s
    positions: np.ndarray       # (T, n, dim)
    applied: np.ndarray         # (T, n) bool
    held: np.ndarray            # (T, n) bool: a process held the slot
    latency_s: np.ndarray       # (T, n) NaN where no command applied
    compute_s: np.ndarray       # (T, n) the robot's own time on it, NaN likewise
    modes: np.ndarray           # (T, n) uint8 index into mode_names, 255: no plan
    mode_names: list[str]
    mode_kinds: list[str]       # each mode's cost kind ("spacing", "line", ...; "" unknown)
    link_counts: np.ndarray     # (T,) int
    applied_share: np.ndarray   # (T,) applied / held, NaN at step 0 or with nobody held
    latency_p50_s: np.ndarray   # (T,) over the slots with a command, NaN with none
    latency_p99_s: np.ndarray   # (T,)
    refused: np.ndarray         # (T,) answers refused as stale, counted in the step they came

    @property
    def n(self) -> int:
        return self.positions.shape[1]

    def __len__(self) -> int:
        return len(self.step)


def _aligned(run: RunData, key: str, fill, dtype) -> np.ndarray:
    """(T, n) of a timing series, on the recorded steps (rows without timing: `fill`)."""
    out = np.full((len(run.step), run.n_robots), fill, dtype=dtype)
    series = run.timing.get(key)
    if series is None:
        return out
    row_of = {int(k): i for i, k in enumerate(run.step)}
    for j, k in enumerate(run.timing["step"]):
        i = row_of.get(int(k))
        if i is not None:
            out[i] = series[j]
    return out


def period_figures(link_count: int, applied: np.ndarray, held: np.ndarray,
                   latency_s: np.ndarray) -> dict:
    """One period's strip figures (the replay's and the live view's): links, the applied share
    of the held slots, latency p50 / p99 over the commands applied (None where there is none)."""
    held_n = int(np.count_nonzero(held))
    finite = latency_s[np.isfinite(latency_s)]
    p50, p99 = np.percentile(finite, [50, 99]) if len(finite) else (math.nan, math.nan)
    share = int(np.count_nonzero(applied & held)) / held_n if held_n else math.nan
    nothing = lambda x: None if not math.isfinite(x) else float(x)
    return {"links": int(link_count), "applied_share": nothing(share),
            "latency_p50_s": nothing(p50), "latency_p99_s": nothing(p99)}


def run_frames(run: RunData) -> Frames:
    h = run.header
    T, n = run.applied.shape
    latency = _aligned(run, "latency", np.nan, float)
    compute = _aligned(run, "compute", np.nan, float)
    timed = np.zeros(T, dtype=bool)
    held = _aligned(run, "held", False, bool)
    row_of = {int(k): i for i, k in enumerate(run.step)}
    for k in run.timing.get("step", []):
        if int(k) in row_of:
            timed[row_of[int(k)]] = True
    held[~timed] = run.applied[~timed]          # no timing entry: held as far as applied says
    if T > 1:
        held[0] = held[1]
    elif T == 1:
        held[0] = True
    plans = plans_from_header(h)
    costs = (h.get("scenario") or {}).get("costs") or {}
    names = cost_names(plans, list(costs))
    modes = replay_modes(run.positions, plans, names) if T else np.zeros((0, n), np.uint8)
    kinds = [str((costs.get(c) or {}).get("kind", "")) for c in names]
    figures = [period_figures(len(run.links[i]), run.applied[i], held[i], latency[i])
               for i in range(T)]
    column = lambda key: np.array([np.nan if f[key] is None else f[key] for f in figures])
    share = column("applied_share")
    share[:1] = np.nan                          # step 0: nothing was commanded
    refused = np.zeros(T, dtype=int)
    for entry in run.record.events.get("timing", []):
        at = entry.get("step")
        i = row_of.get(at) if isinstance(at, int) else None
        if i is not None and isinstance(entry.get("refused"), list):
            refused[i] += len(entry["refused"])
    return Frames(run=run, step=run.step, t_s=run.t_s, positions=run.positions,
                  applied=run.applied, held=held, latency_s=latency, compute_s=compute,
                  modes=modes, mode_names=names, mode_kinds=kinds, link_counts=run.link_counts,
                  applied_share=share, latency_p50_s=column("latency_p50_s"),
                  latency_p99_s=column("latency_p99_s"), refused=refused)


def run_events(run: RunData) -> list[dict]:
    """Every event of the run in step order: joins, leaves, faults, refused answers. Each has
    `step` (the recorded step it is drawn at), `t_s` (None where unknown), `type`, `kind`,
    `slot` (None where none) and `detail` (a short text)."""
    out = []
    steps, times = run.step, run.t_s

    def step_at(t) -> int:
        """The first recorded step written at or after world time t (events precede it)."""
        if t is None or not len(steps):
            return int(steps[0]) if len(steps) else 0
        i = int(np.searchsorted(times, float(t), side="left"))
        return int(steps[min(i, len(steps) - 1)])

    for e in run.record.joins:
        out.append({"step": step_at(e.get("t")), "t_s": e.get("t"), "type": "join", "kind": "join",
                    "slot": e.get("slot"), "detail": event_detail({"type": "join", **e})})
    for e in run.record.events.get("leave", []):
        out.append({"step": step_at(e.get("t")), "t_s": e.get("t"), "type": "leave",
                    "kind": "leave", "slot": e.get("slot"), "detail": event_detail(e)})
    for e in run.record.events.get("fault", []):
        at = e.get("step")
        step = at if isinstance(at, int) else step_at(e.get("t"))
        out.append({"step": int(step), "t_s": e.get("t"), "type": "fault",
                    "kind": str(e.get("kind", "fault")), "slot": e.get("slot"), "detail": event_detail(e)})
    for entry in run.record.events.get("timing", []):
        for row in entry.get("refused") or []:
            if isinstance(row, list) and len(row) >= 4:
                late = row[2] if type(row[2]) in (int, float) else math.nan
                out.append({"step": int(entry["step"]), "t_s": None, "type": "refused",
                            "kind": "stale", "slot": row[0],
                            "detail": f"answer to scan {row[1]}, {1e3 * late:.1f} ms late"})
    out.sort(key=lambda e: (e["step"], e["type"]))
    return out
