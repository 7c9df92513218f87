"""`swarm run` (a world and its robot processes on this machine) and `swarm world` (the world
alone; robots join from anywhere)."""

from __future__ import annotations

import argparse
import dataclasses
import ipaddress
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from quietswarm.commands.fault_flags import add_fault_args, fault_overrides, refuse_robot_process_faults
from swarm_contract.errors import BadInput
from swarm_contract.keys import DEFAULT_PREFIX, Keys
from swarm_contract.specs import HOST_STALLS
from swarm_runtime.zenoh_session import add_zenoh_args, zenoh_args_from
from world_server.locked_bus import DEFAULT_TENANCIES

if TYPE_CHECKING:
    from swarm_contract.scenario import Scenario

DEFAULT_PORT = 7447


def add(sub) -> None:
    run = sub.add_parser("run", help="world server and its robot processes on this machine")
    _scenario_args(run)
    add_zenoh_args(run, default_mode="router")
    run.set_defaults(run=lambda args: cmd_world(args, spawn_robots=True))

    world = sub.add_parser("world", help="the world server alone; robots join from anywhere")
    _scenario_args(world)
    add_zenoh_args(world, default_mode="router")
    world.set_defaults(run=lambda args: cmd_world(args, spawn_robots=False))


def _scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", type=Path, help="a scenario TOML file (see docs/scenarios.md)")
    p.add_argument("--dt", type=float, help="override run.dt_s: the period, seconds")
    p.add_argument("--steps", type=int, help="override run.steps")
    p.add_argument("--seed", type=int, help="override run.seed")
    p.add_argument("--robots", type=int, help="override robots.count (random placements only)")
    p.add_argument("--record", type=Path, help="record file (default: runs/<scenario>.qsrec)")
    p.add_argument("--record-scans", action="store_true", dest="record_scans",
                   help="also record each robot's scan as sent and its command (docs/record-format.md)")
    p.add_argument("--view", action="store_true",
                   help="open the browser view of this run (a `swarm view` on its endpoint, ended with it)")
    p.add_argument("--lockstep", action="store_true",
                   help="wait for every live robot's answer each period instead of keeping real "
                        "time: fast, deterministic runs")
    p.add_argument("--prefix", default=DEFAULT_PREFIX, help="key prefix of this run")
    p.add_argument("--quiet", "-q", action="store_true", help="no live progress line")
    s = p.add_argument_group("the locked bus (docs/security.md)")
    s.add_argument("--secure", nargs="?", const="", metavar="DIR", type=str,
                   help="TLS, a credential per slot and Zenoh access control, from DIR (swarm "
                        "secure init); `swarm run --secure` alone makes material for the run")
    s.add_argument("--tenancies", type=int, default=DEFAULT_TENANCIES, metavar="N",
                   help=f"how often each slot may be given out on the locked bus (default {DEFAULT_TENANCIES})")
    t = p.add_argument_group("timing studies (override the scenario's [timing] table)")
    t.add_argument("--free-running", action="store_true",
                   help="robots act on their own clocks; the world applies commands on arrival")
    t.add_argument("--drift", type=float, metavar="F", help="robot periods spread by +-F * dt")
    t.add_argument("--phase", type=float, metavar="F", help="robot phase offsets in [0, F * dt)")
    t.add_argument("--jitter", type=float, metavar="F", help="each robot tick off by up to +-F * dt")
    t.add_argument("--answer-window", type=float, metavar="F", dest="answer_window",
                   help="the share of a period owed to the robots after the scans are out; a late "
                        "world stretches the period instead (0: a strict wall clock)")
    t.add_argument("--host-stalls", choices=HOST_STALLS, dest="host_stalls",
                   help="time the host held a CPU: given back to robots still answering (the "
                        "default), only recorded, or not watched")
    add_fault_args(p)


def _timing_overrides(args) -> dict:
    out = {"mode": "free_running"} if args.free_running else {}
    out.update({k: getattr(args, k) for k in ("drift", "phase", "jitter", "answer_window", "host_stalls")
                if getattr(args, k) is not None})
    return out


def load(args) -> Scenario:
    """The scenario file with every override the flags make."""
    from swarm_contract.scenario import ScenarioError, load_scenario  # numpy: not for `swarm robot`
    scenario = load_scenario(args.scenario, dt_s=args.dt, steps=args.steps, seed=args.seed,
                             robots=args.robots, faults=fault_overrides(args),
                             timing=_timing_overrides(args))
    if args.lockstep and scenario.timing.free_running:
        raise ScenarioError("--lockstep: a free-running run has no common clock to step in lock with")
    return scenario


def cmd_world(args, spawn_robots: bool) -> int:
    scenario = load(args)
    if not spawn_robots:
        refuse_robot_process_faults(args, scenario.faults, args.scenario)
    if args.secure == "" and not spawn_robots:
        raise BadInput("--secure needs DIR for a world alone: its robots need DIR/robot.json5 "
                       "(swarm secure init DIR)")
    if args.secure == "":           # swarm run --secure: material for this run, gone with it
        # (by the spawner too, which outlives a world killed outright)
        with tempfile.TemporaryDirectory(prefix="quietswarm-material-", ignore_cleanup_errors=True) as folder:
            from quietswarm.security.material import write_material
            write_material(Path(folder) / "material")
            return _run_world(args, scenario, Path(folder) / "material", spawn_robots, Path(folder))
    return _run_world(args, scenario, Path(args.secure) if args.secure else None, spawn_robots)


def _run_world(args, scenario: Scenario, secure: Path | None, spawn_robots: bool,
               remove_at_end: Path | None = None) -> int:
    from quietswarm.processes.launch import LaunchOptions, run_world
    from quietswarm.processes.ports import free_tcp_port
    zargs = zenoh_args_from(args)
    if not zargs.listen:
        port = free_tcp_port() if spawn_robots else DEFAULT_PORT
        protocol = "tcp" if secure is None else "tls"
        zargs = dataclasses.replace(zargs, listen=(f"{protocol}/127.0.0.1:{port}",))
    if secure is None:
        _say_if_open(zargs.listen)
    record = args.record or Path("runs") / f"{scenario.name}.qsrec"
    options = LaunchOptions(record, zargs, Keys(args.prefix), args.lockstep, args.quiet,
                            secure=secure, tenancies=args.tenancies, remove_at_end=remove_at_end,
                            record_scans=args.record_scans, view=args.view)
    return run_world(scenario, options, fleet_size=scenario.robots.count if spawn_robots else 0)


def _say_if_open(listen: tuple[str, ...]) -> None:
    """A world that listens beyond loopback without the locked bus says so, once."""
    wide = [e for e in listen if not _loopback(e.partition("/")[2].rsplit(":", 1)[0].strip("[]"))]
    if wide:
        print(f"world: listening on {', '.join(wide)} without --secure: anyone who reaches it can "
              "read every scan and steer every robot (docs/security.md)", file=sys.stderr, flush=True)


def _loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"
