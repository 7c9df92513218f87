"""`swarm robot`: one robot process (start one per robot). The same as `python -m robot_agent`."""

from __future__ import annotations

from robot_agent.cli import add_robot_args, run_from_args


def add(sub) -> None:
    robot = sub.add_parser("robot", help="one robot process (start one per robot)")
    add_robot_args(robot)
    robot.set_defaults(run=run_from_args)
