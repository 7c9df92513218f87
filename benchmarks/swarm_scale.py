"""The real swarm at scale: `swarm run scenarios/scale.toml --robots N --dt D` (N robot
processes, each with its own Zenoh session, the world as router), read back from its record.

Per (N, Δt): share of commands applied in their own period with the default answer window
(docs/timing.md: a late world stretches the period) and the real-time factor that cost, the
same share on a strict wall clock (`--answer-window 0`, a second run), join time (first to last
join), scan-to-command latency p50 / p99, world overruns; beside them the bare Zenoh floor
(benchmarks.bare_floor: same star, same N, no steering, a strict clock) measured just before,
at the same N and Δt, so every ratio comes from runs minutes apart.

    python -m benchmarks.swarm_scale [--sizes 50 100 200 300] [--periods-ms 100 20] [--steps 300] [--repeat 1] [--no-bare] [--no-strict] [--markdown]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "scale.toml"
# 300 periods, not 100: a p99 of 100 periods at 100 robots is the 100th-worst command, which
# one period's late round alone can supply; and a single host stall then swings a whole row.
STEPS = 300


def run_one(n: int, period_ms: int, steps: int, record: Path, *extra: str) -> dict:
    from quietswarm.analysis.timing_stats import timing_stats
    from swarm_contract.record import read_record
    cmd = [sys.executable, "-m", "quietswarm.cli", "run", str(SCENARIO), "--robots", str(n),
           "--dt", str(period_ms / 1000), "--steps", str(steps), "--record", str(record), "--quiet",
           *extra]
    record.unlink(missing_ok=True)      # a failed run must not be read from an older record
    done = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          text=True, timeout=300 + steps * period_ms / 1000 * 3)
    if done.returncode != 0:
        raise RuntimeError(f"swarm run (N = {n}, Δt = {period_ms} ms {' '.join(extra)}) failed "
                           f"with exit {done.returncode}: {done.stderr.strip()[-500:]}")
    rec = read_record(record)
    stats = timing_stats(rec)
    joins = [j["t"] for j in rec.joins]
    lat = stats["distributions"]["latency"]
    return {"n": n, "period_ms": period_ms, "applied_share": stats["applied_share"],
            "join_s": (max(joins) - min(joins)) if joins else None,
            "start_s": rec.steps[0]["t"] if rec.steps else None,
            "latency_p50_ms": None if lat["p50"] is None else 1000 * lat["p50"],
            "latency_p99_ms": None if lat["p99"] is None else 1000 * lat["p99"],
            "overruns": stats["overruns"], "periods": stats["periods"],
            "real_time_factor": stats["stretch"]["real_time_factor"],
            "stretched": stats["stretch"]["periods"],
            "host_held_s": stats["host"]["held_s"], "host_stalled_s": stats["host"]["stalled_s"]}


def strict_one(n: int, period_ms: int, steps: int, record: Path) -> dict:
    """The same run on a strict wall clock: what the answer window saved, in the same minutes."""
    r = run_one(n, period_ms, steps, record.with_name(record.stem + "-strict.qsrec"),
                "--answer-window", "0")
    return {"strict_share": r["applied_share"]}


def bare_one(router, n: int, period_ms: int, steps: int) -> dict:
    """The bare floor (benchmarks.bare_floor) at the same N and period, just before our run."""
    from benchmarks.bare_floor import measure_size
    join, per = measure_size(router, n, periods_ms=[period_ms], count=steps)
    r = per[0] if per else {}
    return {"bare_share": r.get("in_period"), "bare_p99_ms": r.get("lat_p99_ms"),
            "bare_join_s": join.get("join_all_s")}


def rows(sizes=(50, 100, 200, 300), periods_ms=(100, 20), steps: int = STEPS,
         paired: bool = True, repeat: int = 1, strict: bool = True) -> list[dict]:
    """One row per (N, period); ``paired``: each preceded by the bare floor at the same N and
    period, so that the two are compared within minutes, not across the whole report (this
    machine's own stalls come and go, benchmarks/noise.py)."""
    out = []
    router = None
    if paired:
        from benchmarks.bare_star import Router
        from quietswarm.processes.ports import free_tcp_port
        router = Router(free_tcp_port(), False, "callback")
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for period in periods_ms:
                for n in sizes:
                    for _ in range(repeat):     # the spread between pairs is itself a figure
                        bare = bare_one(router, n, period, steps) if router is not None else {}
                        record = Path(tmp) / f"s{n}-{period}.qsrec"
                        out.append({**run_one(n, period, steps, record), **bare,
                                    **(strict_one(n, period, steps, record) if strict else {})})
                        print(format_row(out[-1]), file=sys.stderr, flush=True)
    finally:
        if router is not None:
            router.close()
    return out


HEADER = ("| N | Δt | applied in own period | real-time factor (stretched periods) | "
          "held for the host / host stalls | "
          "strict clock: applied | bare floor in period | joins (first to last) | "
          "world start after | bare: all joined after | latency p50 | p99 | bare p99 | p99 / bare | "
          "overruns |\n| --: | --: | --: | --: | --: | --: | --: | --: | --: | --: | --: | --: | --: | --: "
          "| --: |")


def _ms(x):
    return "-" if x is None else f"{x:.1f} ms"


def _pct(x):
    return "-" if x is None or x != x else f"{100 * x:.1f} %"


def _s(x):
    return "-" if x is None or x != x else f"{x:.1f} s"


def format_row(r: dict) -> str:
    ours, bare = r["latency_p99_ms"], r.get("bare_p99_ms")
    ratio = f"{ours / bare:.2f}" if ours and bare and bare == bare else "-"
    return (f"| {r['n']} | {r['period_ms']} ms | {_pct(r['applied_share'])} | "
            f"{r['real_time_factor']:.3f} ({r['stretched']}) | "
            f"{_ms(1e3 * r['host_held_s'])} / {_ms(1e3 * r['host_stalled_s'])} | "
            f"{_pct(r.get('strict_share'))} | "
            f"{_pct(r.get('bare_share'))} | "
            f"{_s(r['join_s'])} | {_s(r['start_s'])} | {_s(r.get('bare_join_s'))} | "
            f"{_ms(r['latency_p50_ms'])} | {_ms(ours)} | {_ms(bare)} | {ratio} | "
            f"{r['overruns']} of {r['periods']} |")


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", type=int, nargs="+", default=[50, 100, 200, 300])
    p.add_argument("--periods-ms", type=int, nargs="+", default=[100, 20])
    p.add_argument("--steps", type=int, default=STEPS)
    p.add_argument("--markdown", action="store_true")
    p.add_argument("--no-bare", action="store_true", help="skip the paired bare-floor runs")
    p.add_argument("--repeat", type=int, default=1, help="pairs per (N, period), one row each")
    p.add_argument("--no-strict", action="store_true", help="skip the strict-clock runs")
    a = p.parse_args(argv)
    result = rows(a.sizes, a.periods_ms, a.steps, paired=not a.no_bare, repeat=a.repeat,
                  strict=not a.no_strict)
    print(HEADER)
    for r in result:
        print(format_row(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
