"""A recorded run as the arrays a notebook wants: ``quietswarm.load_record(path)``.

    run = quietswarm.load_record("runs/paper_corridor.qsrec")
    run.positions           # (T, n, dim) ground truth, world frame, one row per recorded step
    run.applied             # (T, n) bool: whose command moved it in each step (step 0: nobody)
    run.links[k]            # (m_k, 2) int: the mutual links of step k, i < j
    run.timing["latency"]   # (K, n) s, NaN where no command: see timing_series for every key
    run.joins["slot"]       # one column per field of the join events; likewise leaves, faults

It reads the record once (swarm_contract/record.py) and trusts it no more than the checker does:
a record cut short gives the steps up to its last whole entry and ``truncated`` is set.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quietswarm.analysis.timing_stats import NoTimingError, timing_series
from swarm_contract.record import Record, read_record

JOIN_FIELDS = ("slot", "pid", "host", "zid", "same_clock", "t")
LEAVE_FIELDS = ("slot", "pid", "host", "t", "reason")
FAULT_FIELDS = ("kind", "step", "slot", "channel", "t")


@dataclass(frozen=True)
class RunData:
    path: Path
    header: dict[str, Any]
    step: np.ndarray                    # (T,) int: step numbers, 0, 1, ...
    t_s: np.ndarray                     # (T,) world clock when each step was recorded, s
    positions: np.ndarray               # (T, n, dim)
    applied: np.ndarray                 # (T, n) bool
    links: tuple[np.ndarray, ...]       # T arrays (m_k, 2) int
    timing: dict[str, np.ndarray]       # per timed step k >= 1; {} in a record without timing
    joins: dict[str, np.ndarray]        # columns of JOIN_FIELDS, one row per join event
    leaves: dict[str, np.ndarray]       # columns of LEAVE_FIELDS
    faults: dict[str, np.ndarray]       # columns of FAULT_FIELDS (None where a fault has none)
    summary: dict[str, Any] | None      # None when the world did not end cleanly
    truncated: bool
    record: Record                      # the entries as read, for anything not above

    @property
    def n_robots(self) -> int:
        return int(self.header["n_robots"])

    @property
    def dt_s(self) -> float:
        return float(self.header["dt"])

    @property
    def leader(self) -> int:
        return int(self.header["leader"])

    @property
    def link_counts(self) -> np.ndarray:
        """(T,) int: the paper's Fig. 4."""
        return np.array([len(pairs) for pairs in self.links], dtype=int)


def columns(entries: list[dict], fields: tuple[str, ...]) -> dict[str, np.ndarray]:
    """One array per field (numbers as numbers; anything mixed or missing as objects)."""
    out = {}
    for name in fields:
        values = [e.get(name) for e in entries]
        numeric = values and all(type(v) in (int, float, bool) for v in values)
        out[name] = np.array(values) if numeric else np.array(values, dtype=object)
    return out


def load_record(path: str | Path) -> RunData:
    """Read a record into arrays; raises RecordError (one line naming the file) if unreadable."""
    path = Path(path)
    record = read_record(path)
    try:
        timing = timing_series(record)
    except NoTimingError:
        timing = {}
    steps = record.steps
    return RunData(
        path=path, header=record.header,
        step=np.array([int(s["step"]) for s in steps], dtype=int),
        t_s=np.array([float(s.get("t", np.nan)) for s in steps]),
        positions=record.positions(),
        applied=record.applied().reshape(len(steps), record.n_robots),
        links=tuple(np.array(s["links"], dtype=int).reshape(-1, 2) for s in steps),
        timing=timing,
        joins=columns(record.joins, JOIN_FIELDS),
        leaves=columns(record.events.get("leave", []), LEAVE_FIELDS),
        faults=columns(record.events.get("fault", []), FAULT_FIELDS),
        summary=record.summary, truncated=record.truncated, record=record)
