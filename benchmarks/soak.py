"""An hour under load: `swarm run scenarios/scale.toml --robots 300 --dt 0.1` for an hour, watched.

    python -m benchmarks.soak                          # 300 robots, Δt = 100 ms, 60 minutes
    python -m benchmarks.soak --minutes 10 --window-min 2   # a shorter soak
    make soak  /  make soak SOAK_MINUTES=10
    python -m benchmarks.soak --robots 100 --minutes 15 --census /tmp/census   # with heap censuses

While the run goes, every --sample-s seconds: the private memory (USS, smaps_rollup) of the world
(the `swarm run` process) and of every robot process (the spawner's children, found by the
run's key prefix). Afterwards, from the record: the share of commands applied in their own
period in every window of --window-min minutes, the world's busy time per period (apply, move,
sense, publish, record) per window, and the record's size per hour. Growth is the last window's
median against the first's after warm-up (--warmup-min). It prints one table and writes two
PNGs (memory over time; applied share and world time per window) to --plots. With --census DIR,
six robots write a heap census (robot_agent/memtrace.py) to DIR at each of --census-min minutes
and, with a full collection, at the end: what their memory holds, not only how much.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import PYTHON, ROOT, load_note, log, print_table, robot_pids, uss_mb, wait_for_quiet
from robot_agent import memtrace


class Census:
    """Asks six robots for a heap census (robot_agent/memtrace.py) at the given minutes, and for
    one with a full collection once the run is within `last_s` of its end."""

    def __init__(self, folder: Path | None, at_min: list[float], end_s: float):
        self.folder, self.at_s, self.end_s = folder, sorted(60 * m for m in at_min), end_s
        self.robots: list[int] = []
        self.collected = False

    def env(self) -> dict:
        return {} if self.folder is None else {memtrace.CENSUS_ENV: str(self.folder)}

    def tick(self, t_s: float, robots: list[int]) -> None:
        if self.folder is None:
            return
        if not self.robots:
            self.robots = sorted(robots)[:: max(1, len(robots) // 6)][:6]
        due = [t for t in self.at_s if t <= t_s]
        self.at_s = self.at_s[len(due):]
        if t_s >= self.end_s and not self.collected:
            self.collected = True
            self._signal(signal.SIGUSR1)
        elif due:
            self._signal(signal.SIGUSR2)

    def _signal(self, signum: int) -> None:
        for pid in self.robots:
            try:
                os.kill(pid, signum)
            except ProcessLookupError:
                pass


def watch(n: int, dt_s: float, minutes: float, sample_s: float, record: Path,
          census: Census | None = None) -> dict:
    """Run the soak, sampling memory; returns the samples and the run's record path."""
    census = census or Census(None, [], 0.0)
    steps = int(round(minutes * 60 / dt_s))
    prefix = f"soak{os.getpid()}"
    run = subprocess.Popen([PYTHON, "-m", "quietswarm.cli", "run", "scenarios/scale.toml",
                            "--robots", str(n), "--dt", str(dt_s), "--steps", str(steps),
                            "--prefix", prefix, "--record", str(record), "--quiet"],
                           cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                           env={**os.environ, **census.env()})
    samples: list[dict] = []
    t0 = time.monotonic()
    try:
        while run.poll() is None:
            time.sleep(sample_s)
            # The robots, not the spawner that forked them (a child of the world's process): a
            # census signal would end it, and its memory is not a robot's.
            robots = robot_pids(prefix, run.pid)
            if samples and len(robots) < samples[0]["robots"]:
                continue        # the run is ending: robots leave, the world writes its summary
            census.tick(time.monotonic() - t0, robots)
            robot_uss = uss_mb(robots)
            world = uss_mb([run.pid])
            if not world:
                break
            samples.append({"t_s": time.monotonic() - t0, "world_mb": world[0],
                            "robots": len(robot_uss),
                            "robot_p50_mb": float(np.median(robot_uss)) if robot_uss else np.nan,
                            "robot_max_mb": float(np.max(robot_uss)) if robot_uss else np.nan,
                            "robots_sum_mb": float(np.sum(robot_uss)),
                            "load1": os.getloadavg()[0]})     # the machine is shared: say so
            log(f"soak: {samples[-1]['t_s'] / 60:.1f} min, world {world[0]:.1f} MB, "
                f"{len(robot_uss)} robots, median {samples[-1]['robot_p50_mb']:.2f} MB")
        _, err = run.communicate(timeout=300)
    finally:
        if run.poll() is None:
            run.kill()
    if run.returncode != 0:
        raise RuntimeError(f"swarm run failed with exit {run.returncode}: {err.strip()[-500:]}")
    return {"samples": samples, "steps": steps}


