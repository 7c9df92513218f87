"""docs/cli.md is the `swarm` parser's own --help, every subcommand, as of this tree."""

from __future__ import annotations

from quietswarm.cli_reference import cli_reference
from tests.helpers import ROOT


def test_the_cli_page_is_the_parsers_help():
    page = (ROOT / "docs" / "cli.md").read_text()
    assert page == cli_reference(), "docs/cli.md is out of date with the parser: run `make cli-doc`"


def test_every_subcommand_has_its_section():
    page = cli_reference()
    for name in ("run", "world", "robot", "router", "check", "plot", "timing", "faults", "secure",
                 "replay", "view", "export", "maps"):
        assert f"\n## swarm {name}\n" in page


def test_every_command_of_the_tutorial_parses():
    """docs/tutorial.md's commands are run by hand; at least each one must still parse."""
    import re
    import shlex

    from quietswarm.cli import build_parser
    text = (ROOT / "docs" / "tutorial.md").read_text()
    blocks = re.findall(r"```sh\n(.*?)```", text, re.S)
    commands = [shlex.split(line, comments=True) for block in blocks for line in block.splitlines()]
    commands = [c for c in commands if c[:1] == ["swarm"]]
    assert len(commands) >= 8, commands
    for command in commands:
        try:
            build_parser().parse_args(command[1:])
        except SystemExit:
            raise AssertionError(f"docs/tutorial.md: `{shlex.join(command)}` no longer parses") from None
