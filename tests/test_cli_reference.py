"""docs/cli.md is the `swarm` parser's own --help, every subcommand, as of this tree."""

from __future__ import annotations

from quietswarm.cli_reference import cli_reference
from tests.conftest import ROOT


def test_the_cli_page_is_the_parsers_help():
    page = (ROOT / "docs" / "cli.md").read_text()
    assert page == cli_reference(), "docs/cli.md is out of date with the parser: run `make cli-doc`"


def test_every_subcommand_has_its_section():
    page = cli_reference()
    for name in ("run", "world", "robot", "router", "check", "plot", "timing", "faults", "secure",
                 "replay", "view", "export", "maps"):
        assert f"\n## swarm {name}\n" in page
