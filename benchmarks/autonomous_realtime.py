"""The real-time arm of the corridor study (issue 26): a sample of map runs with real processes
(`swarm run`, one OS process per robot over Zenoh, real dt), each beside the in-process run of
the same map to the same step cap (bit for bit a `--lockstep` run) and the study's own verdict
(quietswarm.maps.study.run_map, which ends a run 400 periods into a stall of the leader), to show
how late and missing commands change what the study says.

    python -m benchmarks.autonomous_realtime --families straight_5D,bend,s_bend --seeds 2 --size 10
    python -m benchmarks.autonomous_realtime --drop-command 0.2 --delay-command 0.2:0.02:0.06

``--drop-command`` and ``--delay-command`` put a `[faults]` table in every map's scenario
(docs/faults.md: seeded, injected by the world): commands go missing or come late on purpose,
and the table shows which verdicts that changes.

Per run: the leader at its end (the record's own verdict, as the world and the lockstep study
judge it: within its path's tolerance plus the fix error; and the closest it came), disconnected
steps (the link graph split), the shares of robot-steps whose command came late or was missed
(the record's timing), and whether the verdict (leader at end, and 0 disconnected steps) equals
lockstep's.
A real run goes to its scenario's step cap (the lockstep study may stop earlier: the verdict
does not change once the leader is at its end or has stalled for 400 periods).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from quietswarm.maps.generator import corridor_map
from quietswarm.maps.study import run_map
from quietswarm.maps.toml_out import dumps
from quietswarm.scenario_run import run_scenario
from quietswarm.simulation import simulate
from world_server.connectivity import disconnected_steps


def realtime_run(family: str, seed: int, size: int, mode: str, workdir: Path,
                 faults: dict | None = None) -> dict:
    """One map run with real processes (and ``faults``, a `[faults]` table): its verdict and how
    many commands missed their step."""
    m = corridor_map(family, seed, size)
    raw = m.scenario_dict(mode)
    if faults:
        raw["faults"] = dict(faults)
    path = workdir / f"{family}-{seed}-{size}-{mode}.toml"
    path.write_text(dumps(raw), encoding="utf-8")
    run = run_scenario(path, workdir / f"{path.stem}.qsrec", timeout_s=3600)
    n = run.positions.shape[1]
    leader = raw["robots"]["leader"]
    goal = np.array(m.waypoints[-1])
    # The world's own verdict, as the lockstep study's (WorldCore.leader_at_end): within the path's
    # tolerance plus the fix error, since the leader stops on its own noisy fix.
    reached = (run.summary or {}).get("leader_reached_end_step") is not None
    disconnected = disconnected_steps(n, run.links)
    share = {k: float(run.timing[k].mean()) if k in run.timing and run.timing[k].size else float("nan")
             for k in ("late_command", "miss")}
    short = float(np.linalg.norm(run.positions[:, leader] - goal, axis=1).min())
    return {"reached": reached, "disconnected_steps": disconnected, "late": share["late_command"],
            "missed": share["miss"], "steps": int(len(run.positions) - 1), "short": short}


def lockstep_to_cap(family: str, seed: int, size: int, mode: str) -> dict:
    """The in-process run (bit for bit `--lockstep`) of the same map to the same step cap as the
    real run. The study's own verdict (run_map) may differ: it ends a run 400 periods into a
    stall of the leader, and a jam can still clear after that."""
    result = simulate(corridor_map(family, seed, size).scenario(mode))
    return {"reached": result.leader_reached_step is not None,
            "disconnected_steps": disconnected_steps(result.positions.shape[1], result.pairs)}


def fault_table(drop: float, delay: str) -> dict:
    """The `[faults]` table of the command line's --drop-command and --delay-command."""
    out: dict = {}
    if drop:
        out["drop_command"] = drop
    if delay:
        try:
            p, lo, hi = (float(x) for x in delay.split(":"))
        except ValueError:
            raise SystemExit(f"--delay-command: want P:MIN:MAX (three numbers), got {delay!r}") from None
        out["delay_command"] = {"probability": p, "min_s": lo, "max_s": hi}
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", default="straight_5D,bend,s_bend,sharp_bend")
    ap.add_argument("--seeds", type=int, default=2, help="seeds 0..N-1")
    ap.add_argument("--size", type=int, default=10)
    ap.add_argument("--mode", default="autonomous")
    ap.add_argument("--drop-command", type=float, default=0.0, metavar="P",
                    help="the world discards a received command with probability P (docs/faults.md)")
    ap.add_argument("--delay-command", default="", metavar="P:MIN:MAX",
                    help="a command reaches the inbox after a uniform delay in [MIN, MAX] s, with probability P")
    a = ap.parse_args(argv)
    faults = fault_table(a.drop_command, a.delay_command)
    rows, kept, start = [], 0, time.time()
    print(f"load average at the start: {os.getloadavg()[0]:.1f}; faults: {faults or 'none'}")
    print("| map | robots | seed | study: leader at end | lockstep to the cap | real time: leader at end "
          "(closest to its goal) | disc. | commands late | commands missed | same verdict |")
    print("| --- | ---: | ---: | --- | --- | --- | ---: | ---: | ---: | --- |")
    with tempfile.TemporaryDirectory(prefix="qs-realtime-") as tmp:
        for family in a.families.split(","):
            for seed in range(a.seeds):
                study = run_map(family, seed, a.mode, size=a.size)
                lock = lockstep_to_cap(family, seed, a.size, a.mode)
                real = realtime_run(family, seed, a.size, a.mode, Path(tmp), faults)
                same = (lock["reached"] == real["reached"]
                        and (lock["disconnected_steps"] == 0) == (real["disconnected_steps"] == 0))
                kept += same
                rows.append(real)
                yes = lambda r: "yes" if r else "no"     # noqa: E731
                print(f"| {family} | {a.size} | {seed} | {yes(study.reached)} | {yes(lock['reached'])} | "
                      f"{yes(real['reached'])} "
                      f"({real['short']:.1f}) | {real['disconnected_steps']} | {100 * real['late']:.1f} % | "
                      f"{100 * real['missed']:.1f} % | {yes(same)} |", flush=True)
    print(f"\n{kept} of {len(rows)} lockstep verdicts (to the cap) kept in real time ({a.mode}, {a.size} robots); "
          f"{time.time() - start:.0f} s wall, load average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
