"""The pre-loaded switch plan (section IV, V): where each robot changes its cost function.

"The group is pre-loaded with the locations where the cost function will be switched." A
robot decides with its own localisation ``fix`` (world coordinates, world units, possibly
noisy), used only for this decision and the leader's path, never for steering. Robots do not
talk, so each one switches on its own, and the group is mid-switch for a while.

Rules, all pure functions of (plan, next_index, fix):
- switches fire strictly in plan order, and each fires at most once (next_index only grows);
- at most ONE switch per call, i.e. per period: a robot that starts past several triggers
  walks through them over consecutive periods, so every switch shows up in the record
  instead of some being skipped silently.
Cost names are plain strings; what they mean is decided by whoever builds the costs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from robot_agent.vec import Vector, as_vector, dot, norm, sub


@dataclass(frozen=True, slots=True)
class HalfPlane:
    """Fires when (fix - point) . normal >= 0: ``normal`` points into the firing side."""

    point: Vector
    normal: Vector

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", as_vector(self.point, "point"))
        object.__setattr__(self, "normal", as_vector(self.normal, "normal"))
        if len(self.point) != len(self.normal):
            raise ValueError("normal: must have as many coordinates as point")
        if not any(self.normal):
            # a zero normal would fire everywhere, which is never what a plan means
            raise ValueError("normal: must not be the zero vector")

    def contains(self, fix: Sequence[float]) -> bool:
        return dot(sub(fix, self.point), self.normal) >= 0.0


@dataclass(frozen=True, slots=True)
class Disk:
    """Fires when |fix - center| <= radius (a ball in 3-D)."""

    center: Vector
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", as_vector(self.center, "center"))
        if not (math.isfinite(self.radius) and self.radius >= 0.0):
            raise ValueError(f"radius: must be a finite number >= 0, got {self.radius!r}")
        object.__setattr__(self, "radius", float(self.radius))

    def contains(self, fix: Sequence[float]) -> bool:
        return norm(sub(fix, self.center)) <= self.radius


Trigger = HalfPlane | Disk


@dataclass(frozen=True, slots=True)
class SwitchPlan:
    """Start with cost ``initial``; switch to each later cost when its trigger fires, in order."""

    initial: str
    switches: tuple[tuple[Trigger, str], ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.initial, str) or not self.initial:
            raise ValueError(f"initial: must be a non-empty cost name, got {self.initial!r}")
        switches = tuple((trigger, name) for trigger, name in self.switches)
        for i, (trigger, name) in enumerate(switches):
            if not isinstance(name, str) or not name:
                raise ValueError(f"switches[{i}]: cost must be a non-empty name, got {name!r}")
            if not isinstance(trigger, (HalfPlane, Disk)):
                raise ValueError(f"switches[{i}]: trigger must be a HalfPlane or a Disk, "
                                 f"got {type(trigger).__name__}")
        object.__setattr__(self, "switches", switches)


def _check_index(plan: SwitchPlan, next_index: int) -> None:
    if not (isinstance(next_index, int) and 0 <= next_index <= len(plan.switches)):
        raise ValueError(f"next_index: must be an integer in [0, {len(plan.switches)}], "
                         f"got {next_index!r}")


def current_cost_name(plan: SwitchPlan, next_index: int) -> str:
    """The cost in force once switches [0, next_index) have fired."""
    _check_index(plan, next_index)
    return plan.initial if next_index == 0 else plan.switches[next_index - 1][1]


def advance(plan: SwitchPlan, next_index: int, fix: Sequence[float]) -> tuple[str, int]:
    """Fire the next switch if ``fix`` is inside its trigger; return (cost name, next_index)."""
    _check_index(plan, next_index)
    if next_index < len(plan.switches) and plan.switches[next_index][0].contains(fix):
        next_index += 1
    return current_cost_name(plan, next_index), next_index


@dataclass(frozen=True, slots=True)
class SwitchState:
    """A robot's progress through its plan: how many switches have fired."""

    next_index: int = 0

    def advance(self, plan: SwitchPlan, fix: Sequence[float]) -> tuple[str, SwitchState]:
        name, next_index = advance(plan, self.next_index, fix)
        return name, SwitchState(next_index)
