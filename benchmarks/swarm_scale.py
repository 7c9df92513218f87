"""The real swarm at scale: `swarm run scenarios/scale.toml --robots N --dt D` (N robot
processes, each with its own Zenoh session, the world as router), read back from its record.

Per (N, Δt): share of commands applied in their own period with the default answer window
(docs/timing.md: a late world stretches the period) and the real-time factor that cost, the
same share on a strict wall clock (`--answer-window 0`, a second run), join time (first to last
join), scan-to-command latency p50 / p99, world overruns, the robots' CPU per answer and the
cores of robots and world (the record's summary `cpu`); beside them the bare Zenoh floor
(benchmarks.bare_floor: same star, same N, scans as large as ours, no steering, a strict clock)
measured just before, at the same N and Δt, so every ratio comes from runs minutes apart.

    python -m benchmarks.swarm_scale [--sizes 50 100 200 300] [--periods-ms 100 20] [--steps 300] [--repeat 1]
        [--no-bare] [--no-strict] [--markdown]
    python -m benchmarks.swarm_scale --pairs 300:100 1000:250 2000:500 --no-strict --memory

--pairs N:MS runs those (N, Δt) only, instead of every size at every period; --bare-max leaves
the bare floor out above that N (its clients are forked, 4-5 MB each, as our robots); --memory
samples the private memory (USS) of every robot process once, half way through each run.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

from benchmarks.common import load_note

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "scale.toml"
# 300 periods, not 100: a p99 of 100 periods at 100 robots is the 100th-worst command, which
# one period's late round alone can supply; and a single host stall then swings a whole row.
STEPS = 300


def _robot_memory(run: subprocess.Popen, prefix: str, at_s: float, out: dict) -> None:
    """Median and largest USS of the run's robot processes, once, `at_s` after its start."""
    import statistics

    from benchmarks.common import robot_pids, uss_mb
    try:
        run.wait(timeout=at_s)
        return                          # ended before: nothing to sample
    except subprocess.TimeoutExpired:
        pass
    uss = uss_mb(robot_pids(prefix, run.pid))
    if uss:
        out.update(robot_uss_mb=statistics.median(uss), robot_uss_max_mb=max(uss), processes=len(uss))


def run_one(n: int, period_ms: int, steps: int, record: Path, *extra: str,
            sample_memory: bool = False) -> dict:
    from quietswarm.analysis.timing_stats import timing_stats
    from swarm_contract.record import read_record
    cmd = [sys.executable, "-m", "quietswarm.cli", "run", str(SCENARIO), "--robots", str(n),
           "--dt", str(period_ms / 1000), "--steps", str(steps), "--record", str(record), "--quiet",
           *extra]
    record.unlink(missing_ok=True)      # a failed run must not be read from an older record
    prefix = f"scale{os.getpid()}n{n}"
    cmd += ["--prefix", prefix]
    run = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    memory: dict = {}
    if sample_memory:
        # half way through the periods (joins take up to ~20 s at 2,000 robots)
        at_s = 20.0 + steps * period_ms / 1000 / 2
        threading.Thread(target=_robot_memory, args=(run, prefix, at_s, memory), daemon=True).start()
    try:
        _, err = run.communicate(timeout=300 + steps * period_ms / 1000 * 3)
    finally:
        if run.poll() is None:
            run.kill()
    if run.returncode != 0:
        # the world's own lines, not the robots' ("[slot k] ..."), say why
        said = "\n".join(line for line in err.splitlines() if not line.startswith("[slot "))
        raise RuntimeError(f"swarm run (N = {n}, Δt = {period_ms} ms {' '.join(extra)}) failed "
                           f"with exit {run.returncode}: {said.strip()[-800:]}")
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
            "host_held_s": stats["host"]["held_s"], "host_stalled_s": stats["host"]["stalled_s"],
            "sense_p50_ms": _p50_ms(stats, "sense"), "publish_p50_ms": _p50_ms(stats, "publish"),
            **_cpu(stats), **memory}


def _cpu(stats: dict) -> dict:
    """The robots' CPU per answer and the cores of robots + world (the summary's `cpu`)."""
    cpu = stats.get("cpu")
    if cpu is None:
        return {}
    return {"cpu_answer_ms": 1e3 * cpu["per_answer_s"], "cores": cpu["robots_cores"] + cpu["world_cores"]}


def scan_points(n: int) -> int:
    """The median number of points in a scan of scenarios/scale.toml at N robots (step 0): the
    bare floor's scans are as large as ours."""
    import statistics

    from swarm_contract.scenario import load_scenario
    from world_server.ground_truth import WorldCore
    return int(statistics.median(len(scan) for scan in WorldCore(load_scenario(SCENARIO, robots=n)).observe().scans))


def _p50_ms(stats: dict, phase: str):
    d = stats["distributions"].get(phase) or {}
    return None if d.get("p50") is None else 1000 * d["p50"]


