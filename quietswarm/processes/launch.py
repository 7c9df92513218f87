"""`swarm world` and `swarm run`: a world server alone, or a world with its robots on this host."""

from __future__ import annotations

import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from quietswarm.analysis.formation import summary_formation
from quietswarm.analysis.stall import StallWatch
from quietswarm.processes.process_faults import ProcessFaults
from quietswarm.processes.supervisor import RobotFleet
from swarm_contract.keys import Keys
from swarm_contract.scenario import Scenario
from swarm_runtime.process_title import set_title, world_title
from swarm_runtime.zenoh_session import ZenohArgs
from world_server.memory_policy import keep_freed_memory
from world_server.locked_bus import DEFAULT_TENANCIES
from world_server.world import Progress, WorldOptions, WorldServer

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


@dataclass(frozen=True)
class LaunchOptions:
    record_path: Path
    zenoh: ZenohArgs
    keys: Keys
    lockstep: bool
    quiet: bool = False
    secure: Path | None = None      # the locked bus's material (swarm secure init)
    tenancies: int = DEFAULT_TENANCIES
    remove_at_end: Path | None = None   # a folder of this run's, gone with its last robot
    record_scans: bool = False          # each robot's scan and command in the record
    view: bool = False                  # the browser view of the run (quietswarm/processes/view_process.py)


# Robots this world did not start end on the first of its stop and its own token going. Closed
# at once, the token's end could overtake a stop still on its way, and such a robot would wait
# for a world to come back instead of ending: the world waits up to this long for them to go.
ROBOTS_GO_S = 3.0


class ProgressLine:
    """Live progress on a terminal; silence when piped (only the summary is printed then).
    With a ``stalls`` watch (quietswarm.analysis.stall.StallWatch) it also says, while the
    leader has made no progress for M periods short of its goal, what bounds its step."""

    def __init__(self, enabled: bool, stalls=None):
        self.enabled = enabled
        self.stalls = stalls if enabled else None
        self._last = 0.0
        self._stall = None

    def __call__(self, p: Progress) -> None:
        if self.stalls is not None and p.positions is not None:
            self._stall = self.stalls.feed(p.step, p.positions, p.pairs)
        now = time.monotonic()
        if not self.enabled or (now - self._last < 0.2 and p.step < p.steps):
            return
        self._last = now
        print(f"\r{progress_text(p, self._stall)}\033[K", end="", file=sys.stderr, flush=True)

    def done(self) -> None:
        if self.enabled:
            print(file=sys.stderr)


def progress_text(p: Progress, stall=None) -> str:
    """The live line: the step, links, commands applied; and a stall of the leader's in progress
    (quietswarm.analysis.stall.Stall) with what bounds its step."""
    text = f"step {p.step}/{p.steps}  links {p.links}  applied {p.applied}/{p.live}"
    if stall is not None:
        b = stall.bound
        text += f"  leader stalled {stall.periods} periods: {b.short()}, step <= {b.length:.2g}"
    return text


def _sigterm_as_interrupt(*_args) -> None:
    raise KeyboardInterrupt


def format_summary(summary: dict, record_path: Path) -> str:
    reached = summary.get("leader_reached_end_step")
    lines = [
        f"run {summary['reason']}: {summary['steps']} steps in {summary['duration_s']:.1f} s",
        f"links: min {summary['links_min']}  max {summary['links_max']}",
        f"commands: applied {summary['commands_applied']}  stale {summary['commands_stale']}  "
        f"missing {summary['commands_missing']}  (overruns {summary['overruns']}; "
        f"real-time factor {summary.get('real_time_factor', 1.0):.3f})",
        "leader: reached its last waypoint at step " + str(reached) if reached is not None
        else "leader: did not reach its last waypoint",
    ]
    dropped = summary.get("dropped") or {}
    if dropped:
        lines.append("dropped messages: " + ", ".join(f"{k} {v}" for k, v in sorted(dropped.items())))
    from quietswarm.analysis.invariants import format_formation
    lines += format_formation(summary.get("formation") or {})
    lines.append(f"record: {record_path}")
    return "\n".join(lines)


def run_world(scenario: Scenario, options: LaunchOptions, fleet_size: int = 0) -> int:
    """The world server; with `fleet_size` > 0 it also spawns that many robots on this host."""
    signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    set_title(world_title(scenario.name, options.keys.prefix))
    keep_freed_memory()     # the tick's scratch arrays reuse their pages (world_server/memory_policy.py)
    live = sys.stderr.isatty() and not options.quiet
    progress = ProgressLine(live, StallWatch.of_scenario(scenario) if live else None)
    world = WorldServer(scenario, WorldOptions(options.record_path, options.zenoh, options.keys,
                                               options.lockstep, scenario.faults,
                                               formation=summary_formation, secure=options.secure,
                                               tenancies=options.tenancies,
                                               record_scans=options.record_scans),
                        on_progress=progress)
    fleet = None
    process_faults = None
    summary = None
    view = None
    try:
        world.open()
        if options.view:
            from quietswarm.processes.view_process import RunView
            view = RunView(options.zenoh.listen[0].replace("0.0.0.0", "127.0.0.1"), options.keys.prefix,
                           options.secure)
            view.open_browser()
        if fleet_size:
            fleet = RobotFleet(robot_args(options), world_label(world),
                               remove_at_end=str(options.remove_at_end) if options.remove_at_end else None)
            fleet.start(fleet_size - scenario.faults.late_count)
            process_faults = ProcessFaults(scenario.faults, fleet, world)
            world.step_hooks.append(process_faults)
        else:
            print(f"world: waiting for {scenario.robots.count} robots on "
                  f"{', '.join(options.zenoh.listen)} (key prefix {options.keys.prefix})",
                  file=sys.stderr, flush=True)
        if not world.wait_for_robots():
            held = len(world.slots.held())
            print(f"world: only {held} of {scenario.robots.count - scenario.faults.late_count} robots joined within "
                  f"{scenario.run.join_timeout_s:g} s; not starting", file=sys.stderr)
            summary = world.finish("join_timeout")
            return EXIT_FAILED
        summary = world.run()
        progress.done()
    except KeyboardInterrupt:
        summary = world.finish("interrupted") if world.record and not world.record.closed else summary
    finally:
        try:
            if fleet is not None:
                if process_faults is not None:      # (none if the fleet failed to start)
                    process_faults.release()
                fleet.stop()
            elif summary is not None:
                world.slots.wait_empty(ROBOTS_GO_S)   # a slot is freed when its token goes
        except KeyboardInterrupt:
            if fleet is not None:
                fleet.signal_all(signal.SIGKILL)
        world.close()
        if view is not None:
            view.stop()
    if summary is not None:
        print(format_summary(summary, options.record_path), flush=True)
    return EXIT_OK if summary is not None and summary["reason"] == "completed" else EXIT_FAILED


def world_label(world: WorldServer):
    """Label a child's output by its slot once it has one (remembered after it leaves)."""
    known: dict[int, str] = {}

    def label(pid: int) -> str:
        if pid not in known:
            for slot, tenant in world.slots.tenants().items():
                if tenant.pid == pid:
                    known[pid] = f"slot {slot}"
        return known.get(pid, f"pid {pid}")
    return label


def robot_args(options: LaunchOptions) -> list[str]:
    """The command-line arguments of one robot (`python -m robot_agent ARGS`)."""
    endpoint = options.zenoh.listen[0].replace("0.0.0.0", "127.0.0.1")
    secure = ["--secure", str(options.secure)] if options.secure is not None else []
    return ["--connect", endpoint, "--prefix", options.keys.prefix, *secure]
