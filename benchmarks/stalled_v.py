"""The stalled V of docs/autonomous.md: scenarios/stalled_v.toml (15 robots in the paper's
120-degree V) over seeds, three ways side by side, each in-process with quietswarm.simulate:

- "paper": the file as it is (robot a: the nearest neighbour with x_a . e_l >= 0);
- "cone 25": both arms' line costs with ahead_deg = 25 (robot a within 25 deg of e_l): no two
  robots of the two arms can then be each other's robot a (docs/autonomous.md says why);
- "autonomous": no pre-loaded switch, [rangefinder] and [autonomous] with their defaults.

Per seed: the step the leader reached its end, or its first stall of STALL_PERIODS periods and
what bounded its step there (quietswarm.analysis.stall). A run ends at its step cap, at the
leader's end, or STALL_PERIODS periods into a stall.

    nice -n 10 .venv/bin/python -m benchmarks.stalled_v --seeds 10
"""

from __future__ import annotations

import argparse
import copy
import sys
import tomllib

import numpy as np

from benchmarks.common import ROOT
from quietswarm.analysis.stall import StallWatch
from quietswarm.simulation import simulate
from swarm_contract.scenario import parse_scenario

SCENARIO = ROOT / "scenarios" / "stalled_v.toml"
STALL_PERIODS = 400
WAYS = ("paper", "cone 25", "autonomous")


def variant(raw: dict, way: str) -> dict:
    raw = copy.deepcopy(raw)
    if way == "cone 25":
        for cost in raw["costs"].values():
            if cost["kind"] == "line":
                cost["ahead_deg"] = 25.0
    elif way == "autonomous":
        for group in raw["groups"]:
            group.pop("switches", None)
        raw["rangefinder"], raw["autonomous"] = {}, {}
    return raw


def run(way: str, seed: int) -> dict:
    scenario = parse_scenario(variant(tomllib.loads(SCENARIO.read_text()), way), seed=seed)
    leader, goal = scenario.robots.leader, np.array(scenario.leader_path.waypoints[-1])
    reach = scenario.leader_path.tolerance + scenario.sensing.fix_error
    watch = StallWatch.of_scenario(scenario, STALL_PERIODS)

    def stop(k, positions, pairs) -> bool:
        if np.linalg.norm(positions[leader] - goal) <= reach:
            return True
        return watch.feed(k, positions, pairs) is not None

    result = simulate(scenario, stop=stop)
    stalls = watch.finish()
    return {"way": way, "seed": seed, "reached": result.leader_reached_step,
            "links_min": int(result.link_counts.min()),
            "stall": stalls[0] if stalls else None, "leader": leader}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=10)
    args = p.parse_args(argv)
    print("| seed | " + " | ".join(WAYS) + " |")
    print("| ---: | " + " | ".join("---" for _ in WAYS) + " |")
    reached = dict.fromkeys(WAYS, 0)
    for seed in range(args.seeds):
        cells = []
        for way in WAYS:
            r = run(way, seed)
            if r["reached"] is not None:
                reached[way] += 1
                cells.append(f"at its end, step {r['reached']} (links min {r['links_min']})")
            else:
                s = r["stall"]
                cells.append(f"stalled from step {s.first_step}: {s.bound.short()}, "
                             f"{s.remaining:.0f} short")
        print(f"| {seed} | " + " | ".join(cells) + " |", flush=True)
    print("| leader at its end | " + " | ".join(f"{reached[w]} of {args.seeds}" for w in WAYS) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
