"""Declarative specs shared by scenario files and the wire: costs, switch plans, leader paths.

A spec is plain data. The scenario loader builds specs from TOML tables and the world sends them
to robots inside the welcome; both read them through the same ``from_dict`` so a cost or a
trigger is validated by one piece of code. Errors name the offending key by its dotted path.
The robot turns specs into its steering objects (``robot_agent.controller``).
"""

from __future__ import annotations

import math
from collections.abc import Set as AbstractSet
from dataclasses import dataclass
from typing import Any

from swarm_contract.errors import BadInput

# [timing] host_stalls: what the world does with time the host held a CPU (swarm_contract.scenario).
HOST_STALLS = ("give-back", "record", "off")

Vector = tuple[float, ...]

COST_KINDS = {
    "max_distance": set(),                          # eq. (5)
    "spacing": {"d0"},                              # eq. (6): the amorphous formation
    "line": {"d1", "beta", "direction"},            # eq. (10): line along `direction`
}
COST_OPTIONAL = {"line": {"ahead_deg"}}             # ours: the cone "ahead" (robot_agent.costs)
TRIGGER_KINDS = {
    "halfplane": {"point", "normal"},   # fires once (fix - point) . normal >= 0
    "disk": {"center", "radius"},       # fires once |fix - center| <= radius
}


class SpecError(BadInput):
    """A malformed spec; the message starts with the dotted key path."""


def check_keys(table: Any, path: str, required: set[str], optional: AbstractSet[str] = frozenset()) -> dict:
    if not isinstance(table, dict):
        raise SpecError(f"{path}: must be a table, got {type(table).__name__}")
    for key in table:
        if key not in required and key not in optional:
            known = ", ".join(sorted(required | set(optional))) or "none"
            raise SpecError(f"{path}.{key}: unknown key (known here: {known})")
    for key in sorted(required):
        if key not in table:
            raise SpecError(f"{path}.{key}: missing")
    return table


def number(table: dict, key: str, path: str, lo: float = -math.inf, hi: float = math.inf,
           lo_open: bool = False) -> float:
    value = table[key]
    if type(value) not in (int, float):
        raise SpecError(f"{path}.{key}: must be a number, got {type(value).__name__} {value!r}")
    if not math.isfinite(value):
        raise SpecError(f"{path}.{key}: must be finite, got {value!r}")
    if value < lo or (lo_open and value == lo) or value > hi:
        low = f"> {lo}" if lo_open else f">= {lo}"
        raise SpecError(f"{path}.{key}: must be {low} and <= {hi}, got {value!r}")
    return float(value)


def vector(value: Any, path: str, dim: int | None = None, nonzero: bool = False) -> Vector:
    if not isinstance(value, (list, tuple)) or not 1 <= len(value) <= 3:
        raise SpecError(f"{path}: must be a list of 1 to 3 numbers, got {value!r}")
    if dim is not None and len(value) != dim:
        raise SpecError(f"{path}: has {len(value)} coordinates, the world has {dim}")
    for x in value:
        if type(x) not in (int, float) or not math.isfinite(x):
            raise SpecError(f"{path}: must hold finite numbers, got {value!r}")
    if nonzero and not any(value):
        raise SpecError(f"{path}: must not be the zero vector")
    return tuple(float(x) for x in value)


def _kind(table: Any, path: str, kinds: dict[str, set[str]],
          optional: dict[str, set[str]] | None = None) -> str:
    if not isinstance(table, dict):
        raise SpecError(f"{path}: must be a table, got {type(table).__name__}")
    kind = table.get("kind")
    if not isinstance(kind, str) or kind not in kinds:
        raise SpecError(f"{path}.kind: must be one of {', '.join(sorted(kinds))}, got {kind!r}")
    check_keys(table, path, {"kind"} | kinds[kind], (optional or {}).get(kind, set()))
    return kind


@dataclass(frozen=True)
class CostSpec:
    kind: str
    d0: float = 0.0
    d1: float = 0.0
    beta: float = 0.0
    direction: Vector = ()
    ahead_deg: float = 90.0     # line: the cone "ahead" (90: the paper's half-plane)

    @staticmethod
    def from_dict(table: Any, path: str) -> CostSpec:
        kind = _kind(table, path, COST_KINDS, COST_OPTIONAL)
        if kind == "spacing":
            return CostSpec(kind, d0=number(table, "d0", path, 0.0, lo_open=True))
        if kind == "line":
            return CostSpec(kind, d1=number(table, "d1", path, 0.0, lo_open=True),
                            beta=number(table, "beta", path, 0.0),
                            direction=vector(table["direction"], f"{path}.direction", nonzero=True),
                            ahead_deg=number(table, "ahead_deg", path, 0.0, 90.0, lo_open=True)
                            if "ahead_deg" in table else 90.0)
        return CostSpec(kind)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind}
        if self.kind == "spacing":
            out["d0"] = self.d0
        elif self.kind == "line":
            out.update(d1=self.d1, beta=self.beta, direction=list(self.direction))
            if self.ahead_deg != 90.0:      # (a welcome without it is as before)
                out["ahead_deg"] = self.ahead_deg
        return out


