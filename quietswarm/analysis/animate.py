"""`swarm plot RECORD --animate out.gif|out.mp4`: the run as an animation for slides and papers.

The arena as `swarm plot` draws it (walls, the leader's waypoint path dashed and its trail
solid, links thin grey, disks of the true diameter), each follower filled with its formation
mode's colour (its plan replayed on its true track, as in the replay), the leader red; under it
the links per step against the N-1 connected minimum, with the step shown. GIF needs only
matplotlib and Pillow; MP4 needs ffmpeg on PATH, and says so in one line where it is not.

Drawn with matplotlib's object API on the Agg canvas (no pyplot), artists updated in place.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np

from quietswarm.analysis.frames import run_frames
from quietswarm.analysis.plots import FOLLOWER_COLOUR, LEADER_COLOUR, LINK_COLOUR, _xy
from quietswarm.analysis.run_data import load_record
from swarm_contract.errors import BadInput

PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#bcbd22",
           "#17becf", "#7f7f7f", "#393b79", "#637939", "#8c6d31"]     # as the replay's
MAX_FRAMES = 400            # 20 s at 20 fps, unless --every says otherwise
FORMATS = (".gif", ".mp4")


def frame_steps(count: int, every: int | None) -> np.ndarray:
    """Indices of the recorded steps to draw: every `every`-th (default: at most MAX_FRAMES
    frames), the last one always included."""
    every = every or max(1, math.ceil(count / MAX_FRAMES))
    if every < 1:
        raise BadInput(f"--every must be at least 1, got {every}")
    picked = np.arange(0, count, every)
    return picked if picked[-1] == count - 1 else np.append(picked, count - 1)


class _GifSink:
    """Frames quantized to one palette as they come (the background and every mode colour in
    it, so no colour that appears late is lost), written by Pillow at the end."""

    def __init__(self, out: Path, fps: int, background: np.ndarray):
        from PIL import Image
        self.out, self.fps = out, fps
        self.frames: list = []      # PIL images, quantized
        swatches = np.array([[int(c[i:i + 2], 16) for i in (1, 3, 5)] for c in PALETTE + [LEADER_COLOUR]],
                            dtype=np.uint8)
        sample = np.vstack([background[..., :3].reshape(-1, 3), np.repeat(swatches, 400, axis=0)])
        width = background.shape[1]
        sample = sample[: len(sample) // width * width].reshape(-1, width, 3)
        self.palette = Image.fromarray(sample).quantize(colors=256, method=Image.Quantize.MEDIANCUT)

    def add(self, rgba: np.ndarray) -> None:
        from PIL import Image
        self.frames.append(Image.fromarray(rgba[..., :3]).quantize(palette=self.palette,
                                                                   dither=Image.Dither.NONE))

    def close(self) -> None:
        first, *rest = self.frames
        first.save(self.out, save_all=True, append_images=rest, duration=round(1000 / self.fps),
                   loop=0, optimize=False)


class _Mp4Sink:
    """Raw frames piped to ffmpeg (H.264, yuv420p: plays in browsers and slide software)."""

    def __init__(self, out: Path, fps: int, background: np.ndarray):
        import subprocess
        h, w = background.shape[:2]
        self.proc = subprocess.Popen(
            ["ffmpeg", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgba",
             "-s", f"{w}x{h}", "-r", str(fps), "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
             "-c:v", "libx264", "-pix_fmt", "yuv420p", "-movflags", "+faststart", str(out)],
            stdin=subprocess.PIPE, stderr=subprocess.PIPE)
        self.out = out

    def add(self, rgba: np.ndarray) -> None:
        assert self.proc.stdin is not None      # opened with stdin=PIPE
        self.proc.stdin.write(np.ascontiguousarray(rgba).tobytes())

    def close(self) -> None:
        _, err = self.proc.communicate()
        if self.proc.returncode != 0:
            raise BadInput(f"--animate {self.out}: ffmpeg failed: {err.decode(errors='replace').strip()[-300:]}")


def _check_sink(out: Path):
    if out.suffix.lower() == ".gif":
        return _GifSink
    if shutil.which("ffmpeg") is None:
        raise BadInput(f"--animate {out}: MP4 needs ffmpeg, which is not on PATH "
                         "(apt-get install ffmpeg), or write a .gif")
    return _Mp4Sink


def animate_record(record_path: str | Path, out: str | Path, fps: int = 20,
                   every: int | None = None, links: bool = True, dpi: int = 110) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import EllipseCollection, LineCollection
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise BadInput(f"--animate {out}: must end in .gif or .mp4")
    if not 1 <= fps <= 120:
        raise BadInput(f"--fps must be in 1..120, got {fps}")
    sink_type = _check_sink(out)
    run = load_record(record_path)
    if not len(run.step):
        raise BadInput(f"{record_path}: the record has no steps to animate")
    frames = run_frames(run)
    picked = frame_steps(len(frames), every)
    h = run.header
    pos = _xy(frames.positions)                                   # (T, n, 2)
    from quietswarm.analysis.plots import arena_limits
    x0, x1, y0, y1 = arena_limits(run.record, frames.positions)
    aspect = (x1 - x0) / max(y1 - y0, 1e-9)
    width = 7.2
    fig = Figure(figsize=(width, width / aspect * 0.92 + 1.9), dpi=dpi, layout="constrained")
    canvas = FigureCanvasAgg(fig)
    ax, strip = fig.subplots(2, 1, height_ratios=[5, 1.1])
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=7, length=2)
    walls = np.array(h.get("walls") or [], dtype=float).reshape(-1, 2, 2)
    if len(walls):
        ax.add_collection(LineCollection(list(walls), colors="black", linewidths=2.2, zorder=2))
    leader = frames.run.leader if 0 <= frames.run.leader < frames.n else None
    if leader is not None:
        path = np.array(h.get("leader_path") or [], dtype=float).reshape(-1, frames.positions.shape[-1])
        path = np.vstack([pos[0, leader][None], _xy(path)]) if len(path) else pos[0, leader][None]
        ax.plot(path[:, 0], path[:, 1], ls=(0, (4, 3)), lw=0.8, color="0.55", zorder=1)
    trail = Line2D([], [], lw=1.1, color=LEADER_COLOUR, zorder=3, animated=True)
    ax.add_line(trail)
    link_lines = LineCollection([], colors=LINK_COLOUR, linewidths=0.5, zorder=1, animated=True)
    ax.add_collection(link_lines)
    d = float(h.get("robot_diameter", 1.5))
    disks = EllipseCollection(np.full(frames.n, d), np.full(frames.n, d), np.zeros(frames.n),
                              units="xy", offsets=pos[0], offset_transform=ax.transData,
                              edgecolors="black", linewidths=0.4, zorder=4, animated=True)
    ax.add_collection(disks)
    title = ax.text(0.0, 1.015, "", transform=ax.transAxes, fontsize=9, va="bottom", animated=True)
    names = frames.mode_names
    colours = np.array([PALETTE[i % len(PALETTE)] for i in range(len(names))] + ["#aaaaaa"], dtype=object)
    handles = [Line2D([], [], ls="none", marker="o", color=PALETTE[i % len(PALETTE)],
                      markeredgecolor="black", markeredgewidth=0.4, label=f"{name} ({kind})" if kind else name)
               for i, (name, kind) in enumerate(zip(names, frames.mode_kinds))
               if (frames.modes == i).any()]
    if leader is not None:
        handles.append(Line2D([], [], ls="none", marker="o", color=LEADER_COLOUR, label="leader"))
    if (~frames.held).any():
        handles.append(Line2D([], [], ls="none", marker="o", markerfacecolor="white", markeredgecolor="0.5",
                              label="slot vacant (left, crashed)"))
    if handles:
        ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.9)

    strip.plot(frames.step, frames.link_counts, lw=0.8, color=FOLLOWER_COLOUR)
    strip.axhline(frames.n - 1, ls="--", lw=0.8, color="black")
    strip.set_xlim(frames.step[0], max(frames.step[-1], frames.step[0] + 1))
    strip.set_ylim(0, max(int(frames.link_counts.max()), frames.n - 1) * 1.15 + 1)
    strip.set_ylabel("links", fontsize=8)
    strip.tick_params(labelsize=7, length=2)
    cursor = strip.axvline(frames.step[0], color=LEADER_COLOUR, lw=1.0, animated=True)
    name = (h.get("scenario") or {}).get("name") or Path(record_path).stem

    # The still parts drawn once (the layout fixed with them), the moving ones onto a copy of
    # that for every frame: a frame costs its moving artists, not the whole figure.
    fig.set_dpi(dpi)
    canvas.draw()
    fig.set_layout_engine("none")
    background = canvas.copy_from_bbox(fig.bbox)
    out.parent.mkdir(parents=True, exist_ok=True)
    sink = sink_type(out, fps, np.asarray(canvas.buffer_rgba()))
    moving = [(ax, link_lines), (ax, trail), (ax, disks), (ax, title), (strip, cursor)]
    # The animation's pace against the run's: `every` steps a frame at `fps` frames a second,
    # where the run took dt a step.
    speed = len(frames) / max(len(picked), 1) * fps * run.dt_s
    for k in picked:
        modes = frames.modes[k].astype(int)
        fill = colours[np.where(modes == 255, len(names), modes)]
        if leader is not None:
            fill[leader] = LEADER_COLOUR
        vacant = ~frames.held[k]            # no process holds it: hollow, grey (a crashed robot)
        fill[vacant] = "white"
        disks.set_offsets(pos[k])
        disks.set_facecolor(list(fill))
        disks.set_edgecolor(["0.55" if v else "black" for v in vacant])
        if links:
            link_lines.set_segments(pos[k][run.links[k]] if len(run.links[k]) else [])
        if leader is not None:
            trail.set_data(pos[: k + 1, leader, 0], pos[: k + 1, leader, 1])
        cursor.set_xdata([frames.step[k]])
        title.set_text(f"{name}: step {frames.step[k]}, t = {frames.step[k] * run.dt_s:.2f} s, "
                       f"{frames.link_counts[k]} links, played at {speed:.2g}x"
                       + ("  (record cut short)" if run.truncated and k == len(frames) - 1 else ""))
        canvas.restore_region(background)
        for axes, artist in moving:
            axes.draw_artist(artist)
        sink.add(np.asarray(canvas.buffer_rgba()))
    sink.close()
    return out
