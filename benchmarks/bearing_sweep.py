"""What the paper does not show: links and contacts as the bearing error grows (0, 6, 12, 24 deg).

Runs the in-process reference (`quietswarm.simulate`: the same WorldCore and Controller as the
distributed run, and bit for bit what a `--lockstep` run over Zenoh gives; tests check that) of
a scenario for several seeds per bearing error, and counts from ground truth: the fewest links,
links broken by range (what Theorem 1 forbids; a 12 deg error can move a neighbour sideways by
r sin 12 deg, about 6 units at r = 30), steps with a disconnected group, disk-disk contacts and
wall contacts (the world stops disks at contact: counted as steps where a pair touches).

    python -m benchmarks.bearing_sweep [SCENARIO] [--seeds 5] [--angles 0 6 12 24]
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

import numpy as np

from quietswarm.analysis.linkstats import link_stats_of
from quietswarm.simulation import simulate
from swarm_contract.scenario import parse_scenario
from world_server.motion import overlapping_pairs, wall_clearance
from world_server.placement import walls_array

ROOT = Path(__file__).resolve().parent.parent
CONTACT = 1e-6


def one(raw: dict, angle: float, seed: int) -> dict:
    raw = {**raw, "sensing": {**raw.get("sensing", {}), "angle_error_deg": angle},
           "run": {**raw.get("run", {}), "seed": seed}}
    scenario = parse_scenario(raw)
    result = simulate(scenario)
    stats = link_stats_of(result.positions, result.pairs, scenario.sensing.dmax)
    d = scenario.sensing.robot_diameter
    disk_contacts = sum(len(overlapping_pairs(p, d, -CONTACT)) for p in result.positions)
    walls = walls_array(scenario)
    wall_contacts = (int(sum(np.sum(wall_clearance(p, walls) < d / 2 + CONTACT) for p in result.positions))
                     if len(walls) else 0)
    return {"links_min": stats.links_min, "range_breaks": stats.range_breaks,
            "disconnected": stats.disconnected_steps, "disk_contacts": disk_contacts,
            "wall_contacts": wall_contacts, "reached": result.leader_reached_step is not None}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios" / "paper_corridor.toml"))
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--angles", type=float, nargs="+", default=[0, 6, 12, 24])
    a = p.parse_args()
    raw = tomllib.loads(Path(a.scenario).read_text())
    print(f"{Path(a.scenario).name}, seeds 0..{a.seeds - 1}, in-process reference (= lockstep)\n")
    print("| bearing error | min links | range breaks | disconnected steps | disk contacts (pair-steps) "
          "| wall contacts (robot-steps) | leader reached end |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for angle in a.angles:
        runs = [one(raw, angle, s) for s in range(a.seeds)]
        print(f"| {angle:g} deg | {min(r['links_min'] for r in runs)} | {sum(r['range_breaks'] for r in runs)} | "
              f"{sum(r['disconnected'] for r in runs)} | {sum(r['disk_contacts'] for r in runs)} | "
              f"{sum(r['wall_contacts'] for r in runs)} | {sum(r['reached'] for r in runs)} of {len(runs)} |",
              flush=True)


if __name__ == "__main__":
    main()