def windows(record: Path, dt_s: float, window_min: float) -> list[dict]:
    """Per window of the run (by step): applied share and world busy time per period. Streams
    the record (an hour at 300 robots is a GB: read whole, its lists would not fit)."""
    import msgpack
    per = max(1, int(round(window_min * 60 / dt_s)))
    acc: dict[int, dict] = {}
    with open(record, "rb") as f:
        for entry in msgpack.Unpacker(f, raw=False, strict_map_key=False):
            if not isinstance(entry, dict) or entry.get("step", 0) < 1:
                continue
            w = acc.setdefault((entry["step"] - 1) // per, {"got": 0, "held": 0, "busy": [], "steps": set()})
            if entry.get("type") == "step":
                w["got"] += sum(entry["applied"])
                w["held"] += len(entry["applied"])
                w["steps"].add(entry["step"])
            elif entry.get("type") == "timing":
                w["busy"].append(sum(entry[k] for k in ("apply_s", "move_s", "sense_s", "publish_s", "record_s")))
    out = []
    for i in sorted(acc):
        w = acc[i]
        if not w["steps"]:
            continue
        b = w["busy"]
        out.append({"from_min": i * per * dt_s / 60, "to_min": max(w["steps"]) * dt_s / 60,
                    "periods": len(w["steps"]), "applied": w["got"] / w["held"] if w["held"] else np.nan,
                    "busy_p50_ms": 1e3 * float(np.median(b)) if b else np.nan,
                    "busy_p99_ms": 1e3 * float(np.percentile(b, 99)) if b else np.nan})
    return out


def growth(samples: list[dict], key: str, warmup_s: float, span_s: float) -> float:
    """Median of the last `span_s` against the median of the first `span_s` after warm-up."""
    t = np.array([s["t_s"] for s in samples])
    v = np.array([s[key] for s in samples])
    first = v[(t >= warmup_s) & (t < warmup_s + span_s)]
    last = v[t >= t.max() - span_s]
    if first.size == 0 or last.size == 0:
        return np.nan
    return float(np.median(last) / np.median(first) - 1)


def _panel(ax, x, lines: list[tuple[list, str, str]], ylabel: str, xlabel: str, title: str = "") -> None:
    """One panel: each (values, label, style) against x, from 0 up, legend bottom right."""
    for values, label, style in lines:
        if np.isfinite(np.asarray(values, dtype=float)).any():    # a series not sampled: left out
            ax.plot(x, values, style, label=label)
    ax.set_ylabel(ylabel)
    ax.set_xlabel(xlabel)
    if title:
        ax.set_title(title)
    ax.set_ylim(bottom=0)
    ax.legend(loc="lower right")


def _save(fig, path: Path, title: str, plt) -> Path:
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot(samples: list[dict], wins: list[dict], out: Path, title: str) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    out.mkdir(parents=True, exist_ok=True)
    t = np.array([s["t_s"] for s in samples]) / 60
    col = lambda key: [s[key] for s in samples]
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.8))
    _panel(ax[0], t, [(col("world_mb"), "world (swarm run)", "-")], "USS MB", "minutes", "world")
    _panel(ax[1], t, [(col("robot_p50_mb"), "median robot", "-"), (col("robot_max_mb"), "largest robot", "-")],
           "USS MB", "minutes", "each robot process")
    mem = _save(fig, out / "soak-memory.png", f"{title}: private memory (USS)", plt)
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.8))
    mid = [(w["from_min"] + w["to_min"]) / 2 for w in wins]
    shares = [100 * w["applied"] for w in wins]
    _panel(ax[0], mid, [(shares, "applied", "o-")], "% applied in own period", "minutes (window midpoint)")
    ax[0].axhline(99.9, color="grey", ls="--", lw=1, label="target 99.9 %")
    ax[0].set_ylim(min([99.0, *shares]) - 1.0, 100.05)
    ax[0].legend(loc="lower right")
    _panel(ax[1], mid, [([w["busy_p50_ms"] for w in wins], "p50", "o-"),
                        ([w["busy_p99_ms"] for w in wins], "p99", "o-")],
           "world busy per period, ms", "minutes (window midpoint)")
    share = _save(fig, out / "soak-applied.png", f"{title}: per window", plt)
    return [mem, share]


WINDOW_COLUMNS = [("from_min", "from min", ".1f"), ("to_min", "to min", ".1f"), ("periods", "periods", "d"),
                  ("applied_pct", "applied in own period %", ".3f"), ("busy_p50_ms", "world busy p50 ms", ".2f"),
                  ("busy_p99_ms", "p99 ms", ".2f"), ("load1", "load average (1 min), median", ".1f")]
