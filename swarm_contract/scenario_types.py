"""What a scenario is: the frozen dataclasses a scenario file becomes (swarm_contract/scenario.py
parses the TOML into them), and what the world derives from them for each slot."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarm_contract.faults import NO_FAULTS, FaultSpec
from swarm_contract.specs import CostSpec, FreeClockSpec, LeaderPathSpec, SwitchPlanSpec, Vector
from swarm_contract.wall_specs import (AutonomousSpec, ClampNoiseSpec, RangefinderSpec, WallSpec,
                                       WallSteeringSpec)
from swarm_contract.wire import RobotParams


@dataclass(frozen=True)
class RunSpec:
    dt_s: float = 0.1
    steps: int = 500
    seed: int = 0
    join_timeout_s: float = 60.0        # how long the world waits for every robot to join
    lockstep_timeout_s: float = 5.0     # lockstep: how long it waits for one period's answers


@dataclass(frozen=True)
class TimingSpec:
    """How robots keep time. "world_clock" (the default, the paper's synchrony): the world is the
    clock and refuses stale answers. "free_running": each robot acts on its own clock and the
    world applies each command when it arrives; the spreads are fractions of dt_s.

    answer_window (world clock, real time): the share of a period the robots are owed to
    answer, from the moment the world's last scan of the period is out; a world that is late
    itself stretches that period rather than take the time from them (world_server/clock.py).
    0 keeps a strict wall clock.

    host_stalls (real time): "give-back" (with a window) holds a period open while answers are
    missing for as long as the host held a CPU since its scans went out; "record" only records
    the stalls; "off" does not watch (world_server/stallwatch.py)."""
    mode: str = "world_clock"
    drift: float = 0.0      # robot period = dt * (1 + u), u uniform in [-drift, drift]
    phase: float = 1.0      # robot phase offset uniform in [0, phase * dt)
    jitter: float = 0.0     # each robot tick off by up to +-jitter * dt
    answer_window: float = 0.75
    host_stalls: str = "give-back"

    @property
    def free_running(self) -> bool:
        return self.mode == "free_running"


@dataclass(frozen=True)
class SensingSpec:
    dmax: float = 30.0
    range_error: float = 0.9
    angle_error_deg: float = 12.0
    robot_diameter: float = 1.5
    occlusion: str = "cone"
    fix_error: float = 0.5      # bound of the localization fix used only for switching / the path

    @property
    def dm(self) -> float:
        return self.dmax - self.range_error


@dataclass(frozen=True)
class RandomPlacement:
    center: Vector
    spacing: float          # one robot per spacing^2 of area: the disk grows with the count
    min_gap: float          # free space between disks at the start

    def radius(self, count: int) -> float:
        return self.spacing * math.sqrt(count / math.pi)


@dataclass(frozen=True)
class RobotsSpec:
    count: int
    leader: int
    positions: tuple[Vector, ...] | None = None
    random: RandomPlacement | None = None


@dataclass(frozen=True)
class GroupSpec:
    name: str
    slots: tuple[int, ...]
    plan: SwitchPlanSpec


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    run: RunSpec
    sensing: SensingSpec
    dim: int
    walls: tuple[tuple[Vector, Vector], ...]
    robots: RobotsSpec
    leader_path: LeaderPathSpec
    gamma: float
    costs: dict[str, CostSpec]
    groups: tuple[GroupSpec, ...]
    faults: FaultSpec = NO_FAULTS
    timing: TimingSpec = TimingSpec()
    rangefinder: RangefinderSpec | None = None      # [rangefinder]: wall readings in the scan
    wall_steering: WallSteeringSpec = WallSteeringSpec()
    autonomous: AutonomousSpec | None = None        # [autonomous]: followers switch on their own
    robust_clamp: bool = False                      # [steering] robust_clamp: (1), (2) under noise

    def group_of(self, slot: int) -> GroupSpec:
        return next(g for g in self.groups if slot in g.slots)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def robot_params(self, slot: int) -> RobotParams:
        """What the world tells the robot process that takes `slot` on joining."""
        return RobotParams(dim=self.dim, dt_s=self.run.dt_s, dm=self.sensing.dm, gamma=self.gamma,
                           costs=dict(self.costs), plan=self.group_of(slot).plan,
                           leader_path=self.leader_path if slot == self.robots.leader else None,
                           free_clock=self.free_clock(slot), walls=self.wall_spec(),
                           autonomous=self.autonomous,
                           robust_clamp=ClampNoiseSpec(self.sensing.range_error,
                                                       self.sensing.angle_error_deg)
                           if self.robust_clamp else None)

    def wall_spec(self) -> WallSpec | None:
        """What a robot is told of its range finder and the wall term; None without beams."""
        r = self.rangefinder
        if r is None:
            return None
        s = self.sensing
        return WallSpec(beams=r.beams, range=r.range, range_error=r.range_error,
                        robot_radius=s.robot_diameter / 2, margin=self.wall_steering.margin,
                        slide=self.wall_steering.slide, scan_range_error=s.range_error,
                        scan_angle_deg=s.angle_error_deg)

    def free_clock(self, slot: int) -> FreeClockSpec | None:
        """The slot's own clock in a free-running run, drawn from the seed (stream 4, per slot)."""
        t = self.timing
        if not t.free_running:
            return None
        u = np.random.default_rng([self.run.seed, 4, slot]).uniform(size=2)
        dt = self.run.dt_s
        return FreeClockSpec(period_s=dt * (1 + t.drift * (2 * u[0] - 1)), phase_s=t.phase * dt * u[1],
                             jitter_s=t.jitter * dt, seed=int(self.run.seed) * 100_003 + slot)
