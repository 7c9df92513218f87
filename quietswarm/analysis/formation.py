"""Formation measures, from a record's ground truth: line spread, V angle, time to form.

Which robot should be in which formation is not guessed: each follower's pre-loaded switch plan
is replayed on its true positions (the robots used noisy fixes, so a robot near a trigger may
have switched a period earlier or later: the measures are about the shape, not the timing of
single switches). Pure functions of arrays; `formation_measures(record)` is what `swarm check`
and the summary report.
"""

from __future__ import annotations

import math

import numpy as np

from swarm_contract.record import read_record
from swarm_contract.specs import CostSpec, SwitchPlanSpec, TriggerSpec

LINE_TOLERANCE_DIAMETERS = 2.0    # a line is formed when its spread across is within 2 D


def spread_across(points: np.ndarray, direction) -> float:
    """Extent of (m, 2) points perpendicular to `direction`: 0 for a perfect line along it."""
    if len(points) < 2:
        return 0.0
    e = np.asarray(direction, dtype=float)
    normal = np.array([-e[1], e[0]]) / np.linalg.norm(e)
    across = points @ normal
    return float(across.max() - across.min())


def arm_direction(arm: np.ndarray, vertex: np.ndarray) -> np.ndarray:
    """Unit direction of a V's arm: the principal axis of its points, pointing away from the vertex."""
    pts = np.vstack([arm, vertex[None, :]])
    centred = pts - pts.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    axis = vt[0]
    if np.dot(arm.mean(axis=0) - vertex, axis) < 0:
        axis = -axis
    return axis


def v_angle_deg(arm_a: np.ndarray, arm_b: np.ndarray, vertex: np.ndarray) -> float:
    """Opening angle of a V with arms (m, 2), (k, 2) meeting at `vertex`, degrees."""
    a, b = arm_direction(arm_a, vertex), arm_direction(arm_b, vertex)
    return math.degrees(math.acos(float(np.clip(np.dot(a, b), -1.0, 1.0))))


def _fires(trigger: TriggerSpec, p: np.ndarray) -> bool:
    if trigger.kind == "halfplane":
        return float(np.dot(p - np.array(trigger.point), np.array(trigger.normal))) >= 0.0
    return float(np.linalg.norm(p - np.array(trigger.center))) <= trigger.radius


def replay_plan(plan: SwitchPlanSpec, track: np.ndarray) -> list[str]:
    """The cost a robot following `plan` has at each step of its (T, dim) true track: switches
    fire in order, at most one per period, as on the robot."""
    names, current, nxt = [], plan.initial, 0
    for p in track:
        if nxt < len(plan.switches) and _fires(plan.switches[nxt][0], p):
            current, nxt = plan.switches[nxt][1], nxt + 1
        names.append(current)
    return names


def summary_formation(record_path) -> dict:
    """What the world's summary says of the formation (WorldOptions.formation): the measures,
    read back from the record so far, where the scenario has a line formation at all."""
    record = read_record(record_path)
    costs = (record.header.get("scenario") or {}).get("costs") or {}
    if not any(spec.get("kind") == "line" for spec in costs.values()):
        return {}
    return formation_measures(record)


def formation_measures(record) -> dict:
    """Line phases (time to form, spread across) and the final V angle, where the scenario has them."""
    h = record.header
    scenario = h.get("scenario") or {}
    costs = {name: CostSpec.from_dict(_compact(spec), f"costs.{name}")
             for name, spec in (scenario.get("costs") or {}).items()}
    if h.get("dim") != 2 or not costs or not record.steps:
        return {}
    positions = record.positions()                          # (T, n, 2)
    leader, n, diameter = int(h["leader"]), record.n_robots, float(h["robot_diameter"])
    plans = plans_from_header(h)
    followers = [s for s in range(n) if s != leader and s in plans]
    active = {s: replay_plan(plans[s], positions[:, s]) for s in followers}   # slot -> names per step
    out: dict = {"line_phases": [], "line_tolerance": LINE_TOLERANCE_DIAMETERS * diameter}
    for name, spec in costs.items():
        if spec.kind == "line":
            out["line_phases"] += _line_phases(name, spec, active, positions, leader, out["line_tolerance"])
    final = {s: active[s][-1] for s in followers}
    line_costs = sorted({c for c in final.values() if costs[c].kind == "line"})
    if len(line_costs) == 2:
        arms = [np.array([positions[-1, s] for s in followers if final[s] == c]) for c in line_costs]
        out["v_angle_deg"] = v_angle_deg(arms[0], arms[1], positions[-1, leader])
        out["v_arms"] = line_costs
    return out


def _line_phases(name, spec, active, positions, leader, tolerance) -> list[dict]:
    """Maximal stretches where every follower is in line cost `name`: how soon it formed, how tight."""
    steps = len(positions)
    everyone = np.array([all(active[s][k] == name for s in active) for k in range(steps)])
    anyone = np.array([any(active[s][k] == name for s in active) for k in range(steps)])
    phases, k = [], 0
    while k < steps:
        if not everyone[k]:
            k += 1
            continue
        end = k
        while end + 1 < steps and everyone[end + 1]:
            end += 1
        first_switch = k
        while first_switch > 0 and anyone[first_switch - 1]:
            first_switch -= 1
        spreads = [spread_across(positions[j, [*active, leader]], spec.direction) for j in range(k, end + 1)]
        formed = next((k + i for i, s in enumerate(spreads) if s <= tolerance), None)
        phases.append({"cost": name, "first_switch_step": first_switch, "all_switched_step": k,
                       "end_step": end, "formed_step": formed,
                       "steps_to_form": None if formed is None else formed - first_switch,
                       "spread_min": min(spreads), "spread_median": float(np.median(spreads))})
        k = end + 1
    return phases


def plans_from_header(header: dict) -> dict[int, SwitchPlanSpec]:
    """Each slot's pre-loaded switch plan, from a record header's scenario (its groups)."""
    plans = {}
    for group in (header.get("scenario") or {}).get("groups", []):
        plan = _plan_from_dict(group["plan"])
        for slot in group["slots"]:
            plans[int(slot)] = plan
    return plans


def _compact(spec: dict) -> dict:
    """A CostSpec written by dataclasses.asdict (all fields) back into its table form."""
    kind = spec["kind"]
    keep = {"spacing": ("d0",), "line": ("d1", "beta", "direction")}.get(kind, ())
    return {"kind": kind, **{k: spec[k] for k in keep}}


def _plan_from_dict(raw: dict) -> SwitchPlanSpec:
    switches = []
    for trigger, cost in raw.get("switches", []):
        t = {k: v for k, v in trigger.items() if k == "kind" or
             (k in ("point", "normal") and trigger["kind"] == "halfplane") or
             (k in ("center", "radius") and trigger["kind"] == "disk")}
        switches.append((TriggerSpec.from_dict(t, "trigger"), cost))
    return SwitchPlanSpec(raw["initial"], tuple(switches))
