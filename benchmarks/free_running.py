"""The free-running study: what breaking the paper's synchrony does to links and connectivity.

Each configuration is a real `swarm run` of scenarios/timing_study.toml (10 robot processes over
Zenoh): first on the world's clock (the paper's synchrony, stale answers refused), then with
robots on their own clocks (`--free-running`) and growing asynchrony: clock jitter, clock drift,
and command delays (which, free running, are applied late instead of refused). Counted from each
record: links that break by range (Theorem 1 forbids these), steps with a disconnected group,
the fewest links, and how old the scans behind applied commands were.

    python -m benchmarks.free_running [--seeds 2] [--steps 300] [--out docs/results]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from quietswarm.cluster.executor import add_cluster_arguments, open_executor

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "timing_study.toml"

CONFIGS = [
    ("world clock (paper)", []),
    ("free, phase only", ["--free-running", "--phase", "1", "--jitter", "0", "--drift", "0"]),
    ("free, jitter 0.25 dt", ["--free-running", "--jitter", "0.25"]),
    ("free, jitter 0.5 dt", ["--free-running", "--jitter", "0.5"]),
    ("free, drift 10 %", ["--free-running", "--drift", "0.1", "--jitter", "0.25"]),
    ("free, drift 30 %", ["--free-running", "--drift", "0.3", "--jitter", "0.5"]),
    ("free, delay <= 1 dt", ["--free-running", "--jitter", "0.25", "--delay-command", "1:0:0.05"]),
    ("free, delay <= 3 dt", ["--free-running", "--jitter", "0.25", "--delay-command", "1:0:0.15"]),
]


def run_config(flags: list[str], seed: int, steps: int, record: Path) -> dict:
    from quietswarm.analysis.linkstats import link_stats
    from swarm_contract.record import read_record
    cmd = [sys.executable, "-m", "quietswarm.cli", "run", str(SCENARIO), "--seed", str(seed),
           "--steps", str(steps), "--record", str(record), "--quiet", *flags]
    subprocess.run(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   timeout=steps * 0.05 * 4 + 60)
    rec = read_record(record)
    stats = link_stats(rec)
    ages = (rec.summary or {}).get("command_age_periods") or {}
    total = sum(ages.values())
    return {"range_breaks": stats.range_breaks, "link_steps": stats.link_steps,
            "disconnected_steps": stats.disconnected_steps, "steps": stats.steps,
            "links_min": stats.links_min,
            "old_share": (sum(v for a, v in ages.items() if int(a) >= 1) / total) if total else 0.0}


def config_run(job: tuple[list[str], int, int]) -> tuple[dict, bytes]:
    """One (flags, seed, steps) run in a folder of its own, wherever it runs: its counts and record."""
    flags, seed, steps = job
    with tempfile.TemporaryDirectory(prefix="free-running-") as tmp:
        record = Path(tmp) / "run.qsrec"
        return run_config(flags, seed, steps, record), record.read_bytes()


def study(seeds: int, steps: int, executor=None, records: Path | None = None) -> list[dict]:
    """Every configuration x seed, one after another or through ``executor`` (quietswarm.cluster:
    one run per Dask worker, which timing needs: two runs never share a worker's CPUs)."""
    from quietswarm.cluster.executor import Sequential
    jobs = [(flags, 100 + s, steps) for _, flags in CONFIGS for s in range(seeds)]
    runs: dict[int, dict] = {}
    rows: list[dict] = []
    for done in (executor or Sequential()).run(config_run, jobs):
        runs[done.index], record = done.value
        if records is not None:
            (records / f"r{done.index // seeds}-{done.index % seeds}.qsrec").write_bytes(record)
        # each configuration's row as soon as its runs and those of the rows above are in
        while len(rows) < len(CONFIGS) and all(len(rows) * seeds + s in runs for s in range(seeds)):
            label, flags = CONFIGS[len(rows)]
            group = [runs[len(rows) * seeds + s] for s in range(seeds)]
            rows.append(_config_row(label, flags, group))
            print(_row(rows[-1]), flush=True)
    return rows


def _config_row(label: str, flags: list[str], group: list[dict]) -> dict:
    link_steps = sum(r["link_steps"] for r in group)
    return {"config": label, "flags": " ".join(flags) or "(default)",
            "range_breaks": sum(r["range_breaks"] for r in group),
            "breaks_per_1000": 1000 * sum(r["range_breaks"] for r in group) / max(1, link_steps),
            "disconnected_steps": sum(r["disconnected_steps"] for r in group),
            "steps": sum(r["steps"] for r in group),
            "links_min": min(r["links_min"] for r in group),
            "old_scan_share": sum(r["old_share"] for r in group) / len(group)}


HEADER = ("| configuration | flags | range breaks | per 1000 link-steps | disconnected steps | "
          "min links | commands on an older scan |\n| --- | --- | ---: | ---: | ---: | ---: | ---: |")


def _row(r: dict) -> str:
    return (f"| {r['config']} | `{r['flags']}` | {r['range_breaks']} | {r['breaks_per_1000']:.2f} | "
            f"{r['disconnected_steps']} of {r['steps']} | {r['links_min']} | {100 * r['old_scan_share']:.1f} % |")


def plot(rows: list[dict], path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(9, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2)
    labels = [r["config"] for r in rows]
    y = range(len(rows))
    ax1.barh(y, [r["breaks_per_1000"] for r in rows], color="tab:red")
    ax1.set_yticks(list(y), labels)
    ax1.invert_yaxis()
    ax1.set_xlabel("range breaks per 1000 link-steps")
    ax2.barh(y, [100 * r["old_scan_share"] for r in rows], color="tab:blue")
    ax2.set_yticks(list(y), [""] * len(rows))
    ax2.invert_yaxis()
    ax2.set_xlabel("commands applied on an older scan (%)")
    fig.suptitle("Breaking synchrony: 10 robot processes, world clock vs free-running clocks")
    fig.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--out", type=Path, help="write the table and figure for docs/timing.md here")
    parser.add_argument("--records", type=Path, help="keep every run's record in this folder")
    add_cluster_arguments(parser)       # the runs on a Dask cluster, one per worker (docs/cluster.md)
    args = parser.parse_args()
    if args.records:
        args.records.mkdir(parents=True, exist_ok=True)
    print(HEADER)
    with open_executor(args.cluster, args.local_workers, "free-running study") as executor:
        rows = study(args.seeds, args.steps, executor, args.records)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        plot(rows, args.out / "timing-free-running.png")
        (args.out / "timing-free-running.md").write_text(
            f"{HEADER}\n" + "\n".join(_row(r) for r in rows) + "\n")
        (args.out / "timing-free-running.json").write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
