"""What every deployment study's command line shares: where records go, Markdown tables, a
quiet machine before each run, and one line per failure with exit status 1."""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.common import load_note


def add_study_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, help="records and logs (default: a temporary folder)")
    p.add_argument("--markdown", action="store_true", help="tables in Markdown")
    p.add_argument("--quiet-wait", type=float, default=60.0, metavar="S",
                   help="before each run, wait up to S seconds for the machine to be quiet")


def start(args: argparse.Namespace, prefix: str) -> Path:
    """The folder for records (made), after saying when, on what load, and where."""
    out = args.out or Path(tempfile.mkdtemp(prefix=prefix))
    out.mkdir(parents=True, exist_ok=True)
    print(f"{time.strftime('%Y-%m-%d %H:%M')}: {load_note()}; records in {out}", file=sys.stderr)
    return out


def finish(wrong: list[str]) -> int:
    for line in wrong:
        print(f"FAILED: {line}", file=sys.stderr)
    return 1 if wrong else 0
