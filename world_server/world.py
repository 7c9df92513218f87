"""The world server: owner of ground truth, the router of the run, and its clock.

One period, k = 1 .. steps (docs/architecture.md draws it):
    wait for the deadline of period k (real time) or for every live robot's answer (lockstep)
    take the commands that answered scan k-1; stale and missing ones move nobody
    integrate them (capped at dm/2, stopped at contact), sense the new ground truth
    publish scan k to every held slot; if that left the robots less than their answer window
    before deadline k + 1, move the deadline (the world's lateness is not theirs to pay)
    record step k (and its timing)

Zenoh threads only decode and hand on (joins, liveliness, commands); every record write and every
change of positions happens on the loop's thread.
"""

from __future__ import annotations

import os
import queue
import signal
import threading
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from quietswarm.drops import DropCounter
from quietswarm.faults import NO_FAULTS, FaultSpec
from quietswarm.keys import Keys
from quietswarm.formation import formation_measures
from quietswarm.record import RecordWriter, read_record
from quietswarm.scenario import Scenario
from quietswarm.wire import Stop, encode_stop, pack_scan
from quietswarm.zenoh_config import ZenohArgs, on_network_thread, open_session, undeclare_all
from world_server.clock import PeriodClock, real_time_factor
from world_server.heap import freeze_setup_objects
from world_server.host_stalls import HostStalls, hold_cap
from world_server.core import Observation, WorldCore
from world_server.header import record_header
from world_server.inbox import CommandInbox
from world_server.membership import Membership
from world_server.netfaults import NetworkFaults
from world_server.timing_entry import ARRIVAL_TIMES, refused_row, timing_entry


def effective_window(scenario: Scenario, lockstep: bool) -> float:
    """The answer window the world keeps: only where its deadlines decide what is in time (real
    time on the world's clock); a lockstep or free-running run has none."""
    return 0.0 if lockstep or scenario.timing.free_running else scenario.timing.answer_window


@dataclass(frozen=True)
class WorldOptions:
    record_path: Path
    zenoh: ZenohArgs
    keys: Keys = Keys()
    lockstep: bool = False
    faults: FaultSpec = NO_FAULTS


@dataclass
class Progress:
    step: int
    steps: int
    links: int
    applied: int
    live: int


