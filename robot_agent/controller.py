"""A robot's decision for one period: scan in, step out. Pure: no IO, no clock, no randomness.

Built once from the parameters the world sent on joining. A follower first lets its pre-loaded
switch plan pick the active cost (from its localization fix, never from others: there is no
communication), then takes the gradient step (11) clamped by constraints (1) and (2). The leader
follows its waypoints under the same clamp. Nobody else can tell it is the leader.

With a range finder (params.walls) the step is first slid off the walls the beams show
(robot_agent/walls.py, read by robot_agent/beams.py) and then clamped by (1) and (2), the clamp
last, so Theorem 1 holds as before; with autonomous switching (params.autonomous) a follower picks
its cost from its beams
instead of a plan (robot_agent/autoswitch.py). Without either, the step is what it always was.
"""

from __future__ import annotations

import math

from robot_agent.autoswitch import AutoState, SwitchRule, never_back, update
from robot_agent.constraints import clamp_step, robust_clamp_step
from robot_agent.costs import LineCost, MaxDistanceCost, SpacingCost
from robot_agent.steering import LeaderPath, follower_step, gradient_step, leader_step, leader_target
from robot_agent.switching import Disk, HalfPlane, SwitchPlan, advance
from robot_agent.beams import BeamRing, WallView, read_walls
from robot_agent.walls import wall_term
from robot_agent.vec import zero
from swarm_contract.specs import CostSpec, TriggerSpec
from swarm_contract.wire import RobotParams, Scan

AUTO_LINE = "auto_line"     # the name of the autonomous line cost, as the reference reports it
PRESSED = 0.5               # round_corners: a wall term that leaves less than this share of the step
CORNER_COS = -0.5           # round_corners: a neighbour within 120 deg of e_l may be the one round a corner
CORNER_CONE_DEG = 1.0       # ... and the line cost toward it takes it alone as robot a


def build_cost(spec: CostSpec, dim: int):
    if spec.kind == "spacing":
        return SpacingCost(d0=spec.d0, dim=dim)
    if spec.kind == "line":
        return LineCost(d1=spec.d1, beta=spec.beta, direction=spec.direction,
                        ahead_deg=spec.ahead_deg)
    if spec.kind == "max_distance":
        return MaxDistanceCost(dim=dim)
    raise ValueError(f"unknown cost kind {spec.kind!r}")


def build_trigger(spec: TriggerSpec):
    if spec.kind == "halfplane":
        return HalfPlane(point=spec.point, normal=spec.normal)
    if spec.kind == "disk":
        return Disk(center=spec.center, radius=spec.radius)
    raise ValueError(f"unknown trigger kind {spec.kind!r}")


