"""Real time on the world's clock (the default): period k ends at its deadline.

At the deadline the world takes the answers it has. When answers are missing and the host held
a CPU since the scans went out, the period is held open for as long (world_server/host_stalls.py);
the answer window may move the next deadline once the scans are out (world_server/clock.py).
"""

from __future__ import annotations

import time

from world_server import period
from world_server.clock import PeriodClock
from world_server.host_stalls import hold_cap


def run_periods(world, clock: PeriodClock, steps: int) -> None:
    cap_s = hold_cap(world.scenario.run.dt_s)
    for k in range(1, steps + 1):
        t_wait = time.monotonic()
        late_s = clock.wait_for_tick(k)
        woke_s = clock.woke_after(k)
        held_s = world.host.hold(clock.deadline(k), clock.scans_out_at, world.all_answered, cap_s=cap_s)
        clock.hold(held_s)
        timing = period.timing_of(world, t_wait, late_s, woke_s, held_s)
        obs, applied = period.apply_answers(world, k, timing)
        period.end(world, k, obs, applied, timing)
