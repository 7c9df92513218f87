"""The one base of every error that means "the input is wrong" (a scenario, a record, a flag, a
message): the CLI prints these in one line and exits 2; anything else is a bug and shows whole."""

from __future__ import annotations


class BadInput(ValueError):
    """Input that a user or a peer got wrong; the message names what and where, in one line."""
