"""One period's step for a follower (eq. 11 clamped by (1), (2)) and for the leader.

All steps are displacements in the robot's own frame, whose axes are parallel to the world's,
so a world direction (toward a waypoint) is the same vector locally. Lengths in world units
per period.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from robot_agent.constraints import Neighbours, clamp_step
from robot_agent.costs import Cost
from robot_agent.vec import Vector, as_vector, norm, scale, sub, zero


def gradient_step(cost: Cost, neighbours: Neighbours, gamma: float) -> Vector:
    """Eq. (11): x = -gamma * dJ/dx at x = 0 (the robot sits at its own origin)."""
    if not (math.isfinite(gamma) and gamma >= 0.0):
        raise ValueError(f"gamma: must be a finite number >= 0, got {gamma!r}")
    return scale(cost.gradient(neighbours), -gamma)


def follower_step(cost: Cost, neighbours: Neighbours, gamma: float, dm: float) -> Vector:
    """The Local Steering Strategy for a follower: eq. (11), shortened to satisfy (1) and (2)."""
    return clamp_step(gradient_step(cost, neighbours, gamma), neighbours, dm)


@dataclass(frozen=True, slots=True)
class LeaderPath:
    """The leader's trajectory as waypoints in world coordinates.

    ``step_length``: the most the leader asks to move per period (world units).
    ``tolerance``: a waypoint counts as reached once the leader's fix is within this distance.
    It must be > 0 (and should exceed the fix noise): with 0, reaching a waypoint would hinge
    on floating-point equality and the leader could creep toward it forever.
    """

    waypoints: tuple[Vector, ...]
    step_length: float
    tolerance: float

    def __post_init__(self) -> None:
        points = tuple(as_vector(p, f"waypoints[{i}]") for i, p in enumerate(self.waypoints))
        if not points:
            raise ValueError("waypoints: must hold at least one point")
        if len({len(p) for p in points}) != 1:
            raise ValueError("waypoints: all points must have the same dimension")
        object.__setattr__(self, "waypoints", points)
        for name in ("step_length", "tolerance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
            object.__setattr__(self, name, float(value))

    @property
    def dim(self) -> int:
        return len(self.waypoints[0])


def leader_step(path: LeaderPath, index: int, fix: Sequence[float], neighbours: Neighbours,
                dm: float) -> tuple[Vector, int]:
    """The leader's step this period and the index of the waypoint it now heads to.

    ``index`` is the waypoint the leader was heading to; every waypoint within ``tolerance``
    of ``fix`` (its own world position, possibly noisy) is passed, several in one call if
    they are close together. Past the last waypoint the leader stays put and the index is
    ``len(path.waypoints)``. Otherwise it asks for min(step_length, distance) toward the
    waypoint, shortened by the same clamp as followers: Theorem 1 needs the leader to obey
    (1) and (2) too, so it moves along its trajectory only as far as s_max allows.
    """
    desired, index = leader_target(path, index, fix)
    if index == len(path.waypoints):
        return desired, index
    return clamp_step(desired, neighbours, dm), index


def leader_target(path: LeaderPath, index: int, fix: Sequence[float]) -> tuple[Vector, int]:
    """The step the leader asks for before the clamp, and its waypoint index (see leader_step)."""
    count = len(path.waypoints)
    if not (isinstance(index, int) and 0 <= index <= count):
        raise ValueError(f"index: must be an integer in [0, {count}], got {index!r}")
    if len(fix) != path.dim:
        raise ValueError(f"fix: has {len(fix)} coordinates, the path has {path.dim}")
    while index < count and norm(sub(path.waypoints[index], fix)) <= path.tolerance:
        index += 1
    if index == count:
        return zero(path.dim), index
    to_waypoint = sub(path.waypoints[index], fix)
    distance = norm(to_waypoint)          # > tolerance > 0, so the direction exists
    return scale(to_waypoint, min(path.step_length, distance) / distance), index
