"""A CPU account of one answer, our robot beside the bare client, on the scans of a real run.

    python -m benchmarks.answer_cpu [--robots 300] [--steps 40] [--repeat 20]
        [--ours-total-ms X --bare-total-ms Y]

The in-process reference (quietswarm.simulate's parts: WorldCore, one Controller per slot) runs
`--steps` periods of scenarios/scale.toml at N robots, so the scans have the contracted
density; then each phase of an answer is timed over every slot's scan of the last period, on
this thread's CPU (time.thread_time), `--repeat` times:

    ours   the path our robots take: decode (the C reader, swarm_contract.wire.plain_scan),
           steering (robot_agent.fast_answer: the switch plan and the C step), encode (pack_command);
           beside it the Python path (decode_scan, Controller.decide: QUIETSWARM_PYTHON_ANSWER=1)
    bare   decode (msgpack.unpackb of the same scan bytes), encode (msgpack.packb of a command)

What an answer costs beyond those, in a real run, is Zenoh's and the kernel's: the scan's receipt,
the put, the thread wake-ups and hand-offs. Given each side's total CPU per answer measured in
one run (`--ours-total-ms`: `swarm timing`'s "CPU per answer"; `--bare-total-ms`: the bare
floor's "client cpu/answer"), the table shows that remainder too.
"""

from __future__ import annotations

import argparse
import sys
import time

from benchmarks.common import ROOT, print_table

SCENARIO = ROOT / "scenarios" / "scale.toml"


def scans_of_a_run(n: int, steps: int) -> tuple[list[bytes], list]:
    """Every slot's scan bytes after `steps` periods of the in-process reference, and the
    controllers that steered it (their state as the run left it)."""
    import numpy as np

    from quietswarm.simulation import _scan_bytes
    from robot_agent.controller import Controller
    from swarm_contract.scenario import load_scenario
    from swarm_contract.wire import decode_scan
    from world_server.ground_truth import WorldCore
    scenario = load_scenario(SCENARIO, robots=n)
    core = WorldCore(scenario)
    controllers = [Controller(scenario.robot_params(slot)) for slot in range(n)]
    walls = scenario.wall_spec()
    obs = core.observe()
    for k in range(1, steps + 1):
        moves = np.zeros_like(core.positions)
        for slot, controller in enumerate(controllers):
            moves[slot] = controller.decide(decode_scan(_scan_bytes(obs, slot, k - 1), scenario.dim, walls))
        core.move(moves)
        obs = core.observe()
    return [_scan_bytes(obs, slot, steps) for slot in range(n)], controllers


def account(n: int, steps: int, repeat: int) -> dict:
    import msgpack

    from robot_agent.fast_answer import FastAnswer
    from swarm_contract.wire import decode_scan, pack_command, plain_scan
    payloads, controllers = scans_of_a_run(n, steps)
    dim = controllers[0].params.dim
    walls = controllers[0].params.walls
    answers = n * repeat

    def per_answer_ms(work) -> float:
        t = time.thread_time()
        for _ in range(repeat):
            work()
        return 1e3 * (time.thread_time() - t) / answers

    scans = [decode_scan(p, dim, walls) for p in payloads]
    steps_out = [c.decide(s) for c, s in zip(controllers, scans)]
    encode = per_answer_ms(lambda: [pack_command(k, 123456789, 7, st, 1e-4, 1.0, 1.0)
                                    for k, st in enumerate(steps_out)])
    python = {"decode": per_answer_ms(lambda: [decode_scan(p, dim, walls) for p in payloads]),
              "steering": per_answer_ms(lambda: [c.decide(s) for c, s in zip(controllers, scans)]),
              "encode": encode}
    # The path each robot takes: read and step in C where its answers are plain (every follower of
    # scale.toml), the Python path where not (its leader).
    fast = [FastAnswer.of(c) for c in controllers]
    read = per_answer_ms(lambda: [plain_scan(p) if f is not None else decode_scan(p, dim, walls)
                                  for f, p in zip(fast, payloads)])
    whole = per_answer_ms(lambda: [f.answer(p, k, -1) if f is not None else c.decide(decode_scan(p, dim, walls))
                                   for k, (f, c, p) in enumerate(zip(fast, controllers, payloads))])
    ours = {"decode": read, "steering": whole - read, "encode": encode}
    unpack, pack = msgpack.unpackb, msgpack.packb
    bare = {"decode": per_answer_ms(lambda: [unpack(p) for p in payloads]),
            "steering": 0.0,
            "encode": per_answer_ms(lambda: [pack({"v": 2, "type": "cmd", "slot": k, "lease": 123456789,
                                                   "seq": 7, "step": [0.125, -0.25], "compute_s": 1e-5,
                                                   "heard_at": 0.0, "sent_at": 0.0}) for k in range(n)])}
    points = sorted(len(s.points) for s in scans)
    sizes = sorted(len(p) for p in payloads)
    return {"ours": ours, "python": python, "bare": bare, "points_p50": points[n // 2], "bytes_p50": sizes[n // 2]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.answer_cpu", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robots", type=int, default=300)
    p.add_argument("--steps", type=int, default=40, help="periods run first: the scans of a contracted swarm")
    p.add_argument("--repeat", type=int, default=20)
    p.add_argument("--ours-total-ms", type=float, help="our robots' CPU per answer in a run (swarm timing)")
    p.add_argument("--bare-total-ms", type=float, help="the bare clients' CPU per answer in the same run")
    p.add_argument("--markdown", action="store_true")
    a = p.parse_args(argv)
    r = account(a.robots, a.steps, a.repeat)
    rows = []
    for phase in ("decode", "steering", "encode"):
        rows.append({"phase": phase, "ours": r["ours"][phase], "python": r["python"][phase],
                     "bare": r["bare"][phase]})
    ours_in, bare_in = sum(r["ours"].values()), sum(r["bare"].values())
    rows.append({"phase": "in the answer's own code", "ours": ours_in, "python": sum(r["python"].values()),
                 "bare": bare_in})
    if a.ours_total_ms is not None and a.bare_total_ms is not None:
        rows.append({"phase": "Zenoh, kernel: receipt, put, wake-ups (the rest)",
                     "ours": a.ours_total_ms - ours_in, "bare": a.bare_total_ms - bare_in})
        rows.append({"phase": "total per answer (measured in a run)", "ours": a.ours_total_ms,
                     "bare": a.bare_total_ms})
    for row in rows:
        row["ratio"] = row["ours"] / row["bare"] if row["bare"] > 0 else float("nan")
    print_table(f"CPU per answer, ms ({a.robots} robots after {a.steps} periods: scans of {r['points_p50']} "
                f"points, {r['bytes_p50']} B at the median)", rows,
                [("phase", "phase", "s"), ("ours", "our robot ms", ".4f"),
                 ("python", "ours, Python path ms", ".4f"), ("bare", "bare client ms", ".4f"),
                 ("ratio", "ours / bare", ".2f")], a.markdown,
                notes=["on this thread's CPU (time.thread_time), in-process; the rest from the runs' /proc totals."])
    return 0


if __name__ == "__main__":
    sys.exit(main())
