"""The real swarm at scale: `swarm run scenarios/scale.toml --robots N --dt D` (N robot
processes, each with its own Zenoh session, the world as router), read back from its record.

Per (N, Δt): share of commands applied in their own period, join time (first to last join),
scan-to-command latency p50 / p99, world overruns. Compare with benchmarks.bare_floor, run in
the same report: same star, same N, no steering.

    python -m benchmarks.swarm_scale [--sizes 50 100 200 300] [--periods-ms 100 20] [--steps 100] [--markdown]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "scale.toml"


def run_one(n: int, period_ms: int, steps: int, record: Path) -> dict:
    from quietswarm.record import read_record
    from quietswarm.timing_report import timing_stats
    cmd = [sys.executable, "-m", "quietswarm.cli", "run", str(SCENARIO), "--robots", str(n),
           "--dt", str(period_ms / 1000), "--steps", str(steps), "--record", str(record), "--quiet"]
    subprocess.run(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   timeout=300 + steps * period_ms / 1000 * 3)
    rec = read_record(record)
    stats = timing_stats(rec)
    joins = [j["t"] for j in rec.joins]
    lat = stats["distributions"]["latency"]
    return {"n": n, "period_ms": period_ms, "applied_share": stats["applied_share"],
            "join_s": (max(joins) - min(joins)) if joins else None,
            "start_s": rec.steps[0]["t"] if rec.steps else None,
            "latency_p50_ms": None if lat["p50"] is None else 1000 * lat["p50"],
            "latency_p99_ms": None if lat["p99"] is None else 1000 * lat["p99"],
            "overruns": stats["overruns"], "periods": stats["periods"]}


def rows(sizes=(50, 100, 200, 300), periods_ms=(100, 20), steps: int = 100) -> list[dict]:
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for period in periods_ms:
            for n in sizes:
                out.append(run_one(n, period, steps, Path(tmp) / f"s{n}-{period}.qsrec"))
                print(format_row(out[-1]), file=sys.stderr, flush=True)
    return out


HEADER = ("| N | Δt | applied in own period | joins (first to last) | world start after | "
          "latency p50 | p99 | overruns |\n| --: | --: | --: | --: | --: | --: | --: | --: |")


def _ms(x):
    return "-" if x is None else f"{x:.1f} ms"


def format_row(r: dict) -> str:
    share = "-" if r["applied_share"] is None else f"{100 * r['applied_share']:.1f} %"
    join = "-" if r["join_s"] is None else f"{r['join_s']:.1f} s"
    start = "-" if r["start_s"] is None else f"{r['start_s']:.1f} s"
    return (f"| {r['n']} | {r['period_ms']} ms | {share} | {join} | {start} | {_ms(r['latency_p50_ms'])} | "
            f"{_ms(r['latency_p99_ms'])} | {r['overruns']} of {r['periods']} |")


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", type=int, nargs="+", default=[50, 100, 200, 300])
    p.add_argument("--periods-ms", type=int, nargs="+", default=[100, 20])
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--markdown", action="store_true")
    a = p.parse_args(argv)
    result = rows(a.sizes, a.periods_ms, a.steps)
    print(HEADER)
    for r in result:
        print(format_row(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
