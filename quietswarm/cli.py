"""The `swarm` command: run, world, robot, check (and the study tools that read records)."""

from __future__ import annotations

import argparse
import errno
import os
import sys
from typing import TYPE_CHECKING
from pathlib import Path

from quietswarm.keys import DEFAULT_PREFIX, Keys
from quietswarm.specs import HOST_STALLS
from quietswarm.fault_flags import add_fault_args, fault_overrides
from robot_agent.main import add_robot_args, run_from_args
from quietswarm.zenoh_config import ZenohArgs, add_zenoh_args, zenoh_args_from

if TYPE_CHECKING:
    from quietswarm.scenario import Scenario

EXIT_USAGE = 2
DEFAULT_PORT = 7447


def _scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", type=Path, help="a scenario TOML file (see docs/scenarios.md)")
    p.add_argument("--dt", type=float, help="override run.dt_s: the period, seconds")
    p.add_argument("--steps", type=int, help="override run.steps")
    p.add_argument("--seed", type=int, help="override run.seed")
    p.add_argument("--robots", type=int, help="override robots.count (random placements only)")
    p.add_argument("--record", type=Path, help="record file (default: runs/<scenario>.qsrec)")
    p.add_argument("--lockstep", action="store_true",
                   help="wait for every live robot's answer each period instead of keeping real "
                        "time: fast, deterministic runs")
    p.add_argument("--prefix", default=DEFAULT_PREFIX, help="key prefix of this run")
    p.add_argument("--quiet", "-q", action="store_true", help="no live progress line")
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="swarm", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="world server and its robot processes on this machine")
    _scenario_args(run)
    add_zenoh_args(run, default_mode="router")

    world = sub.add_parser("world", help="the world server alone; robots join from anywhere")
    _scenario_args(world)
    add_zenoh_args(world, default_mode="router")

    robot = sub.add_parser("robot", help="one robot process (start one per robot)")
    add_robot_args(robot)

    check = sub.add_parser("check", help="check a record against the swarm's invariants")
    check.add_argument("record", type=Path)
    check.add_argument("--require-leader-end", action="store_true",
                       help="also fail if the leader never reached its last waypoint")
    from quietswarm.plots import add_plot_parser
    from quietswarm.timing_report import add_timing_parser
    add_plot_parser(sub)
    add_timing_parser(sub)

    faults = sub.add_parser("faults", help="a campaign of short seeded runs with random faults")
    faults.add_argument("scenario", type=Path)
    faults.add_argument("--runs", type=int, default=20)
    faults.add_argument("--seed", type=int, default=1, help="run i uses seed SEED + i")
    faults.add_argument("--steps", type=int, default=60)
    faults.add_argument("--dt", type=float, default=0.03)
    faults.add_argument("--out", type=Path, help="keep the records in this folder")
    faults.add_argument("--report", type=Path, help="also write the table (markdown) here")
    return parser


def must_be_writable(path: Path) -> None:
    """A file this command will write at its end: refused now if it cannot be, creating nothing."""
    folder = path.parent
    if path.is_dir() or not folder.is_dir() or not os.access(folder, os.W_OK) or (
            path.exists() and not os.access(path, os.W_OK)):
        raise OSError(errno.EACCES, "cannot be written (its folder must exist and be writable)",
                      str(path))


def cmd_faults(args) -> int:
    from quietswarm.campaign import format_table, run_campaign
    if args.report:     # found unwritable now, not after half an hour of runs
        must_be_writable(args.report)
    results = run_campaign(args.scenario, args.runs, args.seed, args.steps, args.dt, args.out)
    table = format_table(results)
    print(table)
    if args.report:
        args.report.write_text(table + "\n")
    return 1 if any(r.failed for r in results) else 0


def _timing_overrides(args) -> dict:
    out = {"mode": "free_running"} if args.free_running else {}
    out.update({k: getattr(args, k) for k in ("drift", "phase", "jitter", "answer_window", "host_stalls")
                if getattr(args, k) is not None})
    return out


def _load(args) -> "Scenario":
    from quietswarm.scenario import ScenarioError, load_scenario   # numpy: not for `swarm robot`
    scenario = load_scenario(args.scenario, dt_s=args.dt, steps=args.steps, seed=args.seed,
                             robots=args.robots, faults=fault_overrides(args),
                             timing=_timing_overrides(args))
    if args.lockstep and scenario.timing.free_running:
        raise ScenarioError("--lockstep: a free-running run has no common clock to step in lock with")
    return scenario


def cmd_world(args, spawn_robots: bool) -> int:
    from quietswarm.launch import LaunchOptions, run_world
    from quietswarm.ports import free_tcp_port
    scenario = _load(args)
    zargs = zenoh_args_from(args)
    if not zargs.listen:
        port = free_tcp_port() if spawn_robots else DEFAULT_PORT
        zargs = ZenohArgs(zargs.mode, zargs.connect, (f"tcp/127.0.0.1:{port}",), zargs.config_file)
    record = args.record or Path("runs") / f"{scenario.name}.qsrec"
    options = LaunchOptions(record, zargs, Keys(args.prefix), args.lockstep, args.quiet)
    return run_world(scenario, options, fleet_size=scenario.robots.count if spawn_robots else 0)


def cmd_check(args) -> int:
    from quietswarm.invariants import check_record, format_report
    from quietswarm.record import read_record
    report = check_record(read_record(args.record), require_leader_end=args.require_leader_end)
    print(format_report(report))
    return 0 if report.ok else 1


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["robot"]:      # a robot process loads no more than it needs (no numpy)
        from robot_agent.main import exit_process, main as robot_main
        exit_process(robot_main(argv[1:]))
    args = build_parser().parse_args(argv)
    try:
        if args.command == "run":
            return cmd_world(args, spawn_robots=True)
        if args.command == "world":
            return cmd_world(args, spawn_robots=False)
        if args.command == "robot":
            return run_from_args(args)
        if args.command == "check":
            return cmd_check(args)
        if args.command == "faults":
            return cmd_faults(args)
        if args.command == "plot":
            from quietswarm.plots import cmd_plot
            return cmd_plot(args)
        if args.command == "timing":
            from quietswarm.timing_report import cmd_timing
            return cmd_timing(args)
    except (ValueError, ConnectionError) as exc:    # ScenarioError, SpecError, RecordError too
        print(f"swarm {args.command}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:      # an output file or folder that cannot be written
        if exc.filename is None:        # not about a path the user gave: a bug to see whole
            raise
        print(f"swarm {args.command}: {exc.filename}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
    return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
