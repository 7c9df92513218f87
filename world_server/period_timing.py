"""What one period measured and what the run has counted, typed (docs/record-format.md, `timing`
and `summary`).

The period unit (world_server/period.py) fills a `PeriodTiming` phase by phase and turns it into
the record's `timing` entry; `RunCounts` is the run's tally of commands and slot-periods, which the
summary is made of. Pure: no clock, no IO.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from world_server.slots import Tenant

# What the world keeps of each command applied on arrival (free running), per slot.
ARRIVAL_TIMES = ("latency_s", "compute_s", "out_s", "back_s")


def _no_times() -> np.ndarray:
    return np.zeros(0)


@dataclass
class PeriodTiming:
    """One period's measurements, seconds. Per-slot arrays hold NaN where there is nothing."""
    # the wait: its length, how late the tick was and woke, the hold for the host, the host's stalls
    wait_s: float = 0.0
    late_s: float = 0.0
    woke_s: float = 0.0
    held_s: float = 0.0
    stall_s: float = 0.0
    # the close: take the answers, move, sense; the loop thread's own CPU for them (tick modes)
    apply_s: float = 0.0
    move_s: float = 0.0
    sense_s: float = 0.0
    tick_cpu_s: float | None = None
    # the end: the scans out (and their CPU), the answer window's slip, the public state
    publish_s: float = 0.0
    publish_cpu_s: float | None = None
    slip_s: float = 0.0
    state_s: float = 0.0
    # per slot: scan publication -> command arrival, the robot's own compute, and (same clock only)
    # publication -> robot heard, robot sent -> arrival
    latency_s: np.ndarray = field(default_factory=_no_times)
    compute_s: np.ndarray = field(default_factory=_no_times)
    out_s: np.ndarray = field(default_factory=_no_times)
    back_s: np.ndarray = field(default_factory=_no_times)
    refused: list[list] = field(default_factory=list)     # refused_row()s: late answers to older scans

    def entry(self, k: int, record_s: float) -> dict[str, Any]:
        """Step k's `timing` entry (per-slot arrays as lists with nil for NaN)."""
        entry: dict[str, Any] = {
            "type": "timing", "step": k, "wait_s": self.wait_s, "late_s": self.late_s,
            "woke_s": self.woke_s, "slip_s": self.slip_s, "held_s": self.held_s, "stall_s": self.stall_s,
            "apply_s": self.apply_s, "move_s": self.move_s, "sense_s": self.sense_s,
            "publish_s": self.publish_s, "state_s": self.state_s, "record_s": record_s}
        # the loop thread's own CPU (time.thread_time): apply + move + sense, and publish
        for key, value in (("tick_cpu_s", self.tick_cpu_s), ("publish_cpu_s", self.publish_cpu_s)):
            if value is not None:
                entry[key] = value
        entry["latency_s"] = _nan_to_none(self.latency_s)
        # only where some robot shares the world's clock (none do across machines)
        for key, times in (("out_s", self.out_s), ("back_s", self.back_s)):
            if np.isfinite(times).any():
                entry[key] = _nan_to_none(times)
        entry["refused"] = self.refused
        entry["compute_s"] = _nan_to_none(self.compute_s)
        return entry

    def state_times(self, keys: tuple[str, ...]) -> dict[str, float]:
        """The public state's share (swarm_contract.state.TIMING_KEYS)."""
        return {key: getattr(self, key) for key in keys}


def _nan_to_none(times: np.ndarray) -> list[float | None]:
    return [None if np.isnan(x) else float(x) for x in times]


def refused_row(row: tuple, tenants: dict[int, Tenant]) -> list:
    """[slot, seq, late_s, compute_s, heard_s, sent_s]: the robot's readings against the close
    only where its clock is the world's, and only while the robot that sent it (by its lease)
    still holds the slot: a slot given on since may be on another clock."""
    slot, lease, seq, late, compute, heard, sent = row
    tenant = tenants.get(slot)
    if tenant is None or tenant.lease != lease or not tenant.same_clock:
        heard = sent = None
    return [slot, seq, late, compute, heard, sent]


@dataclass
class RunCounts:
    """The run's tally, bumped only by the period's close (world_server/period_modes.py)."""
    applied: int = 0            # commands that moved a body
    missing: int = 0            # held slot-periods with no command applied
    vacant: int = 0             # slot-periods nobody held
    ages: Counter[int] = field(default_factory=Counter)    # free running: periods between scan and command

    def tally(self, applied: int, held: int, n: int) -> None:
        """One period: `applied` of the `held` slots (of `n`) moved."""
        self.applied += applied
        self.missing += held - applied
        self.vacant += n - held
