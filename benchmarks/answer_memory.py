"""A robot's memory over an hour of answers, in one process: the scans a robot of a soak-like
swarm really gets, answered 36,000 times (an hour at Δt = 100 ms) by one Responder.

    python -m benchmarks.answer_memory                     # 300 robots, 1,500 periods, 36,000 answers
    python -m benchmarks.answer_memory --scans 12000 --markdown

First the world core and one Controller per slot run --steps periods in-process (the reference run's
loop, scenarios/scale.toml at --robots), keeping the scan payloads of one slot; then a Responder
(rehearsed, as a robot's is) answers them in turn, round and round, into a publisher that
publishes nothing. Every --every answers it prints this process's private memory (USS,
smaps_rollup), pymalloc's blocks in use and the tuples held on CPython's free lists. It does
this twice, each after a full collection (which empties the free lists): as the code decodes
scans today, and with each scan's tuple of points rebuilt from a generator, as it was built
until the soak found it (docs/performance.md, "Robots' memory over an hour").
"""

from __future__ import annotations

import argparse
import gc
import re
import sys

import numpy as np

import swarm_contract.wire as wire
from benchmarks.common import load_note, log, print_table
from robot_agent.responder import Responder, _Discard, rehearse
from robot_agent.controller import Controller
from robot_agent.memtrace import free_lists, uss_kb
from swarm_runtime.drop_counter import DropCounter
from swarm_contract.scenario import load_scenario
from world_server.ground_truth import WorldCore


def soak_scans(robots: int, steps: int, slot: int) -> tuple[list[list], list[list]]:
    """(points, fix) of `slot`'s scans over `steps` periods of a reference run."""
    scenario = load_scenario("scenarios/scale.toml", robots=robots, dt_s=0.1, steps=steps)
    core = WorldCore(scenario)
    controllers = [Controller(scenario.robot_params(s)) for s in range(core.n)]
    points, fixes = [], []
    obs = core.observe()
    for seq in range(steps):
        moves = np.zeros_like(core.positions)
        for s, controller in enumerate(controllers):
            payload = wire.pack_scan(s, seq, 0.1 * seq, obs.scans[s].tolist(), obs.fixes[s].tolist())
            moves[s] = controller.decide(wire.decode_scan(payload, scenario.dim))
        points.append(obs.scans[slot].tolist())
        fixes.append(obs.fixes[slot].tolist())
        core.move(moves)
        obs = core.observe()
    return points, fixes


def free_tuples() -> int:
    """Tuples on CPython's free lists, all sizes."""
    return sum(int(line.split()[0]) for line in free_lists() if re.search(r"\d+-sized PyTupleObjects", line))


def answer_all(params, slot: int, points: list, fixes: list, scans: int, every: int) -> list[dict]:
    gc.collect()
    rehearse(params, slot, 1)
    responder = Responder(Controller(params), _Discard(), slot, 1, params.dim, DropCounter("bench"))
    rows = []
    for seq in range(scans + 1):
        if seq % every == 0:
            rows.append({"scans": seq, "uss_kb": uss_kb(), "blocks": sys.getallocatedblocks(),
                         "free_tuples": free_tuples()})
        if seq == scans:
            break
        k = seq % len(points)
        scan = responder.check(wire.pack_scan(slot, seq, 0.1 * seq, points[k], fixes[k]))
        assert scan is not None             # well formed, ours and newer: every one is answered
        responder.answer(scan, 0.0, 0.0)
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robots", type=int, default=300)
    p.add_argument("--steps", type=int, default=1500, help="periods of the reference run whose scans are kept")
    p.add_argument("--slot", type=int, help="whose scans (default: the middle slot)")
    p.add_argument("--scans", type=int, default=36000, help="answers (36,000: an hour at 100 ms)")
    p.add_argument("--every", type=int, default=6000)
    p.add_argument("--markdown", action="store_true")
    a = p.parse_args(argv)
    slot = a.robots // 2 if a.slot is None else a.slot
    log(f"answer_memory: {a.steps} periods of {a.robots} robots in-process ({load_note()})")
    points, fixes = soak_scans(a.robots, a.steps, slot)
    sizes = np.array([len(x) for x in points])
    params = load_scenario("scenarios/scale.toml", robots=a.robots).robot_params(slot)
    log(f"answering {a.scans} scans of slot {slot} ({sizes.min()}-{sizes.max()} points, median "
        f"{np.median(sizes):g}), as decoded today, then with tuples from a generator")
    today = answer_all(params, slot, points, fixes, a.scans, a.every)
    decode = wire._points
    wire._points = lambda value, dim: tuple(p for p in decode(value, dim))    # as it was built
    try:
        before = answer_all(params, slot, points, fixes, a.scans, a.every)
    finally:
        wire._points = decode
    rows = [{"scans": t["scans"], "uss": t["uss_kb"], "blocks": t["blocks"], "free": t["free_tuples"],
             "uss_gen": b["uss_kb"], "blocks_gen": b["blocks"], "free_gen": b["free_tuples"]}
            for t, b in zip(today, before)]
    grew = lambda rs, key: rs[-1][key] - rs[1][key]
    print_table(f"One Responder answering slot {slot}'s scans of a {a.robots}-robot reference run "
                f"({load_note()})", rows,
                [("scans", "answers", "d"), ("uss", "USS kB", "d"), ("blocks", "blocks", "d"),
                 ("free", "free tuples", "d"), ("uss_gen", "USS kB, generator", "d"),
                 ("blocks_gen", "blocks, generator", "d"), ("free_gen", "free tuples, generator", "d")],
                a.markdown,
                notes=[f"From answer {a.every} (warm-up: the free lists of 2-tuples fill first) to "
                       f"{a.scans}: today {grew(today, 'uss_kb'):+d} kB USS, {grew(today, 'blocks'):+d} blocks; "
                       f"with tuples from a generator {grew(before, 'uss_kb'):+d} kB, "
                       f"{grew(before, 'blocks'):+d} blocks."])
    return 0


if __name__ == "__main__":
    sys.exit(main())
