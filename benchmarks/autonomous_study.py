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
from quietswarm.maps.generator import FAMILIES, MODES
from quietswarm.maps.study import markdown_table, rows_as_dicts, run_study, summarize

BEGIN, END = "<!-- study:begin -->", "<!-- study:end -->"


def write_between_markers(doc: Path, text: str) -> None:
    """Replace what lies between BEGIN and END in ``doc`` (both must be there) with ``text``."""
    body = doc.read_text()
    if BEGIN not in body or END not in body:
        raise SystemExit(f"{doc}: has no {BEGIN} ... {END} markers to write the table between")
    head, rest = body.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    doc.write_text(f"{head}{BEGIN}\n{text}\n{END}{tail}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--doc", type=Path, default=ROOT / "docs" / "autonomous.md")
    p.add_argument("--json", type=Path, default=ROOT / "docs" / "results" / "autonomous-study.json")
    p.add_argument("--figure", type=Path, default=ROOT / "docs" / "results" / "figures" / "autonomous-maps.png")
    p.add_argument("--no-figure", action="store_true")
    add_cluster_arguments(p)        # the same table from a Dask cluster's workers (docs/cluster.md)
    args = p.parse_args(argv)
    load0, started = os.getloadavg()[0], time.monotonic()

    def progress(done: int, total: int, row) -> None:
        if done % 24 == 0 or done == total:
            print(f"{done}/{total} runs, {time.monotonic() - started:.0f} s", file=sys.stderr, flush=True)

    with open_executor(args.cluster, args.local_workers, "autonomous study") as executor:
        rows = run_study(FAMILIES, range(args.seeds), MODES, workers=args.workers, progress=progress,
                         executor=executor if executor.distributed else None)
    wall = time.monotonic() - started
    table = markdown_table(summarize(rows))
    where = (f"{args.workers} worker(s)" if args.cluster is None and args.local_workers is None
             else f"the Dask cluster {args.cluster or f'of {args.local_workers} local workers'}")
    note = (f"\n{len(rows)} runs ({len(FAMILIES)} families x {args.seeds} seeds x {len(MODES)} modes) "
            f"in {wall / 60:.1f} min on {where}, load average {load0:.1f} at the "
            f"start and {os.getloadavg()[0]:.1f} at the end; command: "
            f"`make autonomous-study` (`python -m benchmarks.autonomous_study`).")
    print(table + note)
    args.json.write_text(json.dumps({"rows": rows_as_dicts(rows), "wall_s": wall}, indent=1))
    write_between_markers(args.doc, table + "\n" + note)
    if not args.no_figure:
        print(draw_families(FAMILIES, 0, args.figure), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
