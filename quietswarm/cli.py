"""The `swarm` command: run, world, robot, check, and the study tools that read records.

Each subcommand lives in quietswarm/commands/; this module builds one parser from them and
holds the one error policy: bad input (our own BadInput, a connection that failed, a path the user
gave that cannot be used) is a one-line message and exit status 2; anything else is a bug and
shows its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys

from quietswarm.commands import FAMILIES
from swarm_contract.errors import BadInput

EXIT_USAGE = 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="swarm", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for family in FAMILIES:
        importlib.import_module(f"quietswarm.commands.{family}").add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["robot"]:      # a robot process loads no more than it needs (no numpy)
        from robot_agent.cli import exit_process
        from robot_agent.cli import main as robot_main
        exit_process(robot_main(argv[1:]))
    args = build_parser().parse_args(argv)
    # A shell starts a background job (`swarm run ... &` in a script) with SIGINT ignored, and
    # Python then never raises KeyboardInterrupt: a run sent SIGINT went on for ever. Ctrl-C
    # and SIGINT stop every swarm tool, however it was started.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return args.run(args)
    except (BadInput, ConnectionError) as exc:    # ScenarioError, SpecError, RecordError, ... too
        print(f"swarm {args.command}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:      # an output file or folder that cannot be written
        if exc.filename is None:        # not about a path the user gave: a bug to see whole
            raise
        print(f"swarm {args.command}: {exc.filename}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
