"""What every period does, whichever clock ends it (the loops: loop_realtime.py,
loop_lockstep.py, loop_free_running.py).

    start            scan 0 out, the period clock starts, step 0 recorded
    timing_of        the wait's measurements, the start of a period's timing entry
    apply_answers    the world's clock: the commands that answered the scan of the period now
                     closing move their bodies (stale and missing ones move nobody); then sense
    end              process faults due now, the next scan out, the public state out
                     (world_server/public_state.py), the step recorded
"""

from __future__ import annotations

import os
import signal
import time

import numpy as np

from world_server.clock import PeriodClock
from world_server.ground_truth import Observation
from world_server.memory_policy import freeze_setup_objects
from world_server.timing_entry import refused_row


def start(world) -> PeriodClock:
    """Scan 0 out, then the clock: period 1 is a whole period for the robots."""
    freeze_setup_objects()
    obs = world.core.observe()
    world.publish(0, obs)
    world.clock = clock = PeriodClock(world.scenario.run.dt_s, answer_window=world.answer_window)
    world.host.begin(clock.t0)
    world.publish_state(0, obs, np.zeros(world.n, bool), {})
    world.record_step(0, np.zeros(world.n, bool), obs, {})
    return clock


def timing_of(world, t_wait: float, late_s: float, woke_s: float, held_s: float) -> dict:
    """How the period's wait went: its length, how late the tick was and woke, the hold for
    the host, and the host's stalls since the previous close."""
    return {"wait_s": time.monotonic() - t_wait, "late_s": late_s, "woke_s": woke_s,
            "held_s": held_s, "stall_s": world.host.period(time.monotonic())}


def apply_answers(world, k: int, timing: dict) -> tuple[Observation, np.ndarray]:
    """Period k on the world's clock: apply the answers to scan k - 1, move, sense. Returns
    the new observation and who moved; the phases' times and each slot's latency go into
    `timing`."""
    t0, cpu0 = time.perf_counter(), time.thread_time()
    answers = world.inbox.close_period(next_seq=k)
    refused = world.inbox.take_refused()        # late answers to earlier scans
    n = world.n
    steps = np.zeros_like(world.core.positions)  # (n, dim): no command, no motion
    applied = np.zeros(n, dtype=bool)
    latency = np.full(n, np.nan)                # scan publication -> command arrival, s
    compute = np.full(n, np.nan)                # the robot's own time on it, s
    out = np.full(n, np.nan)                    # same clock only: publication -> robot heard
    back = np.full(n, np.nan)                   # same clock only: robot sent -> arrival
    published_at = world.scans.published_at
    tenants = world.slots.tenants()
    held = list(tenants)                        # ascending
    for slot, (cmd, arrival) in answers.items():
        if slot in tenants:
            steps[slot] = cmd.step
            applied[slot] = True
            latency[slot] = arrival - published_at[slot]
            compute[slot] = cmd.compute_s
            if tenants[slot].same_clock:
                out[slot] = cmd.heard_at - published_at[slot]
                back[slot] = arrival - cmd.sent_at
    counts = world.log.counts
    counts["applied"] += int(applied.sum())
    counts["missing"] += len(held) - int(applied[held].sum())
    counts["vacant"] += n - len(held)
    t1 = time.perf_counter()
    world.core.move(steps)
    t2 = time.perf_counter()
    obs = world.core.observe()
    t3 = time.perf_counter()
    timing.update(apply_s=t1 - t0, move_s=t2 - t1, sense_s=t3 - t2, tick_cpu_s=time.thread_time() - cpu0,
                  latency_s=latency, compute_s=compute, out_s=out, back_s=back,
                  refused=[refused_row(row, tenants) for row in refused])
    return obs, applied


def end(world, k: int, obs: Observation, applied: np.ndarray, timing: dict,
        moves: np.ndarray | None = None) -> None:
    """The rest of period k: faults due at k, scan k out (not after the last step), step k
    recorded. The scans go first: they are what the robots wait for; the public state and the
    record can wait."""
    _faults_due(world, k, obs, applied, timing, moves)
    last = k == world.scenario.run.steps
    timing["publish_s"] = 0.0 if last else world.publish(k, obs)
    timing["publish_cpu_s"] = 0.0 if last else world.scans.cpu_s
    timing["slip_s"] = 0.0 if last else world.clock.scans_out(k)    # 0: no window
    timing["state_s"] = world.publish_state(k, obs, applied, timing)
    world.record_step(k, applied, obs, timing, moves)


def _faults_due(world, k: int, obs: Observation, applied: np.ndarray, timing: dict,
                moves: np.ndarray | None) -> None:
    """Process faults due at step k act before scan k goes out (a robot crashed at k never
    sees scan k); a world killed at k records step k first."""
    for hook in world.step_hooks:
        hook(k)
    if world.faults.kill_world == k:
        world.record_step(k, applied, obs, {**timing, "publish_s": 0.0}, moves)
        world.log.drain()
        world.log.write({"type": "fault", "kind": "kill_world", "step": k, "t": world.now()})
        os.kill(os.getpid(), signal.SIGKILL)
