"""The start: listed positions checked, or a seeded random placement that starts connected."""

from __future__ import annotations

import numpy as np

from swarm_contract.scenario import Scenario, ScenarioError
from world_server.connectivity import components
from world_server.motion import overlapping_pairs, wall_clearance
from world_server.sensing import SensorModel, link_pairs, mutual_links

MAX_ATTEMPTS = 50


def sensor_model(scenario: Scenario) -> SensorModel:
    s = scenario.sensing
    return SensorModel(dmax=s.dmax, range_error=s.range_error, angle_error_deg=s.angle_error_deg,
                       robot_diameter=s.robot_diameter, occlusion=s.occlusion)


def walls_array(scenario: Scenario) -> np.ndarray:
    """(w, 2, 2) wall segments, world frame."""
    return np.array(scenario.walls, dtype=float).reshape(-1, 2, 2)


def initial_positions(scenario: Scenario) -> np.ndarray:
    """(n, dim) start positions; raises ScenarioError naming what is wrong with the start."""
    robots = scenario.robots
    if robots.positions is not None:
        positions = np.array(robots.positions, dtype=float)
        problem = start_problem(scenario, positions)
        if problem:
            raise ScenarioError(f"robots.positions: {problem}")
        return positions
    rng = np.random.default_rng([scenario.run.seed, 1])     # stream 1: placement only
    for _ in range(MAX_ATTEMPTS):
        drawn = _random_tree(scenario, rng)
        if drawn is not None and not start_problem(scenario, drawn):
            return drawn
    raise ScenarioError(f"robots.random: found no connected, non-overlapping start for "
                        f"{robots.count} robots in {MAX_ATTEMPTS} tries; raise spacing or lower min_gap")


def start_problem(scenario: Scenario, positions: np.ndarray) -> str | None:
    """Why these positions cannot start a run (overlap, wall contact, not connected), or None."""
    d = scenario.sensing.robot_diameter
    clash = overlapping_pairs(positions, d, 0.0)
    if len(clash):
        i, j = clash[0]
        gap = np.linalg.norm(positions[i] - positions[j])
        return f"slots {i} and {j} overlap (centres {gap:.3g} apart, diameter {d})"
    walls = walls_array(scenario)
    if len(walls):
        clearance = wall_clearance(positions, walls)
        bad = np.flatnonzero(clearance < d / 2)
        if len(bad):
            return f"slot {bad[0]} touches or crosses a wall (centre {clearance[bad[0]]:.3g} from it)"
    pairs = link_pairs(mutual_links(positions, sensor_model(scenario)))
    parts = components(len(positions), pairs)
    if len(parts) > 1:
        return (f"the start is not connected: {len(parts)} groups, e.g. slots {parts[0][:6]} "
                f"and {parts[1][:6]} see no link between them")
    return None


def _random_tree(scenario: Scenario, rng: np.random.Generator) -> np.ndarray | None:
    """Grow a placement robot by robot, each near an earlier one: connected by construction in
    range (occlusion can still cut it, which ``start_problem`` catches and a retry fixes)."""
    placement, n, dim = scenario.robots.random, scenario.robots.count, scenario.dim
    assert placement is not None            # robots without positions are placed at random
    d, gap = scenario.sensing.robot_diameter, placement.min_gap
    radius = max(placement.radius(n), d)
    center = np.array(placement.center, dtype=float)
    walls = walls_array(scenario)
    reach = (d + gap, max(d + gap, 0.5 * scenario.sensing.dm))
    positions = np.empty((n, dim))
    positions[0] = center
    for k in range(1, n):
        for _ in range(200):
            anchor = positions[rng.integers(k)]
            direction = rng.normal(size=dim)
            direction /= np.linalg.norm(direction)
            candidate = anchor + direction * rng.uniform(*reach)
            if np.linalg.norm(candidate - center) > radius:
                continue
            if np.min(np.linalg.norm(positions[:k] - candidate, axis=1)) < d + gap:
                continue
            if len(walls) and wall_clearance(candidate[None, :], walls)[0] < d / 2 + gap:
                continue
            positions[k] = candidate
            break
        else:
            return None
    return positions
