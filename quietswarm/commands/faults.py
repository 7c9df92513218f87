"""`swarm faults SCENARIO`: a seeded campaign of short runs with random mixes of faults."""

from __future__ import annotations

import errno
import os
from pathlib import Path


def add(sub) -> None:
    faults = sub.add_parser("faults", help="a campaign of short seeded runs with random faults")
    faults.add_argument("scenario", type=Path)
    faults.add_argument("--runs", type=int, default=20)
    faults.add_argument("--seed", type=int, default=1, help="run i uses seed SEED + i")
    faults.add_argument("--steps", type=int, default=60)
    faults.add_argument("--dt", type=float, default=0.03)
    faults.add_argument("--out", type=Path, help="keep the records in this folder")
    faults.add_argument("--report", type=Path, help="also write the table (markdown) here")
    faults.add_argument("--secure", action="store_true",
                        help="every run on the locked bus (material made for each run)")
    from quietswarm.cluster.executor import add_cluster_arguments
    add_cluster_arguments(faults)      # --cluster, --local-workers: the runs on a Dask cluster
    faults.set_defaults(run=cmd_faults)


def must_be_writable(path: Path) -> None:
    """A file this command will write at its end: refused now if it cannot be, creating nothing."""
    folder = path.parent
    if path.is_dir() or not folder.is_dir() or not os.access(folder, os.W_OK) or (
            path.exists() and not os.access(path, os.W_OK)):
        raise OSError(errno.EACCES, "cannot be written (its folder must exist and be writable)",
                      str(path))


def cmd_faults(args) -> int:
    from quietswarm.campaign import format_placement, format_table, run_campaign
    from quietswarm.cluster.executor import open_executor
    if args.report:     # found unwritable now, not after half an hour of runs
        must_be_writable(args.report)
    with open_executor(args.cluster, args.local_workers, "swarm faults") as executor:
        results = run_campaign(args.scenario, args.runs, args.seed, args.steps, args.dt, args.out,
                               secure=args.secure, executor=executor)
    table = format_table(results)
    if executor.distributed:    # the same table wherever the runs went; then where they went
        table += "\n\n" + format_placement(results)
    print(table)
    if args.report:
        args.report.write_text(table + "\n")
    return 1 if any(r.failed for r in results) else 0
