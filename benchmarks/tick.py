"""The world tick: sensing (range, occlusion, mutual links, noise, shuffled scans) plus motion.

    python -m benchmarks.tick                      # N = 10, 30, 100, 300, 1000
    python -m benchmarks.tick --sizes 100 1000 --budget 2 --markdown

For each N, robots are placed at the paper's density: uniform in a square of side 6 sqrt(N)
(about one robot per 6 x 6 area), rejecting any draw closer than one diameter (1.5) to an
earlier robot. Sensor model: dmax 30, range error 0.9, angle error 12 deg, diameter 1.5,
occlusion "cone" (the paper's rule). Steps: random directions, lengths uniform in [0, 0.5],
through ``world_server.motion.apply_steps`` with the world's cap dm / 2 (contacts are resolved).

Every timing is the median of repeated ``time.perf_counter`` timings after two warm-up calls
(at least 5, at most 100 repetitions, stopping once the per-measurement budget is spent).

Columns of the first table:
  deg        mean mutual links per robot (the length of a scan)
  sense      world_server.sensing.sense: visible + mutual + noisy shuffled scans
  move       world_server.motion.apply_steps
  tick       sense + move, timed together (what the world loop does per period)
  encode     for context, not in `tick`: building and msgpack-encoding the N scans the way
             world_server.world._publish does (Scan from the numpy scan, then encode_scan)
  vec        visible + mutual links only, vectorised (sensing.mutual_links): the same work as
  loop       world_server.sensing_reference.mutual_links, the straightforward triple loop.
             Up to --loop-full-max robots it runs in full (median of a few repetitions, one
             repetition above 100 robots); above, only --loop-rows sampled viewers run (the
             visible() loop restricted to those rows) and the time is extrapolated by
             N / rows, plus the full O(N^2) mutual pass. Either way its output is checked
             against the vectorised one (column `agree`).
  loop/vec   the speed-up of the vectorised links over the loop.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

import numpy as np

from benchmarks.common import (load_note, log, machine_cpu_seconds, median, print_table, time_calls,
                               wait_for_quiet)
from world_server.memory_policy import keep_freed_memory

SIZES = (10, 30, 100, 300, 1000)
DMAX, RANGE_ERROR, ANGLE_ERROR_DEG, DIAMETER = 30.0, 0.9, 12.0, 1.5
AREA_PER_ROBOT = 36.0     # one robot per 6 x 6
DENSE_AREA_PER_ROBOT = 14.0   # what scenarios/scale.toml contracts to (300 robots, 6 s in)
DENSE_SIZES = (300, 1000)
MAX_STEP_LEN = 0.5        # "small random steps"
FIX_ERROR = 0.5


def placement(n: int, rng: np.random.Generator, diameter: float = DIAMETER,
              area_per_robot: float = AREA_PER_ROBOT) -> np.ndarray:
    """(n, 2) uniform in a square of side sqrt(36 n), no two centres closer than `diameter`."""
    side = math.sqrt(area_per_robot * n)
    pts = np.empty((n, 2))
    k = 0
    while k < n:
        p = rng.uniform(0.0, side, 2)
        if k == 0 or np.min(np.sum((pts[:k] - p) ** 2, axis=1)) >= diameter * diameter:
            pts[k] = p
            k += 1
    return pts


def random_steps(n: int, rng: np.random.Generator, max_len: float = MAX_STEP_LEN) -> np.ndarray:
    phi = rng.uniform(0.0, 2.0 * math.pi, n)
    length = rng.uniform(0.0, max_len, n)
    return np.stack([np.cos(phi), np.sin(phi)], axis=1) * length[:, None]


def _reference_visible_rows(x: np.ndarray, model, rows: np.ndarray) -> np.ndarray:
    """sensing_reference.visible restricted to viewers `rows`: the same loop, line for line."""
    from world_server import sensing_reference as ref
    p = np.asarray(x, dtype=np.float64).tolist()
    n = len(p)
    r = model.robot_diameter / 2
    hidden = ref._cone_hidden if model.occlusion == "cone" else ref._los_hidden
    out = np.zeros((len(rows), n), dtype=bool)
    for a, i in enumerate(rows.tolist()):
        for j in range(n):
            if i != j and ref._norm(ref._sub(p[j], p[i])) <= model.dmax and not hidden(p, i, j, r):
                out[a, j] = True
    return out


def _reference_mutual_pass(seen: np.ndarray) -> np.ndarray:
    """The O(N^2) second half of sensing_reference.mutual_links."""
    from world_server import sensing_reference as ref
    return ref.mutual_pass(seen)


def _time_loop(x, model, vec_links, loop_full_max: int, loop_rows: int, rng) -> dict:
    """Time the reference links: in full, or on a sample of viewer rows, extrapolated."""
    from world_server import sensing
    from world_server import sensing_reference as ref
    n = len(x)
    if n <= loop_full_max:
        reps = 5 if n <= 30 else (3 if n <= 100 else 1)
        box: dict[str, np.ndarray] = {}
        times = time_calls(lambda: box.__setitem__("links", ref.mutual_links(x, model)),
                           warmup=1 if n <= 100 else 0, min_reps=reps, max_reps=reps, budget_s=0)
        return {"loop_ms": median(times) * 1e3, "loop_how": f"full, median of {reps}",
                "agree": bool(np.array_equal(box["links"], vec_links))}
    rows = np.sort(rng.choice(n, size=min(loop_rows, n), replace=False))
    t = time.perf_counter()
    part = _reference_visible_rows(x, model, rows)
    t_rows = time.perf_counter() - t
    seen = sensing.visible(x, model)
    t = time.perf_counter()
    links = _reference_mutual_pass(seen)
    t_mutual = time.perf_counter() - t
    agree = bool(np.array_equal(part, seen[rows]) and np.array_equal(links, vec_links))
    return {"loop_ms": (t_rows * n / len(rows) + t_mutual) * 1e3,
            "loop_how": f"{len(rows)}/{n} rows x{n / len(rows):.0f} + mutual pass",
            "agree": agree}


def measure_size(n: int, *, seed: int = 0, budget_s: float = 1.0, loop_full_max: int = 300,
                 loop_rows: int = 50, loop: bool = True) -> dict:
    from swarm_contract.wire import Scan, encode_scan
    from world_server.motion import apply_steps
    from world_server.sensing import SensorModel, localization_fixes, mutual_links, sense

    rng = np.random.default_rng([seed, n])
    x = placement(n, rng)
    steps = random_steps(n, rng)
    cone = SensorModel(DMAX, RANGE_ERROR, ANGLE_ERROR_DEG, DIAMETER, "cone")
    los = SensorModel(DMAX, RANGE_ERROR, ANGLE_ERROR_DEG, DIAMETER, "line_of_sight")
    max_step = (DMAX - RANGE_ERROR) / 2     # the world's guard: dm / 2
    noise = np.random.default_rng([seed, n, 2])

    def tick():
        sense(x, cone, noise)
        apply_steps(x, steps, DIAMETER, max_step)

    frame = sense(x, cone, noise)
    fixes = localization_fixes(x, FIX_ERROR, noise)

    def encode():
        for slot in range(n):
            encode_scan(Scan(slot=slot, seq=1, t_s=0.1, points=tuple(map(tuple, frame.scans[slot].tolist())),
                             fix=tuple(fixes[slot].tolist())))

    row: dict[str, Any] = {"n": n, "side": math.sqrt(AREA_PER_ROBOT * n)}
    row["sense_ms"] = median(time_calls(lambda: sense(x, cone, noise), budget_s=budget_s)) * 1e3
    row["move_ms"] = median(time_calls(lambda: apply_steps(x, steps, DIAMETER, max_step), budget_s=budget_s)) * 1e3
    row["tick_ms"] = median(time_calls(tick, budget_s=budget_s)) * 1e3
    row["encode_ms"] = median(time_calls(encode, budget_s=budget_s)) * 1e3
    row["vec_ms"] = median(time_calls(lambda: mutual_links(x, cone), budget_s=budget_s)) * 1e3
    row["sense_los_ms"] = median(time_calls(lambda: sense(x, los, noise), budget_s=budget_s)) * 1e3
    links = frame.links
    row["links"] = int(links.sum()) // 2
    row["deg"] = float(links.sum(axis=1).mean())
    row["links_los"] = int(mutual_links(x, los).sum()) // 2
    row["scan_bytes"] = float(np.mean([len(encode_scan(Scan(slot=s, seq=1, t_s=0.1,
                                       points=tuple(map(tuple, frame.scans[s].tolist())),
                                       fix=tuple(fixes[s].tolist())))) for s in range(n)]))
    result = apply_steps(x, steps, DIAMETER, max_step)
    row["disk_stops"] = int(result.blocked_by_disk.sum())
    row["los_over_cone"] = row["sense_los_ms"] / row["sense_ms"]
    if loop:
        row.update(_time_loop(x, cone, links, loop_full_max, loop_rows, rng))
        row["loop_over_vec"] = row["loop_ms"] / row["vec_ms"]
    return row


def rows(sizes=SIZES, *, seed: int = 0, budget_s: float = 1.0, loop_full_max: int = 300,
         loop_rows: int = 50, loop: bool = True) -> list[dict]:
    """One dict per N: the timings (ms) and sizes described in the module docstring."""
    out = []
    for n in sizes:
        log(f"tick: N = {n}")
        m0, c0, t0 = machine_cpu_seconds(), time.process_time(), time.monotonic()
        row = measure_size(n, seed=seed, budget_s=budget_s, loop_full_max=loop_full_max,
                           loop_rows=loop_rows, loop=loop)
        busy = (machine_cpu_seconds() - m0) - (time.process_time() - c0)
        row["others_cpu_pct"] = max(0.0, 100 * busy / (time.monotonic() - t0))
        out.append(row)
    return out


def dense_rows(sizes=DENSE_SIZES, *, seed: int = 0, budget_s: float = 1.0) -> list[dict]:
    """The cone rule in a dense swarm, where most robots in range are hidden: sense() as it
    runs (two stages once there are over sensing._TWO_STAGE_MIN_WIDTH candidates per viewer)
    against one stage forced, same positions, same run; the outputs are checked equal."""
    from world_server import sensing
    model = sensing.SensorModel(DMAX, RANGE_ERROR, ANGLE_ERROR_DEG, DIAMETER, "cone")
    out = []
    for n in sizes:
        log(f"tick: dense N = {n}")
        x = placement(n, np.random.default_rng([seed, n, 3]), area_per_robot=DENSE_AREA_PER_ROBOT)
        noise = np.random.default_rng([seed, n, 4])
        row: dict[str, Any] = {"n": n,
                               "candidates": float(sensing._padded(n, *sensing._close_pairs(x, DMAX))[3].mean()),
                               "deg": float(sensing.mutual_links(x, model).sum(axis=1).mean())}
        shipped = sensing.visible(x, model)
        row["two_stage_ms"] = median(time_calls(lambda: sensing.sense(x, model, noise),  # noqa: B023 (timed at once)
                                                  budget_s=budget_s)) * 1e3
        saved = sensing._TWO_STAGE_MIN_WIDTH
        sensing._TWO_STAGE_MIN_WIDTH = math.inf
        try:
            row["agree"] = bool(np.array_equal(shipped, sensing.visible(x, model)))
            row["one_stage_ms"] = median(time_calls(lambda: sensing.sense(x, model, noise),  # noqa: B023 (timed at once)
                                                  budget_s=budget_s)) * 1e3
        finally:
            sensing._TWO_STAGE_MIN_WIDTH = saved
        row["one_over_two"] = row["one_stage_ms"] / row["two_stage_ms"]
        out.append(row)
    return out


TICK_COLUMNS = [("n", "N", "d"), ("deg", "deg", ".1f"), ("sense_ms", "sense ms", ".2f"),
                ("move_ms", "move ms", ".2f"), ("tick_ms", "tick ms", ".2f"),
                ("encode_ms", "encode ms", ".2f"), ("vec_ms", "vec links ms", ".2f"),
                ("loop_ms", "loop links ms", ".1f"), ("loop_over_vec", "loop/vec", ".0f"),
                ("loop_how", "loop timed as", ""), ("agree", "agree", ""),
                ("others_cpu_pct", "others cpu %", ".0f")]
RULE_COLUMNS = [("n", "N", "d"), ("sense_ms", "cone ms", ".2f"), ("sense_los_ms", "line_of_sight ms", ".2f"),
                ("los_over_cone", "los/cone", ".2f"), ("links", "links cone", "d"),
                ("links_los", "links los", "d"), ("scan_bytes", "scan bytes", ".0f"),
                ("disk_stops", "disk stops", "d")]
DENSE_COLUMNS = [("n", "N", "d"), ("candidates", "in range per robot", ".0f"), ("deg", "deg", ".1f"),
                 ("two_stage_ms", "sense ms (as run)", ".2f"), ("one_stage_ms", "one stage ms", ".2f"),
                 ("one_over_two", "one / as run", ".2f"), ("agree", "agree", "")]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.tick", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--budget", type=float, default=1.0, help="seconds of timed calls per measurement")
    p.add_argument("--loop-full-max", type=int, default=300,
                   help="largest N for which the reference loop runs in full")
    p.add_argument("--loop-rows", type=int, default=50, help="viewer rows sampled above that")
    p.add_argument("--no-loop", action="store_true", help="skip the reference loop")
    p.add_argument("--no-dense", action="store_true", help="skip the dense-swarm table")
    p.add_argument("--contracted", type=int, default=1000, metavar="N",
                   help="robots of the contracted-swarm table (benchmarks/tick_contracted.py); 0: skip it")
    p.add_argument("--wait-quiet", type=float, default=0.0, metavar="S",
                   help="first wait up to S seconds for the machine to be idle (shared machines)")
    p.add_argument("--markdown", action="store_true")
    p.add_argument("--default-allocator", action="store_true",
                   help="leave malloc as it is instead of as the world sets it (world_server/memory_policy.py)")
    a = p.parse_args(argv)
    if a.default_allocator:
        allocator = "the allocator's defaults (--default-allocator)"
    elif keep_freed_memory():
        allocator = "glibc keeps freed memory, as in the world process (world_server/memory_policy.py)"
    else:
        allocator = "the allocator's defaults (not glibc)"
    if a.wait_quiet > 0:
        wait_for_quiet(a.wait_quiet)
    before = load_note()
    result = rows(a.sizes, seed=a.seed, budget_s=a.budget, loop_full_max=a.loop_full_max,
                  loop_rows=a.loop_rows, loop=not a.no_loop)
    print_table("World tick, cone rule (median ms per call; 1 robot per 36 area units, dmax 30)",
                result, TICK_COLUMNS, a.markdown,
                notes=["tick = sense + move; encode (scans -> msgpack, as _publish) is extra, "
                       "not in tick.",
                       "loop/vec compares links only (visible + mutual), the reference's work.",
                       "others cpu: the rest of the machine while this N was measured (% of one "
                       "core; /proc/stat busy minus this process): timings are one thread's, and "
                       "only as good as the machine was quiet.",
                       f"allocator: {allocator}.",
                       f"before: {before}; after: {load_note()}"])
    print_table("Occlusion rule: sense() with cone vs line_of_sight (median ms)", result,
                RULE_COLUMNS, a.markdown,
                notes=["scan bytes: mean encoded scan size (wire.encode_scan) under the cone rule; "
                       "disk stops: robots whose step a contact shortened."])
    if not a.no_dense:
        print_table(f"Dense swarm, cone rule: 1 robot per {DENSE_AREA_PER_ROBOT:.0f} area units "
                    "(what scenarios/scale.toml contracts to), median ms of sense()",
                    dense_rows(seed=a.seed, budget_s=a.budget), DENSE_COLUMNS, a.markdown,
                    notes=["as run: two stages, the nearest "
                           "occluders first, since there are over 100 robots in range of each; "
                           "one stage: every nearer robot against every farther one at once.",
                           "these two are the numpy test, which runs where world_server/_cone "
                           "was not built; the shipped C test is in the contracted table below."])
    if a.contracted > 0:
        from benchmarks import tick_contracted
        print_table(f"World tick, contracted swarm: scenarios/scale.toml with {a.contracted} robots, "
                    "as it runs (median ms per call)", tick_contracted.rows(a.contracted, [40, 300], a.budget),
                    tick_contracted.COLUMNS, a.markdown, notes=tick_contracted.NOTES)
    return 0


if __name__ == "__main__":
    sys.exit(main())
