"""`swarm replay RECORD`: one self-contained HTML file that plays the run offline."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from quietswarm.analysis.frames import run_events, run_frames
from quietswarm.analysis.run_data import load_record
from quietswarm.analysis.scan_data import run_seen
from quietswarm.web.page import render
from quietswarm.web.replay_data import replay_data
from swarm_contract.errors import BadInput

SCRIPTS = ["core.js", "app.js", "replay.js"]


@dataclass(frozen=True)
class ReplayFile:
    path: Path
    bytes: int
    robots: int
    steps: int                  # recorded steps (step 0 included)
    truncated: bool

    @property
    def bytes_per_robot_step(self) -> float:
        return self.bytes / max(self.robots * self.steps, 1)


def replay_html(record_path: str | Path) -> tuple[str, ReplayFile]:
    """The page of a record, and what it holds (its path is the record's)."""
    run = load_record(record_path)
    if not len(run.step):
        raise BadInput(f"{record_path}: the record has no steps to replay")
    frames = run_frames(run)
    data = replay_data(frames, run_events(run))
    seen = run_seen(run)
    if seen is not None:        # --record-scans: each robot's scan and answer, on click
        from quietswarm.web.seen_data import seen_data
        data["seen"] = seen_data(frames, seen)
    title = f"{data['scene']['name']}: replay of {Path(record_path).name}"
    html = render(title, SCRIPTS, data)
    return html, ReplayFile(Path(record_path), len(html.encode()), frames.n, len(frames),
                            bool(run.truncated))


def write_replay(record_path: str | Path, out: str | Path | None = None) -> ReplayFile:
    """Write the page (default: the record's name with .html) and say what it holds."""
    record_path = Path(record_path)
    out = Path(out) if out is not None else record_path.with_suffix(".html")
    html, info = replay_html(record_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(html, encoding="utf-8")
    return ReplayFile(out, info.bytes, info.robots, info.steps, info.truncated)
