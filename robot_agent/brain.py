"""A robot's decision for one period: scan in, step out. Pure: no IO, no clock, no randomness.

Built once from the parameters the world sent on joining. A follower first lets its pre-loaded
switch plan pick the active cost (from its localization fix, never from others: there is no
communication), then takes the gradient step (11) clamped by constraints (1) and (2). The leader
follows its waypoints under the same clamp. Nobody else can tell it is the leader.
"""

from __future__ import annotations

from robot_agent.costs import LineCost, MaxDistanceCost, SpacingCost
from robot_agent.steering import LeaderPath, follower_step, leader_step
from robot_agent.switching import Disk, HalfPlane, SwitchPlan, advance
from swarm_contract.specs import CostSpec, TriggerSpec
from swarm_contract.wire import RobotParams, Scan


def build_cost(spec: CostSpec, dim: int):
    if spec.kind == "spacing":
        return SpacingCost(d0=spec.d0, dim=dim)
    if spec.kind == "line":
        return LineCost(d1=spec.d1, beta=spec.beta, direction=spec.direction)
    if spec.kind == "max_distance":
        return MaxDistanceCost(dim=dim)
    raise ValueError(f"unknown cost kind {spec.kind!r}")


def build_trigger(spec: TriggerSpec):
    if spec.kind == "halfplane":
        return HalfPlane(point=spec.point, normal=spec.normal)
    if spec.kind == "disk":
        return Disk(center=spec.center, radius=spec.radius)
    raise ValueError(f"unknown trigger kind {spec.kind!r}")


class Brain:
    def __init__(self, params: RobotParams):
        self.params = params
        self.costs = {name: build_cost(spec, params.dim) for name, spec in params.costs.items()}
        self.plan = SwitchPlan(initial=params.plan.initial,
                               switches=tuple((build_trigger(t), c) for t, c in params.plan.switches))
        self.next_switch = 0
        self.cost_name = params.plan.initial
        self.path = None
        if params.leader_path is not None:
            lp = params.leader_path
            self.path = LeaderPath(waypoints=lp.waypoints, step_length=lp.step_length,
                                   tolerance=lp.tolerance)
        self.waypoint = 0

    @property
    def is_leader(self) -> bool:
        return self.path is not None

    def decide(self, scan: Scan) -> tuple[float, ...]:
        """The step (own frame, world-parallel axes) answering this scan."""
        if self.path is not None:
            step, self.waypoint = leader_step(self.path, self.waypoint, scan.fix, scan.points,
                                              self.params.dm)
            return tuple(step)
        self.cost_name, self.next_switch = advance(self.plan, self.next_switch, scan.fix)
        return tuple(follower_step(self.costs[self.cost_name], scan.points, self.params.gamma,
                                   self.params.dm))
