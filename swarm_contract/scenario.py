"""Scenario files: TOML in, frozen dataclasses out, every mistake named by its key.

The fields are documented one by one in docs/scenarios.md. ``load_scenario`` checks types,
ranges and cross-references (a group naming an unknown cost, a leader slot out of range, a
position inside a wall is checked later by the world's placement, which knows the geometry).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any

from swarm_contract.faults import parse_faults
# The dataclasses live in scenario_types; they are imported from here too, as they always were.
from swarm_contract.scenario_types import (GroupSpec, RandomPlacement, RobotsSpec, RunSpec,  # noqa: F401
                                           Scenario, SensingSpec, TimingSpec)
from swarm_contract.specs import (HOST_STALLS, CostSpec, LeaderPathSpec, SpecError,
                                  SwitchPlanSpec, Vector, check_keys, number, vector)
from swarm_contract.wall_specs import STEERING_KEYS, walls_in_scan
from swarm_contract.errors import BadInput

OCCLUSION_RULES = ("cone", "line_of_sight")
MAX_ROBOTS = 5_000


class ScenarioError(BadInput):
    """One line naming the key and what is wrong with it."""


TOP_KEYS = {"name", "description", "run", "sensing", "world", "robots", "leader",
            "steering", "costs", "groups", "faults", "timing", "rangefinder", "autonomous"}


def load_scenario(path: str | Path, **overrides: Any) -> Scenario:
    """Read and check a scenario file; ``overrides``: dt_s, steps, seed, robots (a count), faults."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such scenario file") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read this scenario file ({type(exc).__name__})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML ({exc})") from None
    try:
        return parse_scenario(raw, default_name=path.stem, **overrides)
    except SpecError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


def parse_scenario(raw: dict, default_name: str = "scenario", dt_s: float | None = None,
                   steps: int | None = None, seed: int | None = None,
                   robots: int | None = None, faults: dict | None = None,
                   timing: dict | None = None) -> Scenario:
    """`faults` and `timing` (in their TOML tables' form) override keys of the file's tables."""
    check_keys(raw, "scenario", {"robots", "leader", "costs", "groups"}, TOP_KEYS - {"robots"})
    run = _run(raw.get("run", {}))
    overrides: dict[str, Any] = {k: v for k, v in (("dt_s", dt_s), ("steps", steps), ("seed", seed)) if v is not None}
    run = dataclasses.replace(run, **overrides)
    if not (math.isfinite(run.dt_s) and 0 < run.dt_s <= 3600):
        raise SpecError(f"run.dt_s (--dt): must be a finite period in (0, 3600] s, got {run.dt_s!r}")
    for key in ("steps", "seed"):
        value = getattr(run, key)
        if type(value) is not int or value < 0:
            raise SpecError(f"run.{key} (--{key}): must be a non-negative integer, got {value!r}")
    sensing = _sensing(raw.get("sensing", {}))
    world = check_keys(raw.get("world", {}), "world", set(), {"dim", "walls"})
    dim = world.get("dim", 2)
    if type(dim) is not int or dim not in (2, 3):
        raise SpecError(f"world.dim: must be 2 or 3, got {dim!r}")
    walls = _walls(world.get("walls", []), dim)
    robots_spec = _robots(raw["robots"], dim, robots)
    leader_path = LeaderPathSpec.from_dict(raw["leader"], "leader")
    if len(leader_path.waypoints[0]) != dim:
        raise SpecError(f"leader.waypoints: points have {len(leader_path.waypoints[0])} coordinates, "
                        f"the world has {dim}")
    steering = check_keys(raw.get("steering", {}), "steering", {"gamma"}, STEERING_KEYS)
    gamma = number(steering, "gamma", "steering", 0.0, lo_open=True)
    costs = _costs(raw["costs"], dim)
    groups = _groups(raw["groups"], robots_spec.count, costs)
    _check_trigger_dims(groups, dim)
    rangefinder, wall_steering, autonomous, robust = walls_in_scan(
        raw, steering, dim, sensing.dmax, sensing.robot_diameter,
        [bool(g.plan.switches) for g in groups])
    table = raw.get("faults", {})
    if faults:
        if not isinstance(table, dict):
            raise SpecError("faults: must be a table")
        table = {**table, **faults}
    fault_spec = parse_faults(table, robots_spec.count)
    timing_spec = _timing({**raw.get("timing", {}), **(timing or {})})
    name = raw.get("name", default_name)
    description = raw.get("description", "")
    if not isinstance(name, str) or not isinstance(description, str):
        raise SpecError("name/description: must be strings")
    return Scenario(name, description, run, sensing, dim, walls, robots_spec, leader_path,
                    gamma, costs, groups, fault_spec, timing_spec, rangefinder, wall_steering,
                    autonomous, robust)



