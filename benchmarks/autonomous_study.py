"""The corridor study of docs/autonomous.md: every map family x seeds x switching mode, each run
in-process with quietswarm.simulate (bit for bit a --lockstep run), the table written into the
doc between its markers, the rows as JSON, and one drawn map per family.

    nice -n 10 .venv/bin/python -m benchmarks.autonomous_study            # make autonomous-study
    .venv/bin/python -m benchmarks.autonomous_study --seeds 3 --no-figure --doc /tmp/x.md

Wall time depends on the machine; the doc says what it was. Runs are independent, so
``--workers 2`` halves it on two free cores (the default, 1, leaves a core to others).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from benchmarks.common import ROOT
from quietswarm.cluster.executor import add_cluster_arguments, open_executor
from quietswarm.maps.figures import draw_families
from quietswarm.maps.generator import ALL_MODES, FAMILIES, MODES, CORNERS_MODE
from quietswarm.maps.study import (RunMeasure, markdown_table, rows_as_dicts, run_study, size_table, summarize,
                                   summarize_sizes)

BEGIN, END = "<!-- study:begin -->", "<!-- study:end -->"


def write_between_markers(doc: Path, text: str) -> None:
    """Replace what lies between BEGIN and END in ``doc`` (both must be there) with ``text``."""
    body = doc.read_text()
    if BEGIN not in body or END not in body:
        raise SystemExit(f"{doc}: has no {BEGIN} ... {END} markers to write the table between")
    head, rest = body.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    doc.write_text(f"{head}{BEGIN}\n{text}\n{END}{tail}")


def parse_list(p: argparse.ArgumentParser, flag: str, text: str, kind):
    try:
        items = [kind(x) for x in text.split(",") if x.strip()]
    except ValueError:
        p.error(f"{flag}: a comma-separated list, got {text!r}")
    if not items or (kind is int and any(not 2 <= x <= 64 for x in items)):
        p.error(f"{flag}: a non-empty comma-separated list (sizes 2..64), got {text!r}")
    return items


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=20, help="seeds 0..N-1 (default 20)")
    p.add_argument("--sizes", default="5,10,20,40", help="group sizes, comma-separated (default 5,10,20,40)")
    p.add_argument("--modes", default=",".join(MODES),
                   help=f"switching modes, comma-separated (default {','.join(MODES)}; also {CORNERS_MODE})")
    p.add_argument("--merge", type=Path, nargs="*", default=[], metavar="ROWS.json",
                   help="add the rows of earlier runs' --json files to the table")
    p.add_argument("--families", default=",".join(FAMILIES), help="map families, comma-separated (default all)")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--doc", type=Path, default=ROOT / "docs" / "autonomous.md")
    p.add_argument("--json", type=Path, default=ROOT / "docs" / "results" / "autonomous-study.json")
    p.add_argument("--figure", type=Path, default=ROOT / "docs" / "results" / "figures" / "autonomous-maps.png")
    p.add_argument("--no-figure", action="store_true")
    add_cluster_arguments(p)        # the same table from a Dask cluster's workers (docs/cluster.md)
    args = p.parse_args(argv)
    sizes, families = parse_list(p, "--sizes", args.sizes, int), parse_list(p, "--families", args.families, str)
    modes = parse_list(p, "--modes", args.modes, str)
    bad = [f for f in families if f not in FAMILIES] + [m for m in modes if m not in ALL_MODES]
    if bad:
        p.error(f"--families/--modes: unknown {', '.join(bad)} (known: {', '.join(FAMILIES + ALL_MODES)})")
    load0, started = os.getloadavg()[0], time.monotonic()

    def progress(done: int, total: int, row) -> None:
        if done % 24 == 0 or done == total:
            print(f"{done}/{total} runs, {time.monotonic() - started:.0f} s", file=sys.stderr, flush=True)

    with open_executor(args.cluster, args.local_workers, "autonomous study") as executor:
        rows = run_study(families, range(args.seeds), modes, workers=args.workers, progress=progress, sizes=sizes,
                         executor=executor if executor.distributed else None)
    mine = list(rows)
    for f in args.merge:
        rows = rows + [RunMeasure(**r) for r in json.loads(f.read_text())["rows"]]
    wall = time.monotonic() - started
    table = (size_table(summarize_sizes(rows)) + "\n\nAt 10 robots, every measure (docs/autonomous.md, the study):\n\n"
             + markdown_table(summarize(rows)))
    where = (f"{args.workers} worker(s)" if args.cluster is None and args.local_workers is None
             else f"the Dask cluster {args.cluster or f'of {args.local_workers} local workers'}")
    ran = f"{len(mine)} runs ({len(families)} families x sizes {args.sizes} x {args.seeds} seeds x modes {args.modes})"
    merged = f", and {len(rows) - len(mine)} runs from {', '.join(map(str, args.merge))}" if args.merge else ""
    note = (f"\n{ran} in {wall / 60:.1f} min on {where}{merged}; load average {load0:.1f} at "
            f"the start and {os.getloadavg()[0]:.1f} at the end; command: "
            f"`make autonomous-study` (`python -m benchmarks.autonomous_study`).")
    print(table + note)
    args.json.write_text(json.dumps({"rows": rows_as_dicts(rows), "wall_s": wall}, indent=1))
    write_between_markers(args.doc, table + "\n" + note)
    if not args.no_figure:
        print(draw_families(families, 0, args.figure), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
