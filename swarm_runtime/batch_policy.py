"""A robot's threads as batch work to Linux (SCHED_BATCH): a robot woken by its scan does not
preempt the world while it is still publishing the others' scans, it waits for a free core.

Measured at 1,000 robots at 250 ms: the world's publish p50 49.6 ms instead of 61.5, the
real-time factor 0.925 instead of 0.880 (docs/performance.md). Any process may lower its own
policy, so no privilege is needed; QUIETSWARM_ROBOT_SCHED=other keeps the default policy.
"""

from __future__ import annotations

import os

VARIABLE = "QUIETSWARM_ROBOT_SCHED"


def run_as_batch() -> bool:
    """Put the calling thread, and every thread it starts from now on, in SCHED_BATCH; True if
    done. Call before the first Zenoh session opens: its threads inherit the policy then."""
    if os.environ.get(VARIABLE) == "other" or not hasattr(os, "SCHED_BATCH"):
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
    except OSError:
        return False
    return True
