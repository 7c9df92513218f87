"""docs/cli.md, written from the `swarm` parser itself: every subcommand's --help, so the page
cannot drift from the code (tests/test_cli_reference.py compares them; `make cli-doc` rewrites it).

    python -m quietswarm.cli_reference [--out docs/cli.md]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from quietswarm.cli import build_parser

WIDTH = "100"       # argparse wraps to $COLUMNS: one width, so the page is the same everywhere
OPENING = """# The `swarm` command line: every subcommand and its options

Reference: what each `swarm` subcommand takes, exactly as its `--help` prints it. Generated from
the parser (`make cli-doc`); do not edit by hand. How-tos and the tutorial say when to use which.

| command | what it does |
|---|---|
"""


def _subcommands(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    """(path, help, parser) of every subcommand, depth first, in the order the parser lists them."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            for name, sub in action.choices.items():
                yield (*path, name), helps.get(name, ""), sub
                yield from _subcommands(sub, (*path, name))


def cli_reference() -> str:
    before = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = WIDTH
    try:
        top = build_parser()
        subs = list(_subcommands(top))
        rows = "".join(f"| [`swarm {' '.join(p)}`](#swarm-{'-'.join(p)}) | {h} |\n" for p, h, _ in subs)
        body = [f"## swarm\n\n```text\n{top.format_help().rstrip()}\n```\n"]
        body += [f"## swarm {' '.join(p)}\n\n```text\n{sub.format_help().rstrip()}\n```\n"
                 for p, _, sub in subs]
    finally:
        if before is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = before
    return OPENING + rows + "\n" + "\n".join(body)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m quietswarm.cli_reference")
    p.add_argument("--out", type=Path, default=Path(__file__).resolve().parent.parent / "docs" / "cli.md")
    args = p.parse_args(argv)
    args.out.write_text(cli_reference())
    print(args.out, file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
