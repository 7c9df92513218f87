"""`swarm replay RECORD`: the run as one self-contained HTML page (plays offline, no network)."""

from __future__ import annotations

from pathlib import Path


def add(sub) -> None:
    p = sub.add_parser("replay", help="write a record as one self-contained HTML page that plays the run")
    p.add_argument("record", type=Path)
    p.add_argument("--out", type=Path, metavar="FILE.html",
                   help="where to write (default: the record's name with .html)")
    p.set_defaults(run=cmd_replay)


def cmd_replay(args) -> int:
    from quietswarm.web.replay import write_replay
    info = write_replay(args.record, args.out)
    cut = "; the record was cut short: the page says so" if info.truncated else ""
    print(f"{info.path}  ({info.bytes / 1e6:.2f} MB: {info.robots} robots x {info.steps} steps, "
          f"{info.bytes_per_robot_step:.2f} bytes per robot-step{cut})")
    return 0
