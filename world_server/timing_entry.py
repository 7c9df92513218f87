"""What the world writes about each period's timing (docs/record-format.md, `timing`).

The loop measures; this turns its measurements into the record's entry, and says which of a
refused answer's clock readings may be kept. Pure: no clock, no IO.
"""

from __future__ import annotations

import numpy as np

# What the world keeps of each command applied on arrival (free running), per slot.
ARRIVAL_TIMES = ("latency_s", "compute_s", "out_s", "back_s")


def timing_entry(k: int, timing: dict, record_s: float) -> dict:
    """Step k's `timing` entry from the loop's measurements (seconds; per-slot arrays with NaN
    where there is nothing become lists with nil)."""
    nan_to_none = lambda a: [None if np.isnan(x) else float(x) for x in a]
    return {"type": "timing", "step": k, "wait_s": timing["wait_s"], "late_s": timing["late_s"],
            "woke_s": timing["woke_s"], "slip_s": timing.get("slip_s", 0.0),
            "held_s": timing.get("held_s", 0.0), "stall_s": timing.get("stall_s", 0.0),
            "apply_s": timing["apply_s"], "move_s": timing["move_s"], "sense_s": timing["sense_s"],
            "publish_s": timing["publish_s"], "state_s": timing.get("state_s", 0.0),
            "record_s": record_s,
            "latency_s": nan_to_none(timing["latency_s"]),
            # only where some robot shares the world's clock (none do across machines)
            **{key: nan_to_none(timing[key]) for key in ("out_s", "back_s")
               if key in timing and np.isfinite(timing[key]).any()},
            "refused": timing.get("refused", []),
            "compute_s": nan_to_none(timing["compute_s"])}


def refused_row(row: tuple, tenants: dict) -> list:
    """[slot, seq, late_s, compute_s, heard_s, sent_s]: the robot's readings against the close
    only where its clock is the world's, and only while the robot that sent it (by its lease)
    still holds the slot: a slot given on since may be on another clock."""
    slot, lease, seq, late, compute, heard, sent = row
    tenant = tenants.get(slot)
    if tenant is None or tenant.lease != lease or not tenant.same_clock:
        heard = sent = None
    return [slot, seq, late, compute, heard, sent]
