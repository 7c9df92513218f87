"""`swarm plot RECORD`: snapshots (the paper's Figs. 3, 5) and links over iterations (Fig. 4);
with --animate, the run as a GIF or MP4 (quietswarm/analysis/animate.py)."""

from __future__ import annotations

import argparse
from pathlib import Path

from quietswarm.analysis.plots import DEFAULT_SNAPSHOTS, plot_record


def _steps_list(text: str) -> list[int]:
    try:
        return [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected STEP,STEP,... got {text!r}") from None


def add_plot_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("plot", help="draw a record like the paper's Figs. 3-5 (PNG files)")
    p.add_argument("record", type=Path)
    p.add_argument("--out", type=Path, metavar="DIR", help="where to write (default: the record's folder)")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--snapshots", type=int, default=DEFAULT_SNAPSHOTS, metavar="K",
                       help=f"K evenly spaced snapshots, first and last included (default {DEFAULT_SNAPSHOTS})")
    which.add_argument("--at", type=_steps_list, metavar="STEP,STEP,...",
                       help="snapshots at these steps (the nearest recorded ones)")
    p.add_argument("--no-links", dest="links", action="store_false", help="do not draw links in the snapshots")
    anim = p.add_argument_group("animation (instead of the PNG figures)")
    anim.add_argument("--animate", type=Path, metavar="OUT.gif|OUT.mp4",
                      help="write the run as an animation (MP4 needs ffmpeg)")
    anim.add_argument("--fps", type=int, default=20, help="frames per second (default 20)")
    anim.add_argument("--every", type=int, metavar="K",
                      help="draw every K-th step (default: at most 400 frames)")
    p.set_defaults(run=cmd_plot)
    return p


add = add_plot_parser


def cmd_plot(args) -> int:
    if getattr(args, "animate", None) is not None:
        from quietswarm.analysis.animate import animate_record
        print(animate_record(args.record, args.animate, args.fps, args.every, args.links))
        return 0
    for path in plot_record(args.record, args.out, args.at, args.links, args.snapshots):
        print(path)
    return 0
