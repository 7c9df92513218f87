"""The world server: owner of ground truth, the router of the run, and its clock.

This module is the session's lifecycle: open (the Zenoh session, the record's header, the
world's token, joins, commands, one scan publisher per slot), wait for robots, run, finish
(the stop, the summary), close. What a period does is world_server/period.py's `Period`, with
one strategy per clock mode in world_server/period_modes.py (docs/architecture.md draws one
period):

    realtime        RealTime        deadlines, the answer window, host holds
    lockstep        Lockstep        every live robot's answer, or a timeout
    free_running    FreeRunning     commands move bodies on arrival

Zenoh threads only decode and hand on (joins, liveliness, commands); every record write and every
change of positions happens on the loop's thread.
"""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Callable

import numpy as np
import zenoh

from swarm_runtime.drop_counter import DropCounter
from swarm_contract.faults import NO_FAULTS, FaultSpec
from swarm_contract.keys import Keys
from swarm_contract.scenario import Scenario
from swarm_contract.wire import Stop, encode_bus_table, encode_stop
from swarm_runtime.zenoh_session import ZenohArgs, open_session, undeclare_all
from swarm_runtime.zenoh_threads import on_network_thread
from world_server.clock import PeriodClock, real_time_factor
from world_server.ground_truth import Observation, WorldCore
from world_server.record_header import record_header
from world_server.host_stalls import HostStalls
from world_server.inbox import CommandInbox
from world_server.locked_bus import DEFAULT_TENANCIES, LockedBus
from world_server.membership import Membership
from world_server.netfaults import NetworkFaults
from world_server.period import Period, PeriodParts, Schedule, clock_mode
from world_server.period_timing import RunCounts
from world_server.robot_cpu import RunCpu
from world_server.run_log import RunLog
from world_server.scan_log import scan_log_of
from world_server.scan_publishers import ScanRound
from world_server.public_state import StateOut

def router_sessions(n: int) -> tuple[tuple[str, str], ...]:
    """Room in the world's router for every robot twice over (on the locked bus a robot's
    newcomer session may still be closing while its tenancy's opens), and for observers."""
    return (("transport/unicast/max_sessions", str(max(1000, 2 * n + 100))),)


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
    # Measures of the formation for the summary, from the record so far (the tools on top pass
    # quietswarm.analysis.formation's; the world keeps no history of its own).
    formation: Callable[[Path], dict] | None = None
    secure: Path | None = None      # the locked bus's material (world_server/locked_bus.py)
    tenancies: int = DEFAULT_TENANCIES      # locked bus: how often each slot may be given out
    record_scans: bool = False      # each robot's scan and command in the record (world_server/scan_log.py)


