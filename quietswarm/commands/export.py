"""`swarm export RECORD --format parquet|csv|mcap|ros2bag|rrd --out DIR`: the run for notebooks,
Foxglove, ROS 2 and Rerun."""

from __future__ import annotations

from pathlib import Path

from quietswarm.analysis.export import FORMATS


def add(sub) -> None:
    p = sub.add_parser("export", help="write a record as tidy tables (Parquet, CSV) or as MCAP for Foxglove")
    p.add_argument("record", type=Path)
    p.add_argument("--format", choices=FORMATS, default="parquet",
                   help="parquet (default) or csv: tables per (step, slot), link, event and step; "
                        "mcap: one file for Foxglove (and its layout); ros2bag: a ROS 2 bag (MCAP storage) of "
                        "the swarm's ROS 2 topics; rrd: a Rerun recording")
    p.add_argument("--out", type=Path, metavar="DIR", help="where to write (default: <record>-export/)")
    p.set_defaults(run=cmd_export)


def cmd_export(args) -> int:
    from quietswarm.analysis.export import export_record
    out = args.out or args.record.with_name(args.record.stem + "-export")
    for path in export_record(args.record, out, args.format):
        print(path)
    return 0