def strict_one(n: int, period_ms: int, steps: int, record: Path) -> dict:
    """The same run on a strict wall clock: what the answer window saved, in the same minutes."""
    r = run_one(n, period_ms, steps, record.with_name(record.stem + "-strict.qsrec"),
                "--answer-window", "0")
    return {"strict_share": r["applied_share"]}


def bare_one(router, n: int, period_ms: int, steps: int) -> dict:
    """The bare floor (benchmarks.bare_floor) at the same N and period, just before our run."""
    from benchmarks.bare_floor import measure_size
    join, per = measure_size(router, n, periods_ms=[period_ms], count=steps, points=scan_points(n))
    r = per[0] if per else {}
    return {"bare_share": r.get("in_period"), "bare_p99_ms": r.get("lat_p99_ms"),
            "bare_join_s": join.get("join_all_s"), "bare_cpu_answer_ms": r.get("cpu_per_answer_ms"),
            "bare_cores": (r["router_cpu_pct"] + r["clients_cpu_pct"]) / 100 if r else None}


def rows(sizes=(50, 100, 200, 300), periods_ms=(100, 20), steps: int = STEPS,
         paired: bool = True, repeat: int = 1, strict: bool = True,
         pairs: list[tuple[int, int]] | None = None, bare_max: int | None = None,
         sample_memory: bool = False) -> list[dict]:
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
            grid = pairs or [(n, period) for period in periods_ms for n in sizes]
            for n, period in grid:
                for _ in range(repeat):     # the spread between pairs is itself a figure
                    with_bare = router is not None and (bare_max is None or n <= bare_max)
                    bare = bare_one(router, n, period, steps) if with_bare else {}
                    record = Path(tmp) / f"s{n}-{period}.qsrec"
                    out.append({**run_one(n, period, steps, record, sample_memory=sample_memory), **bare,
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
          "overruns | CPU per answer | bare | ratio | cores | bare cores |\n"
          "| --: | --: | --: | --: | --: | --: | --: | --: | --: | --: | --: | --: | --: | --: "
          "| --: | --: | --: | --: | --: | --: |")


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
            f"{r['overruns']} of {r['periods']} | {_ms3(r.get('cpu_answer_ms'))} | "
            f"{_ms3(r.get('bare_cpu_answer_ms'))} | {_ratio(r.get('cpu_answer_ms'), r.get('bare_cpu_answer_ms'))} | "
            f"{_x(r.get('cores'))} | {_x(r.get('bare_cores'))} |")


def _ms3(x):
    return "-" if x is None or x != x else f"{x:.3f} ms"


def _x(x):
    return "-" if x is None or x != x else f"{x:.2f}"


def _ratio(a, b):
    return "-" if not a or not b or b != b else f"{a / b:.2f}"


def _pair(text: str) -> tuple[int, int]:
    """--pairs N:MS as (N, period in ms)."""
    n, ms = text.split(":")
    return int(n), int(ms)


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", type=int, nargs="+", default=[50, 100, 200, 300])
    p.add_argument("--periods-ms", type=int, nargs="+", default=[100, 20])
    p.add_argument("--steps", type=int, default=STEPS)
    p.add_argument("--markdown", action="store_true")
    p.add_argument("--no-bare", action="store_true", help="skip the paired bare-floor runs")
    p.add_argument("--repeat", type=int, default=1, help="pairs per (N, period), one row each")
    p.add_argument("--no-strict", action="store_true", help="skip the strict-clock runs")
    p.add_argument("--pairs", nargs="+", metavar="N:MS", help="only these (N, Δt in ms)")
    p.add_argument("--bare-max", type=int, help="no bare floor above this N")
    p.add_argument("--memory", action="store_true", help="sample the robots' USS half way through")
    a = p.parse_args(argv)
    pairs = [_pair(pair) for pair in a.pairs] if a.pairs else None
    before = load_note()
    result = rows(a.sizes, a.periods_ms, a.steps, paired=not a.no_bare, repeat=a.repeat,
                  strict=not a.no_strict, pairs=pairs, bare_max=a.bare_max, sample_memory=a.memory)
    print(HEADER)
    for r in result:
        print(format_row(r))
    if any("sense_p50_ms" in r for r in result):
        print("\n| N | Δt | world sense p50 | publish p50 | robot USS median | largest | robot processes |\n"
              "| --: | --: | --: | --: | --: | --: | --: |")
        for r in result:
            print(f"| {r['n']} | {r['period_ms']} ms | {_ms(r.get('sense_p50_ms'))} | "
                  f"{_ms(r.get('publish_p50_ms'))} | {_mb(r.get('robot_uss_mb'))} | "
                  f"{_mb(r.get('robot_uss_max_mb'))} | {r.get('processes', '-')} |")
    print(f"\n{before} at the start; {load_note()} at the end.")
    return 0


def _mb(x):
    return "-" if x is None else f"{x:.1f} MB"


if __name__ == "__main__":
    sys.exit(main())
