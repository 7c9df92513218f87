"""The corridor study: every map family x seeds x switching modes, each run in-process with
``quietswarm.simulate`` (bit for bit a ``--lockstep`` run over Zenoh), measured from ground
truth, and the table docs/autonomous.md shows (benchmarks/autonomous_study.py writes it).

    rows = run_study(FAMILIES, range(20), MODES, workers=2, sizes=(5, 10, 20, 40))
    print(markdown_table(summarize(rows)))

Per run (``measure``): the leader reached its end; disconnected steps (the link graph split:
must be 0); the fewest links; wall contacts (robot-periods a disk touched a wall: the world
stops it there, without sliding); disk contacts (pair-periods two disks touched); the periods
until the whole group had passed the last exit (every centre at least D beyond the half-plane
across the exit); how often followers changed cost (switches); the closest approach of a centre
to a wall (D / 2 is contact).

A run ends at its scenario's step cap (3 x the path at the leader's speed), or earlier once
nothing is left to measure: the leader is at its end and the whole group has passed, or the
leader has made no progress for STALL_PERIODS periods (quietswarm.analysis.stall: it then
counts as not reached, with the cause of its stall).
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass

import numpy as np

from quietswarm.analysis.stall import Stall, StallWatch
from quietswarm.maps.generator import ALL_MODES, D, FAMILIES, MODES, CorridorMap, corridor_map
from quietswarm.simulation import SimulationResult, simulate
from swarm_contract.scenario import Scenario
from world_server.connectivity import disconnected_steps
from world_server.motion import overlapping_pairs, wall_clearance

CONTACT = 1e-6      # touching: within this of contact (the world stops disks 1e-9 short)
STALL_PERIODS = 400  # no progress for this long (16 s at dt 0.04): the run is over


@dataclass(frozen=True)
class RunMeasure:
    family: str
    seed: int
    mode: str
    reached: bool
    reached_step: int | None
    disconnected_steps: int
    links_min: int
    wall_contacts: int
    disk_contacts: int
    passed_step: int | None
    switches: int
    steps: int
    stall: str = ""         # why the leader stopped for good, where it did
    size: int = 10          # robots in the group
    wall_closest: float = float("inf")  # the closest any centre came to a wall


class _Stopper:
    """simulate's ``stop``: True once the leader is at its end and the group has passed the
    last exit, or once the leader has stalled for STALL_PERIODS periods."""

    def __init__(self, m: CorridorMap, scenario: Scenario):
        self.watch = StallWatch.of_scenario(scenario, STALL_PERIODS)
        self.leader, self.goal, self.reach = self.watch.leader, self.watch.path[-1], self.watch.reach
        self.exit_point, self.axis = (np.array(v, dtype=float) for v in m.last_exit)
        self.reached = False
        self.stall: Stall | None = None

    def __call__(self, k: int, positions: np.ndarray, pairs: np.ndarray) -> bool:
        self.reached = self.reached or bool(np.linalg.norm(positions[self.leader] - self.goal) <= self.reach)
        stall = self.watch.feed(k, positions, pairs)
        if stall is not None:
            self.stall = stall
            return True
        return self.reached and bool(((positions - self.exit_point) @ self.axis >= D).all())


def measure(m: CorridorMap, mode: str, result: SimulationResult, stall: str = "") -> RunMeasure:
    positions = result.positions                        # (T, n, 2)
    n = positions.shape[1]
    walls = np.array(m.walls(), dtype=float)
    disconnected = disconnected_steps(n, result.pairs)
    clearances = [wall_clearance(p, walls) for p in positions]
    wall_contacts = int(sum(np.count_nonzero(c < D / 2 + CONTACT) for c in clearances))
    disk_contacts = int(sum(len(overlapping_pairs(p, D, -CONTACT)) for p in positions))
    exit_point, axis = m.last_exit
    beyond = (positions - np.array(exit_point)) @ np.array(axis) >= D       # (T, n)
    everyone = np.flatnonzero(beyond.all(axis=1))
    names = result.cost_names or []
    switches = sum(1 for a, b in zip(names, names[1:]) for x, y in zip(a, b) if x != y)
    return RunMeasure(m.family, m.seed, mode, result.leader_reached_step is not None,
                      result.leader_reached_step, disconnected, int(result.link_counts.min()),
                      wall_contacts, disk_contacts, int(everyone[0]) if len(everyone) else None,
                      switches, len(positions) - 1, stall, n, float(min(c.min() for c in clearances)))


def run_map(family: str, seed: int, mode: str, keep: bool = False, size: int = 10):
    """One run: its RunMeasure, and with ``keep`` also (positions, cost names)."""
    m = corridor_map(family, seed, size)
    scenario = m.scenario(mode)
    stopper = _Stopper(m, scenario)
    result = simulate(scenario, stop=stopper)
    stall = "" if stopper.stall is None else stopper.stall.describe(stopper.leader)
    out = measure(m, mode, result, stall)
    return (out, result.positions, result.cost_names) if keep else out


def _run(job: tuple[str, int, str, int]) -> RunMeasure:
    family, seed, mode, size = job
    return run_map(family, seed, mode, size=size)


def run_study(families=FAMILIES, seeds=range(20), modes=MODES, workers: int | None = None,
              progress=None, executor=None, sizes=(10,)) -> list[RunMeasure]:
    """Every (family, size, seed, mode), in ``workers`` processes (default: the CPU count), or
    through ``executor`` (quietswarm.cluster: one run per Dask worker). The rows come in job order
    wherever they ran, each the same bytes: every run is in-process and seeded."""
    jobs = [(f, s, m, n) for n in sizes for f in families for s in seeds for m in modes]
    workers = workers or os.cpu_count() or 1
    rows = []
    if executor is not None:
        placed: dict[int, RunMeasure] = {}
        for done in executor.run(_run, jobs):
            placed[done.index] = done.value
            if progress:
                progress(len(placed), len(jobs), done.value)
        return [placed[i] for i in range(len(jobs))]
    if workers == 1:
        for job in jobs:
            rows.append(_run(job))
            if progress:
                progress(len(rows), len(jobs), rows[-1])
        return rows
    with ProcessPoolExecutor(workers) as pool:
        for row in pool.map(_run, jobs, chunksize=1):
            rows.append(row)
            if progress:
                progress(len(rows), len(jobs), row)
    return rows


def summarize(rows: list[RunMeasure], size: int | None = None) -> list[dict]:
    """One entry per (family, mode), in FAMILIES and MODES order (of one group ``size``; default
    the rows of size 10, else of every size)."""
    out = []
    if size is None and any(r.size == 10 for r in rows):
        size = 10
    rows = [r for r in rows if size is None or r.size == size]
    for family in [f for f in FAMILIES if any(r.family == f for r in rows)]:
        for mode in [m for m in ALL_MODES if any(r.mode == m for r in rows)]:
            group = [r for r in rows if r.family == family and r.mode == mode]
            if not group:
                continue
            passed = [r.passed_step for r in group if r.passed_step is not None]
            out.append({
                "family": family, "mode": mode, "runs": len(group),
                "reached_pct": 100.0 * sum(r.reached for r in group) / len(group),
                "disconnected_steps": sum(r.disconnected_steps for r in group),
                "links_min": min(r.links_min for r in group),
                "wall_contacts_mean": float(np.mean([r.wall_contacts for r in group])),
                "wall_contact_runs": sum(r.wall_contacts > 0 for r in group),
                "disk_contacts_mean": float(np.mean([r.disk_contacts for r in group])),
                "passed_pct": 100.0 * len(passed) / len(group),
                "passed_median": float(np.median(passed)) if passed else None,
                "switches_mean": float(np.mean([r.switches for r in group])),
            })
    return out


def summarize_sizes(rows: list[RunMeasure]) -> list[dict]:
    """One entry per (family, size): per mode the share with the leader at its end, the
    disconnected steps summed, and the closest wall approach."""
    out = []
    for family in [f for f in FAMILIES if any(r.family == f for r in rows)]:
        for size in sorted({r.size for r in rows if r.family == family}):
            entry: dict = {"family": family, "size": size}
            for mode in ALL_MODES:
                group = [r for r in rows if r.family == family and r.size == size and r.mode == mode]
                if group:
                    entry[mode] = {"runs": len(group), "reached": sum(r.reached for r in group),
                                   "disconnected_steps": sum(r.disconnected_steps for r in group),
                                   "wall_closest": min(r.wall_closest for r in group)}
            out.append(entry)
    return out


def size_table(summary: list[dict]) -> str:
    """The size x family table: per mode, leader at its end (runs), disconnected steps, and the
    closest a centre came to a wall (contact at D / 2 = 0.75)."""
    modes = [m for m in ALL_MODES if any(m in e for e in summary)]
    head = ["| map | robots |"] + [f" {m}: leader at end | disc. | closest wall |" for m in modes]
    lines = ["".join(head), "| --- | ---: |" + " ---: | ---: | ---: |" * len(modes)]
    for e in summary:
        cells = [f"| {e['family']} | {e['size']} |"]
        for mode in modes:
            c = e.get(mode)
            cells.append(" - | - | - |" if c is None else
                         f" {c['reached']}/{c['runs']} | {c['disconnected_steps']} | {c['wall_closest']:.2f} |")
        lines.append("".join(cells))
    return "\n".join(lines)


def markdown_table(summary: list[dict]) -> str:
    head = ("| map | switching | runs | leader at end | disconnected steps | links min | "
            "wall contacts (mean; runs with any) | disk contacts (mean) | whole group passed | "
            "periods to pass (median) | switches per run |")
    lines = [head, "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for s in summary:
        median = "-" if s["passed_median"] is None else f"{s['passed_median']:.0f}"
        lines.append(f"| {s['family']} | {s['mode']} | {s['runs']} | {s['reached_pct']:.0f} % | "
                     f"{s['disconnected_steps']} | {s['links_min']} | "
                     f"{s['wall_contacts_mean']:.1f}; {s['wall_contact_runs']} | "
                     f"{s['disk_contacts_mean']:.1f} | {s['passed_pct']:.0f} % | {median} | "
                     f"{s['switches_mean']:.1f} |")
    return "\n".join(lines)


def rows_as_dicts(rows: list[RunMeasure]) -> list[dict]:
    return [asdict(r) for r in rows]