@dataclass
class Progress:
    step: int
    steps: int
    links: int
    applied: int
    live: int
    positions: np.ndarray | None = None     # (n, dim) ground truth after step (the world's own:
    #                                         read it during the call, never keep it)
    pairs: np.ndarray | None = None         # (m, 2) the step's links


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
        self.mode = ("free_running" if scenario.timing.free_running else
                     "lockstep" if options.lockstep else "realtime")
        self.core = WorldCore(scenario)
        self.drops = DropCounter("world")
        self.t_start = time.monotonic()
        self.log = RunLog(self.now)
        self.scan_log = scan_log_of(scenario, options.record_scans, self.t_start)
        self.bus = (LockedBus(options.secure, self.keys, self.n, options.zenoh.listen, options.tenancies)
                    if options.secure is not None else None)
        self.membership = Membership(scenario, self.keys, self.drops, self.log.events, self.now,
                                     on_leave=lambda _slot: self.inbox.wake(), bus=self.bus)
        self.slots = self.membership.slots
        self.netfaults = (NetworkFaults(self.faults, scenario.run.seed, scenario.run.dt_s,
                                        self.log.events.put) if self.faults.any_network else None)
        self.answer_window = effective_window(scenario, options.lockstep)
        self.inbox = CommandInbox(scenario.dim, self.slots.lease_of, self.drops, self.netfaults,
                                  # no call per command unless the log is on
                                  on_accepted=self.scan_log.accepted if options.record_scans else None)
        self.scans = ScanRound(self.n, self.netfaults, self.inbox.excuse)
        self.state_out = StateOut(scenario, self.keys, self.mode)    # the public state
        self.log.on_event = lambda entry: self.state_out.note_event(entry, self.now())
        self.counts = RunCounts()
        self.cpu = RunCpu()                         # the robots' and the world's, for the summary
        self.host: HostStalls | None = None         # the watch on the host's stalls, once open
        self.period: Period | None = None           # the run's periods, once open
        self.session: zenoh.Session | None = None
        # Every declared Zenoh entity, undeclared in close(). Dropping a token or a publisher
        # would undeclare it; a subscriber or queryable with a callback lives on until then.
        self._held: list = []

    @property
    def events(self):
        """Entries for the record from any thread (the loop writes them in order)."""
        return self.log.events

    @property
    def record(self):
        return self.log.writer

    # ------------------------------------------------------------ wiring
    def open(self) -> None:
        # The session first: `swarm run` chose a free port a moment ago, and starting the stall
        # watchers takes a while, in which something else could take it.
        zenoh = self.options.zenoh
        if not zenoh.config_file:
            # Zenoh's router takes 1,000 sessions by default: the 1,001st robot was refused.
            zenoh = dataclasses.replace(zenoh, settings=zenoh.settings + router_sessions(self.n))
        if self.bus is not None:
            zenoh = dataclasses.replace(zenoh, settings=zenoh.settings + self.bus.router_settings())
        try:
            self.session = session = open_session(zenoh)
        finally:
            if self.bus is not None:
                self.bus.router_open()
        # The watch and the header before the record: the file, once it exists, starts with it.
        self.host = HostStalls(self.scenario.timing.host_stalls, watched=not self.options.lockstep,
                               may_give_back=self.answer_window > 0)
        self.period = self._period(self.host)
        header = record_header(self.scenario, self.core.positions, os.getpid(), self.mode,
                               self.answer_window, self.host.header(), clock_s=self.now())
        bus = {"bus": "open"} if self.bus is None else {"bus": "locked", "tenancies": self.bus.tenancies.per_slot}
        self.log.open(self.options.record_path, {**header, **bus, "faults": self.faults.to_dict(),
                                                  **self.scan_log.header()})
        s, k, m = session, self.keys, self.membership
        self._held.append(s.liveliness().declare_token(k.world_alive))
        # Presence and joins are handled on Zenoh's receiving thread, in the order they arrive:
        # a robot declares its token before it asks to join, so the join never overtakes the
        # token (on zenoh-python's own callback threads it could, under load, and be refused).
        self._held.append(s.liveliness().declare_subscriber(
            k.robot_alive_all, on_network_thread(m.on_liveliness), history=True))
        self._held.append(s.declare_queryable(k.join, on_network_thread(m.on_join)))
        for host_join in () if self.bus is None else self.bus.hosts.users.values():    # --hosts
            self._held.append(s.declare_queryable(host_join, on_network_thread(m.on_join)))
        self._held.append(s.declare_subscriber(
            k.cmd_all if self.bus is None else k.cmd_all_tenancies, m.command_route(self.inbox.offer)))
        self.scans.declare(s, k, self.n, tenancies=self.bus is not None)
        if self.bus is not None:    # robot hosts' routers ask for the run's users (only they may)
            table = encode_bus_table(self.bus.table())
            self._held.append(s.declare_queryable(k.bus_table, lambda q: q.reply(k.bus_table, table)))
        self._held.extend(self.state_out.declare(s))

    def _period(self, host: HostStalls) -> Period:
        run = self.scenario.run
        parts = PeriodParts(self.core, self.inbox, self.scans, self.log, self.slots, host, self.state_out,
                            self.now, self.scan_log)
        mode = clock_mode(self.mode, parts, self.counts, run.dt_s, run.lockstep_timeout_s)
        schedule = Schedule(run.steps, run.dt_s, self.answer_window, self.faults.kill_world)
        return Period(parts, mode, self.counts, schedule, self.step_hooks, self._progress)

    def now(self) -> float:
        return time.monotonic() - self.t_start

    def record_event(self, entry: dict) -> None:
        """Queue an entry for the record (any thread); the loop writes it in order."""
        self.log.events.put(entry)

    # ------------------------------------------------------------ the run
    def wait_for_robots(self, required: int | None = None) -> bool:
        """Wait (with the scenario's deadline) until `required` slots are held and listening.

        Listening is Zenoh's own matching status of the slot's scan publisher: a robot that has
        its slot but whose subscriber has not reached the router yet would miss scan 0.
        """
        required = self.n - self.faults.late_count if required is None else required
        deadline = time.monotonic() + self.scenario.run.join_timeout_s
        while time.monotonic() < deadline:
            self.log.drain()
            tenants = self.slots.tenants()
            if len(tenants) >= required and self.scans.listening(tenants):
                return True
            time.sleep(0.02)
        self.log.drain()
        return False

    def run(self) -> dict:
        """All periods in the clock mode's loop, then the summary (also on Ctrl-C and SIGTERM)."""
        reason = "completed"
        if self.period is None:
            raise RuntimeError("open() the world before it runs")
        self.cpu.begin(self.slots.tenants())
        try:
            self.period.run()
        except KeyboardInterrupt:
            reason = "interrupted"
        return self.finish(reason)

    def publish(self, seq: int, obs: Observation) -> float:
        """Scan `seq` to every held slot, outside the run (tests); returns the seconds it took."""
        return self.scans.publish(seq, obs, self.slots.tenants(), self.now())

    def _progress(self, k: int, applied: np.ndarray, obs: Observation) -> None:
        if self.on_progress:
            self.on_progress(Progress(k, self.scenario.run.steps, len(obs.pairs),
                                      int(applied.sum()), len(self.slots.held()),
                                      self.core.positions, obs.pairs))

    # ------------------------------------------------------------ the end
    def _summary(self, reason: str) -> dict:
        c, log, clock = self.counts, self.log, self._clock()
        return {"type": "summary", "reason": reason, "steps": log.last_step,
                "commands_applied": c.applied, "commands_stale": self.inbox.stale,
                "commands_missing": c.missing, "commands_duplicate": self.inbox.duplicates,
                "slot_periods_vacant": c.vacant,
                "overruns": clock.overruns if clock is not None else 0,
                **self._stretch(),
                "links_min": min(log.links_seen, default=None),
                "links_max": max(log.links_seen, default=None),
                "leader_reached_end_step": log.leader_reached_step,
                "faults_injected": dict(sorted(log.faults.items())),
                "command_age_periods": dict(sorted(c.ages.items())),
                "dropped": self.drops.counts(), "duration_s": self.now()}

    def _stretch(self) -> dict:
        """How far the answer window and the holds for the host moved the schedule, and the
        real-time factor that left; the host's stalls in all."""
        clock = self._clock()
        slipped = clock.slipped_s if clock is not None else 0.0
        scheduled = max(self.log.last_step, 0) * self.scenario.run.dt_s
        return {"slipped_s": slipped, "real_time_factor": real_time_factor(scheduled, slipped),
                "host_held_s": clock.held_s if clock is not None else 0.0,
                "host_stalled_s": self.host.stalled_s if self.host is not None else 0.0}

    def _clock(self) -> PeriodClock | None:
        return self.period.clock if self.period is not None else None

    def finish(self, reason: str) -> dict:
        """Tell robots the run is over and close the record with its summary."""
        # The run's events up to now, and none after: robots leaving because of the stop below
        # are the run's end, not an event in it (and a late drain would record some of them).
        self.log.drain()
        # the robots' CPU before the stop: they end on it
        cpu = self.cpu.end(self.slots.tenants(), self.counts.applied + self.inbox.stale + self.inbox.duplicates)
        if self.session is not None:
            try:
                self.state_out.end(reason)
                self.session.put(self.keys.stop, encode_stop(Stop(reason)))
            except Exception:     # a session already broken must not keep the summary out
                pass
        summary = self._summary(reason)
        summary["cpu"] = cpu
        measure = self.options.formation
        summary["formation"] = measure(self.options.record_path) if measure is not None else {}
        self.log.write(summary)
        self.log.close()
        return summary

    def close(self) -> None:
        if self.netfaults is not None:
            self.netfaults.close()
        if self.host is not None:
            self.host.close()
        self.scans.undeclare()      # newest first, as they were declared
        undeclare_all(self._held)
        self._held.clear()
        if self.session is not None:
            session, self.session = self.session, None
            session.close()
        self.log.close()
        if self.bus is not None:
            self.bus.close()
