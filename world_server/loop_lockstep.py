"""Lockstep (`--lockstep`): period k ends as soon as every live robot has answered scan k - 1
(or after `run.lockstep_timeout_s`). No deadline, no window, no hold: fast, deterministic runs
whose positions repeat bit for bit and equal the in-process reference (quietswarm.simulate).
"""

from __future__ import annotations

import time

from world_server import period
from world_server.clock import PeriodClock


def run_periods(world, clock: PeriodClock, steps: int) -> None:
    timeout_s = world.scenario.run.lockstep_timeout_s
    for k in range(1, steps + 1):
        t_wait = time.monotonic()
        world.inbox.wait_for(world.slots.held, timeout_s)
        timing = period.timing_of(world, t_wait, late_s=0.0, woke_s=0.0, held_s=0.0)
        obs, applied = period.apply_answers(world, k, timing)
        period.end(world, k, obs, applied, timing, moves=None)