class WorldServer:
    def __init__(self, scenario: Scenario, options: WorldOptions,
                 on_progress: Callable[[Progress], None] | None = None):
        self.scenario = scenario
        self.options = options
        self.keys = options.keys
        self.faults = options.faults
        self.on_progress = on_progress
        self.step_hooks: list[Callable[[int], None]] = []   # process faults, run on the loop
        self.n = scenario.robots.count
        self.core = WorldCore(scenario)
        self.drops = DropCounter("world")
        self.events: queue.SimpleQueue[dict] = queue.SimpleQueue()   # from Zenoh threads
        self.t_start = time.monotonic()
        self.membership = Membership(scenario, self.keys, self.drops, self.events, self.now,
                                     on_leave=lambda _slot: self.inbox.wake())
        self.slots = self.membership.slots
        self.netfaults = (NetworkFaults(self.faults, scenario.run.seed, scenario.run.dt_s,
                                        self.events.put) if self.faults.any_network else None)
        self.free_running = scenario.timing.free_running
        self.answer_window = effective_window(scenario, options.lockstep)
        self._motion_lock = threading.Lock()    # free running: commands move bodies on arrival
        self._moves = np.zeros(self.n, dtype=int)           # free running: moves since last step
        # Free running, per slot, of the last command applied: latency, compute, out, back.
        self._last_arrival = np.full((len(ARRIVAL_TIMES), self.n), np.nan)
        self._scan_times: dict[int, float] = {}             # seq -> monotonic publication time
        self.inbox = CommandInbox(scenario.dim, self.slots.lease_of, self.drops, self.netfaults,
                                  on_arrival=self._apply_on_arrival if self.free_running else None)
        self.counts: Counter[str] = Counter()       # applied, missing, vacant, fault kinds
        self.links_seen: list[int] = []
        self.leader_reached_step: int | None = None
        self.record: RecordWriter | None = None
        self.clock: PeriodClock | None = None
        self.host: HostStalls | None = None         # the watch on the host's stalls, once open
        self.last_step = -1
        self.session = None
        self.publishers: list = []
        self._published_at = np.full(self.n, np.nan)   # monotonic time each slot's scan left
        # Every declared Zenoh entity, undeclared in close(). Dropping a token or a publisher
        # would undeclare it; a subscriber or queryable with a callback lives on until then.
        self._held: list = []

    # ------------------------------------------------------------ wiring
    def open(self) -> None:
        # The session first: `swarm run` chose a free port a moment ago, and starting the stall
        # watchers takes a while, in which something else could take it.
        self.session = open_session(self.options.zenoh)
        # The watch and the header before the record: the file, once it exists, starts with it.
        self.host = HostStalls(self.scenario.timing.host_stalls, watched=not self.options.lockstep,
                               may_give_back=self.answer_window > 0)
        mode = ("free_running" if self.free_running else
                "lockstep" if self.options.lockstep else "realtime")
        header = record_header(self.scenario, self.core.positions, os.getpid(), mode,
                               self.answer_window, self.host.header())
        self.record = RecordWriter(self.options.record_path)
        self.record.write({**header, "faults": self.faults.to_dict()})
        s, k, m = self.session, self.keys, self.membership
        self._held.append(s.liveliness().declare_token(k.world_alive))
        # Presence and joins are handled on Zenoh's receiving thread, in the order they arrive:
        # a robot declares its token before it asks to join, so the join never overtakes the
        # token (on zenoh-python's own callback threads it could, under load, and be refused).
        self._held.append(s.liveliness().declare_subscriber(
            k.robot_alive_all, on_network_thread(m.on_liveliness), history=True))
        self._held.append(s.declare_queryable(k.join, on_network_thread(m.on_join)))
        self._held.append(s.declare_subscriber(
            k.cmd_all, lambda sample: self.inbox.offer(k.slot_of_cmd(str(sample.key_expr)),
                                                       sample.payload.to_bytes())))
        self.publishers = [s.declare_publisher(k.scan(slot)) for slot in range(self.n)]

    def now(self) -> float:
        return time.monotonic() - self.t_start

    def record_event(self, entry: dict) -> None:
        """Queue an entry for the record (any thread); the loop writes it in order."""
        self.events.put(entry)

    # ------------------------------------------------------------ the run
    def wait_for_robots(self, required: int | None = None) -> bool:
        """Wait (with the scenario's deadline) until `required` slots are held and listening.

        Listening is Zenoh's own matching status of the slot's scan publisher: a robot that has
        its slot but whose subscriber has not reached the router yet would miss scan 0.
        """
        required = self.n - self.faults.late_count if required is None else required
        deadline = time.monotonic() + self.scenario.run.join_timeout_s
        while time.monotonic() < deadline:
            self._drain_events()
            held = self.slots.held()
            if len(held) >= required and all(self.publishers[s].matching_status.matching for s in held):
                return True
            time.sleep(0.02)
        self._drain_events()
        return False

    def run(self) -> dict:
        """All periods, then the summary (also written on Ctrl-C and SIGTERM)."""
        steps = self.scenario.run.steps
        reason = "completed"
        try:
            freeze_setup_objects()
            obs = self.core.observe()
            self._publish(0, obs)
            # The clock starts once scan 0 is out: period 1 is a whole period for the robots.
            clock = self.clock = PeriodClock(self.scenario.run.dt_s, answer_window=self.answer_window)
            self.host.begin(clock.t0)
            self._record_step(0, np.zeros(self.n, bool), obs, {})
            for k in range(1, steps + 1):
                t_wait = time.monotonic()
                if self.options.lockstep:
                    self.inbox.wait_for(self.slots.held, self.scenario.run.lockstep_timeout_s)
                    late_s = 0.0
                else:
                    late_s = clock.wait_for_tick(k)
                woke_s = 0.0 if self.options.lockstep else clock.woke_after(k)
                held_s = self.host.hold(clock.deadline(k), clock.scans_out_at, self._all_answered,
                                        cap_s=hold_cap(self.scenario.run.dt_s))
                clock.hold(held_s)
                timing = {"wait_s": time.monotonic() - t_wait, "late_s": late_s, "woke_s": woke_s,
                          "held_s": held_s, "stall_s": self.host.period(time.monotonic())}
                obs, applied, moves = self._tick(k, timing)
                self._before_publish(k, applied, obs, timing, moves)
                # The scans first: they are what the robots wait for; the record can wait.
                timing["publish_s"] = self._publish(k, obs) if k < steps else 0.0
                timing["slip_s"] = clock.scans_out(k) if k < steps else 0.0    # 0: no window
                self._record_step(k, applied, obs, timing, moves)
        except KeyboardInterrupt:
            reason = "interrupted"
        return self.finish(reason)

    def _all_answered(self, timeout_s: float) -> bool:
        return self.inbox.wait_for(self.slots.held, timeout_s)

    def _apply_on_arrival(self, cmd, arrival: float) -> None:
        """Free running: move this one body now, on whatever scan its command was based on."""
        steps = np.zeros_like(self.core.positions)
        steps[cmd.slot] = cmd.step
        with self._motion_lock:
            tenant = self.slots.tenant(cmd.slot)
            if tenant is None:                              # vacated since it was sent
                return
            self.core.move(steps)
            self._moves[cmd.slot] += 1
            published = self._scan_times.get(cmd.seq, np.nan)
            # The robot also held the scan until its own tick: latency = out + that + compute + back.
            shared = tenant.same_clock
            self._last_arrival[:, cmd.slot] = (
                arrival - published, cmd.compute_s,
                cmd.heard_at - published if shared else np.nan,
                arrival - cmd.sent_at if shared else np.nan)
            self.counts["applied"] += 1
            self.counts[f"age:{self.inbox.open_seq - cmd.seq}"] += 1

    def _tick_free(self, k: int, timing: dict) -> tuple[Observation, np.ndarray, np.ndarray]:
        """Free running: a period only snapshots what arrivals have done since the last one."""
        t0 = time.perf_counter()
        self.inbox.close_period(next_seq=k)
        with self._motion_lock:
            moves, self._moves = self._moves, np.zeros(self.n, dtype=int)
            last, self._last_arrival = self._last_arrival, np.full_like(self._last_arrival, np.nan)
            t1 = time.perf_counter()
            obs = self.core.observe()
        t2 = time.perf_counter()
        held = self.slots.held()
        self.counts["missing"] += int(np.sum(moves[held] == 0))
        self.counts["vacant"] += self.n - len(held)
        timing.update(apply_s=t1 - t0, move_s=0.0, sense_s=t2 - t1, **dict(zip(ARRIVAL_TIMES, last)))
        return obs, moves > 0, moves

    def _tick(self, k: int, timing: dict) -> tuple[Observation, np.ndarray, np.ndarray | None]:
        """Period k: apply the answers to scan k - 1, move, sense. Returns the observation,
        who moved, and (free running only) how many times each body moved."""
        if self.free_running:
            return self._tick_free(k, timing)
        t0 = time.perf_counter()
        answers = self.inbox.close_period(next_seq=k)
        refused = self.inbox.take_refused()         # late answers to earlier scans
        steps = np.zeros_like(self.core.positions)  # (n, dim): no command, no motion
        applied = np.zeros(self.n, dtype=bool)
        latency = np.full(self.n, np.nan)           # scan publication -> command arrival, s
        compute = np.full(self.n, np.nan)           # the robot's own time on it, s
        out = np.full(self.n, np.nan)               # same clock only: publication -> robot heard
        back = np.full(self.n, np.nan)              # same clock only: robot sent -> arrival
        tenants = self.slots.tenants()
        held = list(tenants)                        # ascending
        for slot, (cmd, arrival) in answers.items():
            if slot in tenants:
                steps[slot] = cmd.step
                applied[slot] = True
                latency[slot] = arrival - self._published_at[slot]
                compute[slot] = cmd.compute_s
                if tenants[slot].same_clock:
                    out[slot] = cmd.heard_at - self._published_at[slot]
                    back[slot] = arrival - cmd.sent_at
        self.counts["applied"] += int(applied.sum())
        self.counts["missing"] += len(held) - int(applied[held].sum())
        self.counts["vacant"] += self.n - len(held)
        t1 = time.perf_counter()
        self.core.move(steps)
        t2 = time.perf_counter()
        obs = self.core.observe()
        t3 = time.perf_counter()
        timing.update(apply_s=t1 - t0, move_s=t2 - t1, sense_s=t3 - t2,
                      latency_s=latency, compute_s=compute, out_s=out, back_s=back,
                      refused=[refused_row(row, tenants) for row in refused])
        return obs, applied, None

    def _publish(self, seq: int, obs: Observation) -> float:
        """Scan `seq` to every held slot; returns the seconds it took."""
        t = self.now()
        started = time.perf_counter()
        self._scan_times[seq] = time.monotonic()
        self._scan_times.pop(seq - 1000, None)     # free running: ages beyond 1000 periods are moot
        fixes = obs.fixes.tolist()
        held = self.slots.held()
        # Each period starts the round at another slot: putting hundreds of scans takes a few
        # ms, and no robot should always be the last to hear (and so the first to miss).
        start = seq % len(held) if held else 0
        for slot in held[start:] + held[:start]:
            payload = pack_scan(slot, seq, t, obs.scans[slot].tolist(), fixes[slot])
            publisher = self.publishers[slot]
            self._published_at[slot] = time.monotonic()
            if self.netfaults is None:
                publisher.put(payload)
            elif not self.netfaults.deliver("scan", slot, seq, lambda: publisher.put(payload)):
                self.inbox.excuse(slot, seq)
        return time.perf_counter() - started

    def _before_publish(self, k: int, applied: np.ndarray, obs: Observation, timing: dict,
                        moves: np.ndarray | None) -> None:
        """Process faults due at step k act before scan k goes out (a robot crashed at k never
        sees scan k); a world killed at k records step k first."""
        for hook in self.step_hooks:
            hook(k)
        if self.faults.kill_world == k:
            self._record_step(k, applied, obs, {**timing, "publish_s": 0.0}, moves)
            self._drain_events()
            self.record.write({"type": "fault", "kind": "kill_world", "step": k, "t": self.now()})
            os.kill(os.getpid(), signal.SIGKILL)

    def _record_step(self, k: int, applied: np.ndarray, obs: Observation, timing: dict,
                     moves: np.ndarray | None = None) -> None:
        started = time.perf_counter()
        self._drain_events()
        self.links_seen.append(len(obs.pairs))
        if self.leader_reached_step is None and self.core.leader_at_end():
            self.leader_reached_step = k
        self.last_step = k
        entry = {"type": "step", "step": k, "t": self.now(),
                 "positions": self.core.positions.tolist(), "applied": applied.tolist(),
                 "links": obs.pairs.tolist()}
        if moves is not None:
            entry["moves"] = moves.tolist()     # free running: a body may move 0, 1, 2... times
        self.record.write(entry)
        if timing:
            self.record.write(timing_entry(k, timing, time.perf_counter() - started))
        if self.on_progress:
            self.on_progress(Progress(k, self.scenario.run.steps, len(obs.pairs),
                                      int(applied.sum()), len(self.slots.held())))

    def _drain_events(self) -> None:
        while True:
            try:
                event = self.events.get_nowait()
            except queue.Empty:
                return
            if event.get("type") == "fault":
                self.counts["fault:" + event["kind"]] += 1
            self.record.write(event)

    def _summary(self, reason: str) -> dict:
        c = self.counts
        return {"type": "summary", "reason": reason, "steps": self.last_step,
                "commands_applied": c["applied"], "commands_stale": self.inbox.stale,
                "commands_missing": c["missing"], "commands_duplicate": self.inbox.duplicates,
                "slot_periods_vacant": c["vacant"],
                "overruns": self.clock.overruns if self.clock is not None else 0,
                **self._stretch(),
                "links_min": min(self.links_seen, default=None),
                "links_max": max(self.links_seen, default=None),
                "leader_reached_end_step": self.leader_reached_step,
                "faults_injected": {k[6:]: v for k, v in sorted(c.items()) if k.startswith("fault:")},
                "command_age_periods": {int(k[4:]): v for k, v in sorted(c.items()) if k.startswith("age:")},
                "dropped": self.drops.counts(), "duration_s": self.now()}

    def _stretch(self) -> dict:
        """How far the answer window and the holds for the host moved the schedule, and the
        real-time factor that left; the host's stalls in all."""
        slipped = self.clock.slipped_s if self.clock is not None else 0.0
        scheduled = max(self.last_step, 0) * self.scenario.run.dt_s
        return {"slipped_s": slipped, "real_time_factor": real_time_factor(scheduled, slipped),
                "host_held_s": self.clock.held_s if self.clock is not None else 0.0,
                "host_stalled_s": self.host.stalled_s if self.host is not None else 0.0}

    def finish(self, reason: str) -> dict:
        """Tell robots the run is over and close the record with its summary."""
        # The run's events up to now, and none after: robots leaving because of the stop below
        # are the run's end, not an event in it (and a late drain would record some of them).
        self._drain_events()
        if self.session is not None:
            try:
                self.session.put(self.keys.stop, encode_stop(Stop(reason)))
            except Exception:     # a session already broken must not keep the summary out
                pass
        summary = self._summary(reason)
        summary["formation"] = self._formation()
        self.record.write(summary)
        self.record.close()
        return summary

    def _formation(self) -> dict:
        """Formation measures from the record so far (read back: the world keeps no history)."""
        if not any(c.kind == "line" for c in self.scenario.costs.values()):
            return {}
        return formation_measures(read_record(self.options.record_path))

    def close(self) -> None:
        if self.netfaults is not None:
            self.netfaults.close()
        if self.host is not None:
            self.host.close()
        undeclare_all([*self._held, *self.publishers])
        self._held.clear()
        self.publishers = []
        if self.session is not None:
            session, self.session = self.session, None
            session.close()
        if self.record is not None and not self.record.closed:
            self.record.close()