def _run(table: Any) -> RunSpec:
    d = RunSpec()
    check_keys(table, "run", set(), {f.name for f in dataclasses.fields(RunSpec)})
    steps, seed = table.get("steps", d.steps), table.get("seed", d.seed)
    for key, value in (("steps", steps), ("seed", seed)):
        if type(value) is not int or value < 0:
            raise SpecError(f"run.{key}: must be a non-negative integer, got {value!r}")
    return RunSpec(
        dt_s=number(table, "dt_s", "run", 0.0, 3600.0, lo_open=True) if "dt_s" in table else d.dt_s,
        steps=steps, seed=seed,
        join_timeout_s=number(table, "join_timeout_s", "run", 0.0, lo_open=True)
        if "join_timeout_s" in table else d.join_timeout_s,
        lockstep_timeout_s=number(table, "lockstep_timeout_s", "run", 0.0, lo_open=True)
        if "lockstep_timeout_s" in table else d.lockstep_timeout_s)


def _timing(table: Any) -> TimingSpec:
    check_keys(table, "timing", set(), {"mode", "drift", "phase", "jitter", "answer_window",
                                        "host_stalls"})
    d = TimingSpec()
    mode = table.get("mode", d.mode)
    if mode not in ("world_clock", "free_running"):
        raise SpecError(f"timing.mode: must be world_clock or free_running, got {mode!r}")
    drift, phase, jitter = (number(table, k, "timing", 0.0, 10.0) if k in table else getattr(d, k)
                            for k in ("drift", "phase", "jitter"))
    window = (number(table, "answer_window", "timing", 0.0, 0.95)
              if "answer_window" in table else d.answer_window)
    stalls = table.get("host_stalls", d.host_stalls)
    if stalls not in HOST_STALLS:
        raise SpecError(f"timing.host_stalls: must be one of {', '.join(HOST_STALLS)}, got {stalls!r}")
    return TimingSpec(mode, drift, phase, jitter, answer_window=window, host_stalls=stalls)


def _sensing(table: Any) -> SensingSpec:
    d = SensingSpec()
    check_keys(table, "sensing", set(), {f.name for f in dataclasses.fields(SensingSpec)})
    values = {f.name: getattr(d, f.name) for f in dataclasses.fields(SensingSpec)}
    for key in ("dmax", "robot_diameter"):
        if key in table:
            values[key] = number(table, key, "sensing", 0.0, lo_open=True)
    for key in ("range_error", "fix_error"):
        if key in table:
            values[key] = number(table, key, "sensing", 0.0)
    if "angle_error_deg" in table:
        values["angle_error_deg"] = number(table, "angle_error_deg", "sensing", 0.0, 90.0)
    if "occlusion" in table:
        if table["occlusion"] not in OCCLUSION_RULES:
            raise SpecError(f"sensing.occlusion: must be one of {', '.join(OCCLUSION_RULES)}, "
                            f"got {table['occlusion']!r}")
        values["occlusion"] = table["occlusion"]
    spec = SensingSpec(**values)
    if not spec.range_error < spec.dmax:
        raise SpecError("sensing.range_error: must be smaller than sensing.dmax (dm = dmax - range_error > 0)")
    if spec.robot_diameter >= spec.dm / 2:
        raise SpecError("sensing.robot_diameter: must be well below dm/2 = (dmax - range_error)/2")
    return spec


def _walls(raw: Any, dim: int) -> tuple[tuple[Vector, Vector], ...]:
    if not isinstance(raw, list):
        raise SpecError("world.walls: must be a list of segments [[x1, y1], [x2, y2]]")
    if raw and dim != 2:
        raise SpecError("world.walls: walls are segments in 2-D; a 3-D world has none yet")
    walls = []
    for i, seg in enumerate(raw):
        if not isinstance(seg, list) or len(seg) != 2:
            raise SpecError(f"world.walls[{i}]: must be [[x1, y1], [x2, y2]]")
        a, b = (vector(p, f"world.walls[{i}]", 2) for p in seg)
        if a == b:
            raise SpecError(f"world.walls[{i}]: both ends are the same point")
        walls.append((a, b))
    return tuple(walls)


