"""Reading a record while, and after, a deployment runs: waiting for a step, the world's clock
now, and what a window of steps shows of some slots against the others."""

from __future__ import annotations

import time
from pathlib import Path
from collections.abc import Callable

import numpy as np

from quietswarm import load_record
from swarm_contract.record import RecordError, read_record


def world_time(path: Path) -> float:
    """Now on the world's clock (the record's `t`), from the record's header."""
    return time.time() - float(read_record(path).header["t_zero_unix"])


def wait_for_step(path: Path, step: int, timeout_s: float, ended: Callable[[], str | None]) -> float:
    """Wait until the record holds `step`; the world's clock then. `ended` says why the world
    is gone (None while it runs), so a dead world fails at once instead of at the deadline."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            record = read_record(path)
            if record.steps and int(record.steps[-1]["step"]) >= step:
                return time.time() - float(record.header["t_zero_unix"])
        except RecordError:      # not written yet
            pass
        why = ended()
        if why:
            raise RuntimeError(f"{why} before step {step} of {path}")
        time.sleep(0.2)
    raise RuntimeError(f"no step {step} in {path} within {timeout_s:g} s")


def window_measures(path: Path, slots: set[int], t0: float, t1: float) -> dict:
    """What the record shows of `slots` and of every other slot, in steps recorded in [t0, t1]
    (world clock): the share of slot-periods whose command was applied, and how far the bodies
    of `slots` moved in all."""
    run = load_record(path)
    inside = (run.t_s >= t0) & (run.t_s <= t1) & (run.step >= 1)
    mine = np.zeros(run.n_robots, dtype=bool)
    mine[sorted(slots)] = True

    def share(mask: np.ndarray) -> float | None:
        cells = run.applied[inside][:, mask]
        return float(cells.mean()) if cells.size else None
    rows = np.flatnonzero(inside)
    moved = 0.0
    if len(rows) > 1:
        span = run.positions[rows[0]:rows[-1] + 1][:, mine]
        moved = float(np.linalg.norm(np.diff(span, axis=0), axis=-1).sum())
    return {"steps": int(inside.sum()), "share": share(mine), "others_share": share(~mine),
            "moved": moved}


def first_applied_after(path: Path, slots: set[int], t: float) -> dict[int, float | None]:
    """Per slot: world-clock seconds after `t` until its first applied command (None: never)."""
    run = load_record(path)
    out = {}
    for slot in sorted(slots):
        later = np.flatnonzero((run.t_s > t) & run.applied[:, slot])
        out[slot] = float(run.t_s[later[0]] - t) if len(later) else None
    return out


def refused_by_slot(path: Path) -> dict[int, int]:
    """Answers refused as stale, per slot (the timing entries' `refused`)."""
    out: dict[int, int] = {}
    for entry in read_record(path).events.get("timing", []):
        for refusal in entry.get("refused") or []:
            out[int(refusal[0])] = out.get(int(refusal[0]), 0) + 1
    return out
