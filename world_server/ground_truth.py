"""Ground truth and its two operations, observe and move: the world without any IO.

The world server drives this over Zenoh; ``quietswarm.simulate`` drives it in-process for a
reference run. Both consume the random stream in the same order (sensing noise, then the
localization fixes, once per period), so a lockstep run over the bus and an in-process run of
the same scenario and seed produce the same positions. A scenario with a range finder draws
its beams' noise from a stream of its own (5), so stream 2 draws what it drew without one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarm_contract.scenario import Scenario
from world_server.motion import MotionResult, apply_steps
from world_server.placement import initial_positions, sensor_model, walls_array
from world_server.rangefinder import Rangefinder
from world_server.sensing import localization_fixes, sense


@dataclass(frozen=True)
class Observation:
    links: np.ndarray           # (n, n) bool ground-truth mutual links
    pairs: np.ndarray           # (m, 2) int, i < j
    scans: list[np.ndarray]     # n arrays (deg_i, dim): noisy relative positions, shuffled
    fixes: np.ndarray           # (n, dim) own position with bounded noise, world frame
    ranges: np.ndarray | None = None    # (n, B) uint16 range-finder readings as the wire
    #                                     carries them (world_server/rangefinder.py); None: no beams


class WorldCore:
    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.n = scenario.robots.count
        self.model = sensor_model(scenario)
        self.walls = walls_array(scenario)                      # (w, 2, 2)
        self.positions = initial_positions(scenario)            # (n, dim) world frame
        self.rng = np.random.default_rng([scenario.run.seed, 2])  # stream 2: sensing noise
        self.rangefinder = None
        if scenario.rangefinder is not None:
            self.rangefinder = Rangefinder(scenario.rangefinder, self.walls,
                                           scenario.sensing.robot_diameter)
            self.beam_rng = np.random.default_rng([scenario.run.seed, 5])  # stream 5: beam noise
        self.max_step = scenario.sensing.dm / 2
        goal = scenario.leader_path
        self._leader_goal = np.array(goal.waypoints[-1], dtype=float)
        # The leader stops once its own noisy fix is within tolerance: in truth it is then
        # within tolerance + fix_error, and that is what "reached" can honestly mean.
        self._leader_tolerance = goal.tolerance + scenario.sensing.fix_error

    def observe(self) -> Observation:
        frame = sense(self.positions, self.model, self.rng)
        fixes = localization_fixes(self.positions, self.scenario.sensing.fix_error, self.rng)
        ranges = None
        if self.rangefinder is not None:
            ranges = self.rangefinder.read(self.positions, self.beam_rng)
        return Observation(frame.links, frame.pairs, frame.scans, fixes, ranges)

    def move(self, steps: np.ndarray) -> MotionResult:
        """Apply (n, dim) displacements: capped at dm/2, stopped at contact."""
        result = apply_steps(self.positions, steps, self.scenario.sensing.robot_diameter,
                             self.max_step, self.walls)
        self.positions = result.positions
        return result

    def leader_at_end(self) -> bool:
        leader = self.positions[self.scenario.robots.leader]
        return bool(np.linalg.norm(leader - self._leader_goal) <= self._leader_tolerance)
