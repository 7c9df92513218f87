"""The robot's command line, shared by `python -m robot_agent` and `swarm robot`."""

from __future__ import annotations

import argparse
import os
import sys
from typing import NoReturn

from swarm_contract.keys import DEFAULT_PREFIX, Keys
from swarm_contract.zenoh_config import ZenohArgs, add_zenoh_args, zenoh_args_from

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


def add_robot_args(parser: argparse.ArgumentParser) -> None:
    add_zenoh_args(parser, default_mode="client")
    parser.add_argument("--prefix", default=DEFAULT_PREFIX, help="key prefix of the run to join")
    parser.add_argument("--join-timeout", type=float, default=60.0,
                        help="give up if no world answers within this many seconds")
    parser.add_argument("--parent-pid", type=int, help=argparse.SUPPRESS)


def run_from_args(args: argparse.Namespace) -> int:
    from robot_agent.agent import RobotOptions, run_robot
    zargs = zenoh_args_from(args)
    if not zargs.connect and not zargs.listen:
        zargs = ZenohArgs(zargs.mode, (DEFAULT_ENDPOINT,), (), zargs.config_file)
    try:
        keys = Keys(args.prefix)
    except ValueError as exc:
        print(f"swarm robot: {exc}")
        return 2
    return run_robot(RobotOptions(zargs, keys, args.join_timeout, args.parent_pid))


def exit_process(code: int) -> NoReturn:
    """End a robot process at once, skipping interpreter finalization: Zenoh's threads keep
    Python thread states (swarm_contract.zenoh_config.on_network_thread), and a session whose
    close timed out could still call back into an interpreter being torn down."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="swarm robot", description="one robot process")
    add_robot_args(parser)
    return run_from_args(parser.parse_args(argv))
