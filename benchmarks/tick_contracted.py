"""The world tick where the scale scenario really runs: positions of a contracted swarm.

    python -m benchmarks.tick_contracted [--robots 1000] [--steps 40 300] [--markdown]

scenarios/scale.toml starts at one robot per 36 area units and contracts (amorphous cost, d0 8)
to about one per 14 within a few dozen periods: at 1,000 robots about 190 are in range of
each. benchmarks.tick's first table places robots at the paper's sparse density; this one runs
the scenario itself in-process (quietswarm.simulate: the same WorldCore and Controller as a lockstep
run over the bus, seeded) and times the world's work on the positions it reaches after each of
--steps periods: motion, sensing (the C cone test as shipped, and the numpy one it replaced,
on the same positions in the same run), the localization fixes, packing the round of scans as
the world's publish does (msgpack, no Zenoh), and the pair search beside scipy's cKDTree when
scipy is importable (it is not a dependency: install it to get that column).
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from benchmarks.common import load_note, log, machine_cpu_seconds, median, print_table, time_calls

if TYPE_CHECKING:
    from swarm_contract.scenario import Scenario


def contracted(n: int, steps: list[int], seed: int | None = None) -> tuple[dict[int, np.ndarray], Scenario]:
    """Positions of scenarios/scale.toml with n robots after each of `steps` periods."""
    from quietswarm.simulation import simulate
    from swarm_contract.scenario import load_scenario
    from benchmarks.common import ROOT
    scenario = load_scenario(ROOT / "scenarios" / "scale.toml", robots=n, steps=max(steps),
                             **({} if seed is None else {"seed": seed}))
    run = simulate(scenario)
    return {k: run.positions[k] for k in steps}, scenario


def measure(x: np.ndarray, scenario, budget_s: float) -> dict:
    from swarm_contract.wire import pack_scan
    from world_server import sensing
    from world_server.ground_truth import WorldCore
    core = WorldCore(scenario)
    core.positions = x.copy()
    model, n = core.model, len(x)
    rng = np.random.default_rng(5)
    steps = np.random.default_rng(6).uniform(-0.5, 0.5, x.shape)
    in_range = float(sensing._padded(n, *sensing._close_pairs(x, model.dmax))[3].mean())
    row: dict[str, Any] = {"n": n, "in_range": in_range}
    frame = sensing.sense(x, model, rng)
    row["deg"] = float(frame.links.sum(axis=1).mean())
    row["sense_ms"] = median(time_calls(lambda: sensing.sense(x, model, rng), budget_s=budget_s)) * 1e3
    kernel, sensing._cone_kernel = sensing._cone_kernel, None
    try:
        row["agree"] = bool(np.array_equal(sensing.visible(x, model), frame.visible))
        row["numpy_ms"] = median(time_calls(lambda: sensing.sense(x, model, rng), budget_s=budget_s)) * 1e3
    finally:
        sensing._cone_kernel = kernel
    row["numpy_over_c"] = row["numpy_ms"] / row["sense_ms"]

    def move():
        core.positions = x.copy()
        core.move(steps)
    row["move_ms"] = median(time_calls(move, budget_s=budget_s)) * 1e3
    core.positions = x.copy()
    row["observe_ms"] = median(time_calls(core.observe, budget_s=budget_s)) * 1e3
    obs = core.observe()

    def pack():
        fixes = obs.fixes.tolist()
        for slot in range(n):
            pack_scan(slot, 7, 1.0, obs.scans[slot].tolist(), fixes[slot])
    row["pack_ms"] = median(time_calls(pack, budget_s=budget_s)) * 1e3
    row["tick_ms"] = row["move_ms"] + row["observe_ms"] + row["pack_ms"]
    row["sweep_ms"] = median(time_calls(lambda: sensing._close_pairs(x, model.dmax), budget_s=budget_s)) * 1e3
    try:
        from scipy.spatial import cKDTree
    except ImportError:
        row["kdtree_ms"] = None
    else:
        def kdtree():
            return cKDTree(x).query_pairs(model.dmax, output_type="ndarray")
        got = kdtree()
        ia, ib, _ = sensing._close_pairs(x, model.dmax)
        ours = {(min(a, b), max(a, b)) for a, b in zip(ia.tolist(), ib.tolist())}
        row["kdtree_same"] = ours == set(map(tuple, got.tolist()))
        row["kdtree_ms"] = median(time_calls(kdtree, budget_s=budget_s)) * 1e3
    return row


COLUMNS = [("n", "N", "d"), ("step", "after step", "d"), ("in_range", "in range per robot", ".0f"),
           ("deg", "deg", ".1f"), ("sense_ms", "sense ms (C)", ".2f"), ("numpy_ms", "sense ms (numpy)", ".2f"),
           ("numpy_over_c", "numpy / C", ".1f"), ("agree", "agree", ""), ("move_ms", "move ms", ".2f"),
           ("observe_ms", "observe ms", ".2f"), ("pack_ms", "pack scans ms", ".2f"),
           ("tick_ms", "tick ms", ".2f"), ("sweep_ms", "pairs: sweep ms", ".2f"),
           ("kdtree_ms", "pairs: cKDTree ms", ".2f"), ("others_cpu_pct", "others cpu %", ".0f")]


def rows(n: int, steps: list[int], budget_s: float = 1.0) -> list[dict]:
    log(f"tick_contracted: running scenarios/scale.toml with {n} robots in-process for {max(steps)} periods")
    positions, scenario = contracted(n, steps)
    out = []
    for k in steps:
        m0, c0, t0 = machine_cpu_seconds(), time.process_time(), time.monotonic()
        row = {**measure(positions[k], scenario, budget_s), "step": k}
        busy = (machine_cpu_seconds() - m0) - (time.process_time() - c0)
        row["others_cpu_pct"] = max(0.0, 100 * busy / (time.monotonic() - t0))
        out.append(row)
    return out


NOTES = ["observe = sense + localization fixes (WorldCore.observe, what the world calls each "
         "period); pack scans = msgpack of the round as world_server/scan_publishers.py packs it (no "
         "Zenoh put); tick = move + observe + pack, timed apart.",
         "numpy: the cone test this replaced (sensing.py without world_server/_cone), same "
         "positions; agree: the same visibility, bit for bit.",
         "cKDTree: scipy.spatial.cKDTree(x).query_pairs(dmax) beside the sort-and-sweep pair "
         "search sensing.py uses (both find the same pairs); only where scipy is importable."]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.tick_contracted", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robots", type=int, default=1000)
    p.add_argument("--steps", type=int, nargs="+", default=[40, 300])
    p.add_argument("--budget", type=float, default=1.0)
    p.add_argument("--markdown", action="store_true")
    a = p.parse_args(argv)
    before = load_note()
    result = rows(a.robots, a.steps, a.budget)
    print_table(f"World tick, contracted swarm: scenarios/scale.toml with {a.robots} robots "
                "(median ms per call)", result, COLUMNS, a.markdown,
                notes=NOTES + [f"before: {before}; after: {load_note()}"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
