"""The robot's command line, shared by `python -m robot_agent` and `swarm robot`."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path
from typing import NoReturn

from swarm_contract.errors import BadInput
from swarm_contract.keys import DEFAULT_PREFIX, Keys
from swarm_contract.secure_dir import ROBOT_CONFIG, check_client_ca, credential_of, material_file
from swarm_runtime.zenoh_session import add_zenoh_args, zenoh_args_from

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


def add_robot_args(parser: argparse.ArgumentParser) -> None:
    add_zenoh_args(parser, default_mode="client")
    parser.add_argument("--prefix", default=DEFAULT_PREFIX, help="key prefix of the run to join")
    parser.add_argument("--join-timeout", type=float, default=60.0,
                        help="give up if no world answers within this many seconds")
    parser.add_argument("--secure", metavar="DIR", type=Path,
                        help="the locked bus: DIR/robot.json5 (from `swarm secure init`) is this "
                             "robot's whole Zenoh configuration; --connect overrides its endpoint")
    parser.add_argument("--fleet", action="store_true",
                        help="stay up between runs: once a run ends (or no world answers, or every "
                             "slot is held) wait and join the next world; end only on SIGINT or "
                             "SIGTERM, with status 0 (a replica of a Kubernetes Deployment)")
    parser.add_argument("--parent-pid", type=int, help=argparse.SUPPRESS)


def run_from_args(args: argparse.Namespace) -> int:
    from robot_agent.robot_process import RobotOptions, run_robot
    zargs = zenoh_args_from(args)
    try:
        keys = Keys(args.prefix)
        if args.secure is not None:
            if zargs.config_file:
                raise BadInput("--secure DIR and --config: DIR/robot.json5 is the configuration")
            config = material_file(args.secure, ROBOT_CONFIG)
            check_client_ca(config)
            zargs = dataclasses.replace(zargs, config_file=str(config), credential=credential_of(config))
        elif not zargs.connect and not zargs.listen:
            zargs = dataclasses.replace(zargs, connect=(DEFAULT_ENDPOINT,))
    except BadInput as exc:       # SecureError too: one line naming the file
        print(f"swarm robot: {exc}", file=sys.stderr)
        return 2
    options = RobotOptions(zargs, keys, args.join_timeout, args.parent_pid, locked=args.secure is not None)
    if args.fleet:
        from robot_agent.fleet import run_fleet
        return run_fleet(options)
    return run_robot(options)


def exit_process(code: int) -> NoReturn:
    """End a robot process at once, skipping interpreter finalization: Zenoh's threads keep
    Python thread states (swarm_runtime.zenoh_session.on_network_thread), and a session whose
    close timed out could still call back into an interpreter being torn down."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="swarm robot", description="one robot process")
    add_robot_args(parser)
    return parser.parse_args(argv)


def main(argv: list[str]) -> int:
    return run_from_args(parse_args(argv))
