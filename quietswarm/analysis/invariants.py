"""The one invariant checker: what every record of a correct run must satisfy.

Used by the tests, by `swarm check RECORD` and by the fault campaign. It reads only the record
(ground truth positions and links), never the world's internals, so it judges a run the way an
outside tool would. Each violation says what broke, at which step and between whom.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from quietswarm.analysis.formation import formation_measures
from quietswarm.analysis.processes import process_label, processes_line
from quietswarm.analysis.stall import DEFAULT_PERIODS, leader_stalls
from swarm_contract.record import Record
from world_server.connectivity import components
from world_server.motion import crosses_wall, overlapping_pairs, wall_clearance

# Floating-point slack: positions travel as float64, the world keeps a 1e-9 safety gap.
TOLERANCE = 1e-6
KEEP_PER_KIND = 5


@dataclass(frozen=True)
class Violation:
    kind: str       # connectivity, links, step_bound, overlap, wall, contiguity, joins, leader_end
    step: int | None
    message: str


@dataclass
class Report:
    n_robots: int
    steps_checked: int
    truncated: bool
    counts: Counter = field(default_factory=Counter)
    examples: list[Violation] = field(default_factory=list)
    measures: dict = field(default_factory=dict)
    processes: str = ""     # which processes held the slots, on which hosts (processes_line)

    @property
    def ok(self) -> bool:
        return not self.counts

    def add(self, v: Violation) -> None:
        if self.counts[v.kind] < KEEP_PER_KIND:
            self.examples.append(v)
        self.counts[v.kind] += 1


def check_record(record: Record, require_leader_end: bool = False,
                 require_all_joined: bool = True, stall_periods: int = DEFAULT_PERIODS) -> Report:
    """``stall_periods``: M, the periods without progress short of its goal that make a leader
    stalled (reported with its cause, quietswarm.analysis.stall; a stall is no violation)."""
    h = record.header
    n, dm, d = record.n_robots, float(h["dm"]), float(h["robot_diameter"])
    walls = np.array(h.get("walls") or [], dtype=float).reshape(-1, 2, 2)
    report = Report(n, len(record.steps), record.truncated)
    if not record.steps:
        report.add(Violation("contiguity", None, "the record holds no step at all"))
        return report
    positions = record.positions()                        # (T, n, dim)
    numbers = [s["step"] for s in record.steps]
    if numbers != list(range(len(numbers))):
        first = next(i for i, k in enumerate(numbers) if k != i)
        report.add(Violation("contiguity", first,
                             f"steps are not 0, 1, 2, ...: entry {first} is step {numbers[first]}"))
    _check_joins(record, report, require_all_joined)
    report.processes = processes_line(record)
    link_counts = []
    for k, entry in enumerate(record.steps):
        links = entry["links"]
        link_counts.append(len(links))
        parts = components(n, links)
        if len(parts) > 1:
            report.add(Violation("connectivity", k, f"link graph split into {len(parts)} groups; "
                                 f"the smallest is slots {parts[-1][:8]}"))
        if len(links) < n - 1:
            report.add(Violation("links", k, f"{len(links)} links < N-1 = {n - 1}"))
        clash = overlapping_pairs(positions[k], d, TOLERANCE)
        for i, j in clash[:1]:
            gap = np.linalg.norm(positions[k, i] - positions[k, j])
            report.add(Violation("overlap", k, f"slots {i} and {j} overlap: centres {gap:.6g} apart < diameter {d}"))
    moves = np.linalg.norm(np.diff(positions, axis=0), axis=2)     # (T-1, n)
    # Each command moves a body at most dm/2. Free running, a body may take several commands
    # in one recorded period (the step's `moves`): its bound is that many times dm/2.
    commands = np.array([np.maximum(1, s.get("moves") or np.ones(n)) for s in record.steps[1:]],
                        dtype=float).reshape(moves.shape)
    for k, i in zip(*np.nonzero(moves > commands * dm / 2 + TOLERANCE)):
        bound = (f"{commands[k, i]:g} x dm/2 = {commands[k, i] * dm / 2:.6g}" if commands[k, i] > 1
                 else f"dm/2 = {dm / 2:.6g}")
        report.add(Violation("step_bound", int(k) + 1, f"slot {i} moved {moves[k, i]:.6g} > {bound}"))
    min_clearance = None
    if len(walls):
        clearances = np.array([wall_clearance(p, walls) for p in positions])   # (T, n)
        min_clearance = float(clearances.min())
        for k, i in zip(*np.nonzero(clearances < d / 2 - TOLERANCE)):
            report.add(Violation("wall", int(k), f"slot {i} is {clearances[k, i]:.6g} from a wall < radius {d / 2}"))
        for k in range(1, len(positions)):
            for i in np.flatnonzero(crosses_wall(positions[k - 1], positions[k], walls)):
                report.add(Violation("wall", k, f"slot {i} crossed a wall"))
    leader = int(h["leader"])
    end = np.array(h["leader_path"][-1], dtype=float)
    # within the path's tolerance of the last waypoint as the leader's own noisy fix saw it
    reach = float(h.get("leader_tolerance", d)) + float(h.get("fix_error", 0.0))
    near = np.linalg.norm(positions[:, leader] - end, axis=1) <= reach
    leader_end = int(np.argmax(near)) if near.any() else None
    if require_leader_end and leader_end is None:
        report.add(Violation("leader_end", None, f"the leader (slot {leader}) never came within "
                             f"{reach:g} of its last waypoint {end.tolist()}; "
                             f"closest {np.linalg.norm(positions[:, leader] - end, axis=1).min():.3g}"))
    report.measures.update(
        formation=formation_measures(record),
        links_min=min(link_counts), links_max=max(link_counts),
        max_step=float(moves.max()) if moves.size else 0.0, step_bound=dm / 2,
        min_wall_clearance=min_clearance, leader_reached_end_step=leader_end,
        leader_stalls=[s.describe(leader) for s in leader_stalls(record, stall_periods)])
    return report


def _check_joins(record: Record, report: Report, require_all_joined: bool) -> None:
    world_pid = record.header.get("world_pid")
    world_host = record.header.get("world_host")    # absent from older records: pid alone
    # One process holds one slot at a time: it may join again once it has left (a robot that
    # lost its slot, say paused past Zenoh's lease, rejoins), never while it holds one.
    events = sorted([(float(j.get("t", 0.0)), 1, j) for j in record.joins] +
                    [(float(e.get("t", 0.0)), 0, e) for e in record.events.get("leave", [])],
                    key=lambda x: (x[0], x[1]))
    holding: dict[tuple, object] = {}     # (host, pid) -> the slot it holds, as recorded
    for _, is_join, e in events:
        key = (e.get("host"), e.get("pid"))
        if not is_join:
            if holding.get(key) == e.get("slot"):
                del holding[key]
            continue
        if e.get("pid") == world_pid and world_host in (None, e.get("host")):
            report.add(Violation("joins", None, f"slot {e.get('slot')} joined from the world's own process "
                                 f"({process_label(e)})"))
        if key in holding:
            report.add(Violation("joins", None,
                                 f"slots {holding[key]} and {e.get('slot')} held at once by one process "
                                 f"({process_label(e)})"))
        holding[key] = e.get("slot")
    slots = {j.get("slot") for j in record.joins}
    if require_all_joined and len(slots) < record.n_robots:
        missing = sorted(set(range(record.n_robots)) - slots)
        report.add(Violation("joins", None, f"no robot process ever joined slots {missing[:8]}"))


def format_report(report: Report) -> str:
    m = report.measures
    head = "OK" if report.ok else "FAILED"
    lines = [f"{head}: {report.steps_checked} steps of {report.n_robots} robots checked"
             + (" (record cut short: read up to its last whole entry)" if report.truncated else "")]
    if m:
        lines.append(f"links min {m['links_min']} max {m['links_max']} (N-1 = {report.n_robots - 1}); "
                     f"largest step {m['max_step']:.4g} (bound dm/2 = {m['step_bound']:.4g})")
        if m.get("min_wall_clearance") is not None:
            lines.append(f"closest approach to a wall: {m['min_wall_clearance']:.4g} (centre to wall)")
        reached = m.get("leader_reached_end_step")
        lines.append("leader reached its last waypoint at step " + str(reached) if reached is not None
                     else "leader did not reach its last waypoint")
        stalls = m.get("leader_stalls") or []
        for text in stalls[:KEEP_PER_KIND]:
            lines.append(text)
        if len(stalls) > KEEP_PER_KIND:
            lines.append(f"... and {len(stalls) - KEEP_PER_KIND} more stalls of the leader")
        lines += format_formation(m.get("formation") or {})
    if report.processes:
        lines.append(report.processes)
    for kind, count in sorted(report.counts.items()):
        lines.append(f"{kind}: {count} violation(s)")
    for v in report.examples:
        where = f"step {v.step}" if v.step is not None else "record"
        lines.append(f"  {v.kind} at {where}: {v.message}")
    return "\n".join(lines)


def format_formation(f: dict) -> list[str]:
    lines = []
    for p in f.get("line_phases", []):
        formed = (f"formed at step {p['formed_step']} ({p['steps_to_form']} steps after the first switch)"
                  if p["formed_step"] is not None else f"never within {f['line_tolerance']:.3g}")
        lines.append(f"line {p['cost']}: steps {p['all_switched_step']}..{p['end_step']}, {formed}; "
                     f"spread across min {p['spread_min']:.3g}, median {p['spread_median']:.3g}")
    if "v_angle_deg" in f:
        lines.append(f"V formation at the end: {f['v_angle_deg']:.1f} degrees between arms {' and '.join(f['v_arms'])}")
    return lines
