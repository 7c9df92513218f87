"""Free running (timing studies): every robot acts on its own clock and the world applies each
command the moment it arrives, whatever scan it was based on (synchrony broken on purpose).
A period only snapshots what the arrivals have done since the last one, senses, and publishes.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from world_server import period
from world_server.clock import PeriodClock
from world_server.ground_truth import Observation
from world_server.timing_entry import ARRIVAL_TIMES


class MotionOnArrival:
    """Moves one body per command as it arrives (on a Zenoh thread), and keeps, per slot, the
    last applied command's latency, compute, way out and way back for the period's entry."""

    def __init__(self, world):
        self.world = world
        self._lock = threading.Lock()
        self._moves = np.zeros(world.n, dtype=int)                        # since the last step
        self._last = np.full((len(ARRIVAL_TIMES), world.n), np.nan)

    def apply(self, cmd, arrival: float) -> None:
        """The inbox's on_arrival: move this one body now."""
        world = self.world
        steps = np.zeros_like(world.core.positions)
        steps[cmd.slot] = cmd.step
        with self._lock:
            tenant = world.slots.tenant(cmd.slot)
            if tenant is None:                              # vacated since it was sent
                return
            world.core.move(steps)
            self._moves[cmd.slot] += 1
            published = world.scans.scan_times.get(cmd.seq, np.nan)
            # The robot also held the scan until its own tick: latency = out + that + compute + back.
            shared = tenant.same_clock
            self._last[:, cmd.slot] = (
                arrival - published, cmd.compute_s,
                cmd.heard_at - published if shared else np.nan,
                arrival - cmd.sent_at if shared else np.nan)
            world.log.counts["applied"] += 1
            world.log.counts[f"age:{world.inbox.open_seq - cmd.seq}"] += 1

    def snapshot(self, k: int, timing: dict) -> tuple[Observation, np.ndarray, np.ndarray]:
        """Close period k: what the arrivals did since the last one, and the new observation."""
        world = self.world
        t0 = time.perf_counter()
        world.inbox.close_period(next_seq=k)
        with self._lock:
            moves, self._moves = self._moves, np.zeros(world.n, dtype=int)
            last, self._last = self._last, np.full_like(self._last, np.nan)
            t1 = time.perf_counter()
            obs = world.core.observe()
        t2 = time.perf_counter()
        held = world.slots.held()
        world.log.counts["missing"] += int(np.sum(moves[held] == 0))
        world.log.counts["vacant"] += world.n - len(held)
        timing.update(apply_s=t1 - t0, move_s=0.0, sense_s=t2 - t1, **dict(zip(ARRIVAL_TIMES, last)))
        return obs, moves > 0, moves


def run_periods(world, clock: PeriodClock, steps: int) -> None:
    motion = world.motion_on_arrival
    for k in range(1, steps + 1):
        t_wait = time.monotonic()
        late_s = clock.wait_for_tick(k)
        timing = period.timing_of(world, t_wait, late_s, clock.woke_after(k), held_s=0.0)
        obs, applied, moves = motion.snapshot(k, timing)
        period.end(world, k, obs, applied, timing, moves)