SUMMARY_COLUMNS = [("what", "what", ""), ("figure", "figure", ""), ("target", "target", "")]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.soak", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robots", type=int, default=300)
    p.add_argument("--dt", type=float, default=0.1)
    p.add_argument("--minutes", type=float, default=60.0)
    p.add_argument("--window-min", type=float, default=5.0, help="applied share per window of this many minutes")
    p.add_argument("--warmup-min", type=float, default=2.0, help="memory growth counted from here")
    p.add_argument("--sample-s", type=float, default=20.0, help="memory sampled this often")
    p.add_argument("--plots", type=Path, default=ROOT / "docs" / "results", help="folder for soak-*.png")
    p.add_argument("--record", type=Path, help="keep the record here (default: a temporary one)")
    p.add_argument("--wait-quiet", type=float, default=0.0, metavar="S",
                   help="first wait up to S seconds for the machine to be idle")
    p.add_argument("--census", type=Path, metavar="DIR",
                   help="six robots write heap censuses to DIR/robot-PID.txt (robot_agent/memtrace.py)")
    p.add_argument("--census-min", type=float, nargs="+", default=[1, 4, 8, 12, 20, 30, 45],
                   help="minutes of the censuses (a last one, with a full collection, near the end)")
    p.add_argument("--markdown", action="store_true")
    a = p.parse_args(argv)
    if a.census:
        a.census.mkdir(parents=True, exist_ok=True)
    if a.wait_quiet > 0:
        wait_for_quiet(a.wait_quiet)
    before = load_note()
    started = time.strftime("%Y-%m-%d %H:%M")
    with tempfile.TemporaryDirectory(prefix="soak-") as tmp:
        record = a.record or Path(tmp) / "soak.qsrec"
        census = Census(a.census, [m for m in a.census_min if m < a.minutes],
                        a.minutes * 60 - 2 * a.sample_s)
        watched = watch(a.robots, a.dt, a.minutes, a.sample_s, record, census)
        size = record.stat().st_size
        wins = windows(record, a.dt, a.window_min)
    after = load_note()
    samples = watched["samples"]
    hours = watched["steps"] * a.dt / 3600
    span = max(a.sample_s * 3, a.window_min * 60)
    warm = a.warmup_min * 60
    world_growth = growth(samples, "world_mb", warm, span)
    robot_growth = growth(samples, "robot_p50_mb", warm, span)
    worst = min(wins, key=lambda w: w["applied"]) if wins else None
    b_first, b_last = (wins[0]["busy_p50_ms"], wins[-1]["busy_p50_ms"]) if wins else (np.nan, np.nan)
    title = f"soak: {a.robots} robots, Δt = {a.dt * 1e3:.0f} ms, {a.minutes:g} min ({started})"
    pngs = plot(samples, wins, a.plots, title)
    for w in wins:
        w["applied_pct"] = 100 * w["applied"]
        loads = [s["load1"] for s in samples if w["from_min"] * 60 <= s["t_s"] < w["to_min"] * 60]
        w["load1"] = float(np.median(loads)) if loads else None
    summary = [
        {"what": "world USS, first sample after warm-up -> last", "target": "growth < 5 %",
         "figure": f"{_at(samples, 'world_mb', warm):.1f} -> {samples[-1]['world_mb']:.1f} MB "
                   f"(median growth {100 * world_growth:+.1f} %)" if samples else "-"},
        {"what": "robot USS (median robot), after warm-up -> last", "target": "growth < 5 %",
         "figure": f"{_at(samples, 'robot_p50_mb', warm):.2f} -> {samples[-1]['robot_p50_mb']:.2f} MB "
                   f"(median growth {100 * robot_growth:+.1f} %)" if samples else "-"},
        {"what": f"applied in own period, worst {a.window_min:g}-minute window", "target": ">= 99.9 %",
         "figure": f"{100 * worst['applied']:.3f} % (minutes {worst['from_min']:.1f}-{worst['to_min']:.1f})"
         if worst else "-"},
        {"what": "world busy per period, p50 first window -> last", "target": "no growth",
         "figure": f"{b_first:.2f} -> {b_last:.2f} ms ({100 * (b_last / b_first - 1):+.1f} %)"},
        {"what": "record size per hour", "target": "-",
         "figure": f"{size / hours / 1e9:.2f} GB ({size / (watched['steps'] * a.robots):.0f} B per robot-period)"},
    ]
    print_table(title, summary, SUMMARY_COLUMNS, a.markdown,
                notes=[f"before: {before}; after: {after}", "plots: " + ", ".join(str(p) for p in pngs)])
    print_table(f"soak: every {a.window_min:g}-minute window", wins, WINDOW_COLUMNS, a.markdown)
    return 0


def _at(samples: list[dict], key: str, t_s: float) -> float:
    later = [s[key] for s in samples if s["t_s"] >= t_s]
    return later[0] if later else samples[-1][key]


if __name__ == "__main__":
    sys.exit(main())