@dataclass(frozen=True)
class TriggerSpec:
    kind: str
    point: Vector = ()      # halfplane: a point on its boundary
    normal: Vector = ()     # halfplane: points into the side where it fires
    center: Vector = ()     # disk
    radius: float = 0.0     # disk

    @staticmethod
    def from_dict(table: Any, path: str) -> TriggerSpec:
        kind = _kind(table, path, TRIGGER_KINDS)
        if kind == "halfplane":
            return TriggerSpec(kind, point=vector(table["point"], f"{path}.point"),
                               normal=vector(table["normal"], f"{path}.normal", nonzero=True))
        return TriggerSpec(kind, center=vector(table["center"], f"{path}.center"),
                           radius=number(table, "radius", path, 0.0, lo_open=True))

    def to_dict(self) -> dict[str, Any]:
        if self.kind == "halfplane":
            return {"kind": self.kind, "point": list(self.point), "normal": list(self.normal)}
        return {"kind": self.kind, "center": list(self.center), "radius": self.radius}


@dataclass(frozen=True)
class SwitchPlanSpec:
    """Start with cost `initial`; switch to each later cost when its trigger first fires, in order."""
    initial: str
    switches: tuple[tuple[TriggerSpec, str], ...] = ()

    @staticmethod
    def from_dict(table: Any, path: str) -> SwitchPlanSpec:
        check_keys(table, path, {"initial"}, {"switches"})
        if not isinstance(table["initial"], str):
            raise SpecError(f"{path}.initial: must be a cost name")
        raw = table.get("switches", [])
        if not isinstance(raw, list):
            raise SpecError(f"{path}.switches: must be a list")
        switches = []
        for i, item in enumerate(raw):
            where = f"{path}.switches[{i}]"
            check_keys(item, where, {"at", "cost"})
            if not isinstance(item["cost"], str):
                raise SpecError(f"{where}.cost: must be a cost name")
            switches.append((TriggerSpec.from_dict(item["at"], f"{where}.at"), item["cost"]))
        return SwitchPlanSpec(table["initial"], tuple(switches))

    def to_dict(self) -> dict[str, Any]:
        return {"initial": self.initial,
                "switches": [{"at": t.to_dict(), "cost": c} for t, c in self.switches]}


@dataclass(frozen=True)
class LeaderPathSpec:
    waypoints: tuple[Vector, ...]
    step_length: float      # world units per period (the paper's dynamics are per period)
    tolerance: float        # a waypoint counts as reached within this distance

    @staticmethod
    def from_dict(table: Any, path: str) -> LeaderPathSpec:
        check_keys(table, path, {"waypoints", "step_length", "tolerance"})
        raw = table["waypoints"]
        if not isinstance(raw, list) or not raw:
            raise SpecError(f"{path}.waypoints: must be a non-empty list of points")
        points = tuple(vector(p, f"{path}.waypoints[{i}]") for i, p in enumerate(raw))
        if len({len(p) for p in points}) != 1:
            raise SpecError(f"{path}.waypoints: all points must have the same dimension")
        return LeaderPathSpec(points, number(table, "step_length", path, 0.0, lo_open=True),
                              number(table, "tolerance", path, 0.0, lo_open=True))

    def to_dict(self) -> dict[str, Any]:
        return {"waypoints": [list(p) for p in self.waypoints],
                "step_length": self.step_length, "tolerance": self.tolerance}


@dataclass(frozen=True)
class FreeClockSpec:
    """A free-running robot's own clock (timing studies): it acts every `period_s` on the
    latest scan it holds, starting `phase_s` after its first scan, each tick off by up to
    +-`jitter_s`, drawn from its own `seed` (given by the world: robots draw nothing unseeded)."""
    period_s: float
    phase_s: float
    jitter_s: float
    seed: int

    @staticmethod
    def from_dict(table: Any, path: str) -> FreeClockSpec:
        check_keys(table, path, {"period_s", "phase_s", "jitter_s", "seed"})
        seed = table["seed"]
        if type(seed) is not int or seed < 0:
            raise SpecError(f"{path}.seed: must be a non-negative integer")
        return FreeClockSpec(number(table, "period_s", path, 0.0, lo_open=True),
                             number(table, "phase_s", path, 0.0), number(table, "jitter_s", path, 0.0),
                             seed)

    def to_dict(self) -> dict[str, Any]:
        return {"period_s": self.period_s, "phase_s": self.phase_s, "jitter_s": self.jitter_s,
                "seed": self.seed}
