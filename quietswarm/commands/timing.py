"""`swarm timing RECORD`: where a period's time goes (a table, and two figures)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from swarm_contract.record import RecordError, read_record

EXIT_NO_TIMING = 2


def timing_report(record_path: str | Path, out_dir: str | Path | None = None,
                  figures: bool = True) -> tuple[dict, list[Path]]:
    """Read a record; return its ``timing_stats`` and the figures written (if ``figures``)."""
    from quietswarm.analysis.timing_stats import timing_stats
    record = read_record(record_path)
    stats = timing_stats(record)
    if not figures:
        return stats, []
    from quietswarm.analysis.timing_plots import plot_timing  # matplotlib: only when drawing
    return stats, plot_timing(record, record_path, out_dir)


def add_timing_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("timing", help="where a period's time goes: world phases, latency, "
                                             "robot compute, deadline misses (table and PNG files)")
    p.add_argument("record", type=Path)
    p.add_argument("--out", type=Path, metavar="DIR", help="where to write (default: the record's folder)")
    p.add_argument("--no-figures", dest="figures", action="store_false",
                   help="print the table only")
    p.set_defaults(run=cmd_timing)
    return p


add = add_timing_parser


def cmd_timing(args) -> int:
    from quietswarm.analysis.timing_stats import NoTimingError, format_timing
    try:
        stats, paths = timing_report(args.record, args.out, getattr(args, "figures", True))
    except NoTimingError as exc:
        print(f"swarm timing: {args.record}: {exc}", file=sys.stderr)
        return EXIT_NO_TIMING
    except RecordError as exc:          # its message names the file already
        print(f"swarm timing: {exc}", file=sys.stderr)
        return EXIT_NO_TIMING
    print(format_timing(stats))
    for path in paths:
        print(path)
    return 0