class Controller:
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
        walls = params.walls
        self.ring = None if walls is None else BeamRing.of(walls.beams, walls.range)
        auto = params.autonomous
        self.rule = None if auto is None else SwitchRule(auto.narrow_width, auto.wide_width,
                                                         auto.enter_periods, auto.leave_periods,
                                                         auto.lookahead, auto.round_corners,
                                                         2.0 * walls.robot_radius if walls else 1.5,
                                                         auto.passage_width)
        self.auto = AutoState()
        self.last_step = zero(params.dim)

    @property
    def is_leader(self) -> bool:
        return self.path is not None

    def decide(self, scan: Scan) -> tuple[float, ...]:
        """The step (own frame, world-parallel axes) answering this scan."""
        if self.ring is not None or self.params.robust_clamp is not None:
            step = self._decide_with_walls(scan)
            self.last_step = step
            return step
        if self.path is not None:
            step, self.waypoint = leader_step(self.path, self.waypoint, scan.fix, scan.points,
                                              self.params.dm)
            return tuple(step)
        self.cost_name, self.next_switch = advance(self.plan, self.next_switch, scan.fix)
        return tuple(follower_step(self.costs[self.cost_name], scan.points, self.params.gamma,
                                   self.params.dm))

    def _decide_with_walls(self, scan: Scan) -> tuple[float, ...]:
        """With a range finder and/or the robust clamp: the target slid off the walls, then
        clamped (the clamp last: Theorem 1)."""
        walls, p, view = self.params.walls, self.params, None
        if walls is not None and scan.ranges is None:
            raise ValueError("a robot with a range finder got a scan without readings")
        if walls is not None and (walls.slide or self.rule is not None):   # someone reads the view
            reach = p.autonomous.wide_width if p.autonomous is not None else walls.range
            assert self.ring is not None and scan.ranges is not None   # built with the walls; checked above
            view = read_walls(self.ring, scan.ranges, 2.0 * walls.robot_radius, walls.error_bound,
                              reach, scan.points, (walls.scan_range_error, walls.scan_angle_deg))
        if self.path is not None:
            desired, self.waypoint = leader_target(self.path, self.waypoint, scan.fix)
        else:
            cost = self._follower_cost(scan, view)
            desired = gradient_step(cost, scan.points, p.gamma)
            if self.rule is not None and self.rule.corners and isinstance(cost, LineCost):
                desired = never_back(desired, cost.direction)
        if walls is not None and walls.slide:
            radius = walls.robot_radius + walls.margin + walls.error_bound
            assert view is not None                 # read above for a sliding robot
            desired = self._round_corners(desired, wall_term(desired, view, radius), view, radius)
        noise = p.robust_clamp
        if noise is None:
            return tuple(clamp_step(desired, scan.points, p.dm))
        return tuple(robust_clamp_step(desired, scan.points, p.dm, noise.range_error,
                                       noise.angle_error_deg))

    def _round_corners(self, wanted, kept, view: WallView, radius: float):
        """``kept`` (the wall term's step), or with [autonomous] round_corners, for a robot in line
        whose wanted step the walls cut below PRESSED: the same length along e_l, wall-termed, if
        that goes further along e_l. At a sharp corner the line's target (d1 behind robot a) lies
        beyond the corner's wall; sliding off it only stops the robot, sliding ahead takes it round."""
        a, e = self.params.autonomous, self.auto.heading
        if a is None or not a.round_corners or e is None or self.cost_name != AUTO_LINE:
            return kept
        length = math.hypot(wanted[0], wanted[1])
        if length == 0.0 or math.hypot(kept[0], kept[1]) >= PRESSED * length:
            return kept
        ahead = wall_term((length * e[0], length * e[1]), view, radius)
        return ahead if ahead[0] * e[0] + ahead[1] * e[1] > kept[0] * e[0] + kept[1] * e[1] else kept

    def _follower_cost(self, scan: Scan, view: WallView | None):
        if self.rule is None or view is None:
            self.cost_name, self.next_switch = advance(self.plan, self.next_switch, scan.fix)
            return self.costs[self.cost_name]
        self.auto = update(self.auto, self.rule, view, self.last_step)
        if self.auto.heading is None:
            self.cost_name = self.plan.initial
            return self.costs[self.cost_name]
        self.cost_name = AUTO_LINE
        a = self.params.autonomous
        assert a is not None                        # a switching rule comes from [autonomous]
        cost = LineCost(d1=a.d1, beta=a.beta, direction=self.auto.heading, ahead_deg=a.ahead_deg)
        if a.round_corners and scan.points and cost.target_index(scan.points) is None:
            # Round a corner sharper than the cone: no one is ahead along the axis here, but the
            # robot in front may be round the corner; line up toward the neighbour most ahead.
            e = self.auto.heading
            best = max(scan.points, key=lambda q: (q[0] * e[0] + q[1] * e[1]) / max(math.hypot(*q), 1e-12))
            if (best[0] * e[0] + best[1] * e[1]) >= CORNER_COS * math.hypot(*best) and any(best):
                # that neighbour is robot a itself (a narrow cone): with the half-plane along it,
                # the nearest robot of the line behind, on the near side, took its place
                cost = LineCost(d1=a.d1, beta=a.beta, direction=best, ahead_deg=CORNER_CONE_DEG)
        return cost