def _robots(table: Any, dim: int, count_override: int | None) -> RobotsSpec:
    check_keys(table, "robots", {"leader"}, {"count", "positions", "random"})
    if ("positions" in table) == ("random" in table):
        raise SpecError("robots: give exactly one of robots.positions or [robots.random]")
    if "positions" in table:
        raw = table["positions"]
        if not isinstance(raw, list) or len(raw) < 2:
            raise SpecError("robots.positions: must list at least two positions")
        positions = tuple(vector(p, f"robots.positions[{i}]", dim) for i, p in enumerate(raw))
        count = table.get("count", len(positions))
        if count != len(positions):
            raise SpecError(f"robots.count: is {count} but robots.positions lists {len(positions)}")
        if count_override is not None and count_override != count:
            raise SpecError(f"--robots {count_override}: this scenario lists fixed positions for "
                            f"{count} robots; use a scenario with [robots.random]")
        placement = None
    else:
        positions = None
        r = check_keys(table["random"], "robots.random", {"center", "spacing"}, {"min_gap"})
        placement = RandomPlacement(vector(r["center"], "robots.random.center", dim),
                                    number(r, "spacing", "robots.random", 0.0, lo_open=True),
                                    number(r, "min_gap", "robots.random", 0.0) if "min_gap" in r else 0.5)
        if "count" not in table and count_override is None:
            raise SpecError("robots.count: missing (needed with [robots.random])")
        count = count_override if count_override is not None else table["count"]
    if type(count) is not int or not 2 <= count <= MAX_ROBOTS:
        raise SpecError(f"robots.count: must be an integer in [2, {MAX_ROBOTS}], got {count!r}")
    leader = table["leader"]
    if leader == "last":
        leader = count - 1
    if type(leader) is not int or not 0 <= leader < count:
        raise SpecError(f"robots.leader: must be a slot in [0, {count - 1}] or \"last\", got {leader!r}")
    return RobotsSpec(count, leader, positions, placement)


def _costs(table: Any, dim: int) -> dict[str, CostSpec]:
    if not isinstance(table, dict) or not table:
        raise SpecError("costs: must hold at least one [costs.NAME] table")
    costs = {name: CostSpec.from_dict(spec, f"costs.{name}") for name, spec in table.items()}
    for name, spec in costs.items():
        if spec.kind == "line" and len(spec.direction) != dim:
            raise SpecError(f"costs.{name}.direction: has {len(spec.direction)} coordinates, the world has {dim}")
    return costs


def _groups(raw: Any, count: int, costs: dict[str, CostSpec]) -> tuple[GroupSpec, ...]:
    if not isinstance(raw, list) or not raw:
        raise SpecError("groups: must be a list of [[groups]] tables")
    groups = []
    owner: dict[int, int] = {}      # slot -> the group that has it
    for i, table in enumerate(raw):
        where = f"groups[{i}]"
        check_keys(table, where, {"slots", "initial"}, {"name", "switches"})
        slots = _slots(table["slots"], f"{where}.slots", count, len(raw))
        plan = SwitchPlanSpec.from_dict({k: table[k] for k in ("initial", "switches") if k in table}, where)
        for name in (plan.initial, *(c for _, c in plan.switches)):
            if name not in costs:
                raise SpecError(f"{where}: names cost {name!r}, which is not defined under [costs]")
        for s in slots:
            if s in owner:
                raise SpecError(f"{where}.slots: slot {s} is already in groups[{owner[s]}]")
            owner[s] = i
        groups.append(GroupSpec(str(table.get("name", f"group{i}")), slots, plan))
    missing = sorted(set(range(count)) - set(owner))
    if missing:
        raise SpecError(f"groups: slots {missing[:8]} belong to no group")
    return tuple(groups)


def _check_trigger_dims(groups: tuple[GroupSpec, ...], dim: int) -> None:
    for g, group in enumerate(groups):
        for i, (trigger, _) in enumerate(group.plan.switches):
            for name in ("point", "normal", "center"):
                value = getattr(trigger, name)
                if value and len(value) != dim:
                    raise SpecError(f"groups[{g}].switches[{i}].at.{name}: has {len(value)} "
                                    f"coordinates, the world has {dim}")


def _slots(value: Any, where: str, count: int, n_groups: int) -> tuple[int, ...]:
    if value == "all":
        if n_groups != 1:
            raise SpecError(f"{where}: \"all\" only fits a single group")
        return tuple(range(count))
    if isinstance(value, dict):     # {from = a, to = b}: a half-open range, scales with --robots
        check_keys(value, where, set(), {"from", "to", "fraction_from", "fraction_to"})
        frac = lambda key, default: (math.floor(number(value, key, where, 0.0, 1.0) * count)
                                     if key in value else default)
        lo = value.get("from", frac("fraction_from", 0))
        hi = value.get("to", frac("fraction_to", count))
        if type(lo) is not int or type(hi) is not int or not 0 <= lo <= hi <= count:
            raise SpecError(f"{where}: range must satisfy 0 <= from <= to <= {count}")
        return tuple(range(lo, hi))
    if not isinstance(value, list) or not all(type(s) is int for s in value):
        raise SpecError(f"{where}: must be \"all\", a list of slot numbers or {{from, to}}")
    for s in value:
        if not 0 <= s < count:
            raise SpecError(f"{where}: slot {s} is out of range [0, {count - 1}]")
    return tuple(value)
