"""A stalled leader, and why: from ground truth, what bounds the leader's step.

The leader "makes no progress" while the path it has left to travel (from its true position to
its next waypoint, then along the rest of the path) shrinks by less than PROGRESS_EPS over the
last M periods, short of its goal. Its next waypoint is replayed on the true track (passed
within tolerance + fix_error, as WorldCore.leader_at_end judges the end): the leader itself used
its noisy fix, so near a waypoint the two can differ by a period or two.

Why: along the direction to that waypoint, recompute what stops a step from the record's
ground truth, as the leader's own clamp would with exact measurements
(robot_agent.constraints.max_step_length): for each linked neighbour, constraint (1)
(dm - |x_p|) / 2 if it lies behind the step, (2) u . x_q if ahead; also the world's contact
stops (a wall, another disk), and the path's own step length. The smallest names the cause,
and the neighbour's slot where there is one. A robot that clamps against its noisy scan, or
with the robust clamp, may be bounded a little more: the report says what the truth allows.

Used by `swarm check` (quietswarm/analysis/invariants.py) and the live progress line
(quietswarm/processes/launch.py); pure numpy and robot_agent, no IO.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from robot_agent.constraints import max_step_length
from world_server.contact import capsule_entry_time, check_walls, disk_entry_time

DEFAULT_PERIODS = 50        # M: no progress for this many periods is a stall
PROGRESS_EPS = 0.5          # world units of path: less than this in M periods is no progress


@dataclass(frozen=True)
class Bound:
    kind: str               # "(1)", "(2)", "wall", "disk", "step_length"
    length: float           # the longest step it allows along the way to the waypoint
    slot: int | None        # the neighbour (or the disk in the way), where there is one
    detail: str             # e.g. "behind, 28.90 away"

    def __str__(self) -> str:
        if self.kind == "step_length":
            return (f"nothing in the ground truth (its full step of {self.length:.3g} was free: "
                    f"what held it was in its own noisy scan)")
        who = f" against slot {self.slot}" if self.slot is not None else ""
        names = {"(1)": "constraint (1)", "(2)": "constraint (2)", "wall": "a wall",
                 "disk": "another disk"}
        return f"{names[self.kind]}{who} ({self.detail}): at most {self.length:.3g} a period"

    def short(self) -> str:
        """What bounds the step, in a few words (the live line, a table cell)."""
        who = f" vs slot {self.slot}" if self.slot is not None else ""
        names = {"(1)": "constraint (1)", "(2)": "constraint (2)", "wall": "a wall", "disk": "a disk",
                 "step_length": "its noisy scan"}
        return f"{names[self.kind]}{who}"


@dataclass(frozen=True)
class Stall:
    first_step: int         # the first step of M periods without progress
    last_step: int          # the last step still without progress
    remaining: float        # path left at last_step, world units
    waypoint: int           # the waypoint it was heading to (index into the path)
    bound: Bound            # what bounded its step at last_step

    @property
    def periods(self) -> int:
        return self.last_step - self.first_step

    def describe(self, leader: int) -> str:
        return (f"leader (slot {leader}) stalled over steps {self.first_step}..{self.last_step} "
                f"({self.periods} periods), {self.remaining:.3g} short of its goal, heading to "
                f"waypoint {self.waypoint}: its step is bounded by {self.bound}")


def binding_bound(positions: np.ndarray, links, leader: int, u: np.ndarray, dm: float,
                  diameter: float, walls: np.ndarray, step_length: float) -> Bound:
    """What bounds a step of the leader along unit ``u`` at one step's ground truth.
    positions (n, dim); links: (m, 2) pairs; walls (w, 2, 2)."""
    p = positions[leader]
    bounds = [Bound("step_length", float(step_length), None, "the path's own")]
    neighbours = {int(j) for i, j in np.asarray(links, dtype=int).reshape(-1, 2) if i == leader}
    neighbours |= {int(i) for i, j in np.asarray(links, dtype=int).reshape(-1, 2) if j == leader}
    if not neighbours:
        bounds.append(Bound("(1)", dm / 2, None, "no neighbour behind: dm/2"))
    for k in sorted(neighbours):
        x = positions[k] - p
        along, r = float(x @ u), float(np.linalg.norm(x))
        length = max_step_length(tuple(u), [tuple(x)], dm)
        if along > 0.0:
            kind, detail = ("(2)" if along < dm / 2 else "(1)"), f"ahead, u . x_q = {along:.3g}"
        else:
            kind, detail = "(1)", f"behind, {r:.4g} away: (dm - |x_p|)/2 = {(dm - r) / 2:.3g}"
        bounds.append(Bound(kind, length, k, detail))
    w = check_walls(walls, positions.shape[1])
    if len(w):
        radius = np.full(len(w), diameter / 2)
        t = capsule_entry_time(np.repeat(p[None], len(w), 0), np.repeat(u[None], len(w), 0),
                               w[:, 0], w[:, 1], radius)
        if np.isfinite(t).any():
            bounds.append(Bound("wall", max(0.0, float(t.min())), None,
                                f"wall {int(np.argmin(t))} of the record's list ahead"))
    others = [k for k in range(len(positions)) if k != leader]
    if others:
        rel = positions[others] - p
        t = disk_entry_time(rel, np.repeat(-u[None], len(others), 0), np.full(len(others), diameter))
        if np.isfinite(t).any():
            k = others[int(np.argmin(t))]
            bounds.append(Bound("disk", max(0.0, float(t.min())), k, "its disk in the way"))
    return min(bounds, key=lambda b: (b.length, b.kind != "(1)"))


class StallWatch:
    """Fed one step at a time (positions, links); says when the leader has stalled, and why."""

    def __init__(self, leader: int, waypoints, reach: float, dm: float, diameter: float,
                 walls, step_length: float, periods: int = DEFAULT_PERIODS):
        self.leader, self.dm, self.diameter = int(leader), float(dm), float(diameter)
        self.path = np.asarray(waypoints, dtype=float)
        self.reach, self.step_length, self.periods = float(reach), float(step_length), int(periods)
        self.walls = np.asarray(walls if walls is not None else [], dtype=float).reshape(-1, 2, 2)
        legs = np.linalg.norm(np.diff(self.path, axis=0), axis=1)
        self._after = np.concatenate([np.cumsum(legs[::-1])[::-1], [0.0]])   # path after each
        self.index = 0
        self.remaining: deque[float] = deque(maxlen=self.periods + 1)   # path left, last M + 1 steps
        self.current: Stall | None = None
        self.stalls: list[Stall] = []

    @staticmethod
    def of_scenario(scenario, periods: int = DEFAULT_PERIODS) -> StallWatch:
        """For a run of ``scenario`` (swarm_contract.scenario.Scenario) as it goes."""
        path, s = scenario.leader_path, scenario.sensing
        return StallWatch(scenario.robots.leader, path.waypoints, path.tolerance + s.fix_error,
                          s.dm, s.robot_diameter, [list(map(list, w)) for w in scenario.walls],
                          path.step_length, periods)

    @staticmethod
    def of_header(header: dict, periods: int = DEFAULT_PERIODS) -> StallWatch:
        scenario = header.get("scenario") or {}
        step = (scenario.get("leader_path") or {}).get("step_length", float(header["dm"]) / 2)
        reach = float(header.get("leader_tolerance", header["robot_diameter"])) + float(header.get("fix_error", 0.0))
        return StallWatch(int(header["leader"]), header["leader_path"], reach, float(header["dm"]),
                          float(header["robot_diameter"]), header.get("walls"), float(step), periods)

    def feed(self, step: int, positions: np.ndarray, links) -> Stall | None:
        """The stall in progress at this step (None if the leader is moving or at its end)."""
        p = np.asarray(positions, dtype=float)[self.leader]
        while self.index < len(self.path) and np.linalg.norm(self.path[self.index] - p) <= self.reach:
            self.index += 1
        if self.index == len(self.path):
            self.remaining.clear()
            self._close()
            return None
        to_go = self.path[self.index] - p
        self.remaining.append(float(np.linalg.norm(to_go)) + float(self._after[self.index]))
        if len(self.remaining) <= self.periods or self.remaining[0] - self.remaining[-1] >= PROGRESS_EPS:
            self._close()
            return None
        u = to_go / max(float(np.linalg.norm(to_go)), 1e-12)
        bound = binding_bound(np.asarray(positions, dtype=float), links, self.leader, u, self.dm,
                              self.diameter, self.walls, self.step_length)
        if self.current is not None:
            first = self.current.first_step
        elif self.stalls and self.stalls[-1].last_step >= step - self.periods:
            first = self.stalls.pop().first_step    # its window overlaps the last one: the same stall
        else:
            first = step - self.periods
        self.current = Stall(first, step, self.remaining[-1], self.index, bound)
        return self.current

    def _close(self) -> None:
        if self.current is not None:
            self.stalls.append(self.current)
            self.current = None

    def finish(self) -> list[Stall]:
        """Every stall of the run, the one still in progress included."""
        self._close()
        return list(self.stalls)


def leader_stalls(record, periods: int = DEFAULT_PERIODS) -> list[Stall]:
    """Every stall of the leader in a record (swarm_contract.record.Record)."""
    watch = StallWatch.of_header(record.header, periods)
    for entry in record.steps:
        watch.feed(int(entry["step"]), np.asarray(entry["positions"], dtype=float), entry["links"])
    return watch.finish()
