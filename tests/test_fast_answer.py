"""The follower's step in C (robot_agent/_answer.c) against the Python path it stands in for: the
same step bits, the same commands (the scan reader's own tests: tests/test_wire_fast.py)."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot_agent.controller import Controller
from robot_agent.costs import LineCost, SpacingCost
from robot_agent.fast_answer import OFF_VARIABLE, FastAnswer
from robot_agent.responder import Responder
from robot_agent.steering import follower_step
from swarm_contract.specs import CostSpec, LeaderPathSpec, SwitchPlanSpec, TriggerSpec
from swarm_contract.wire import RobotParams, decode_command, pack_scan, plain_scan
from swarm_runtime.drop_counter import DropCounter

_answer = pytest.importorskip("robot_agent._answer", reason="the C step was not built (no C compiler)")
pytest.importorskip("swarm_contract._wire_fast", reason="the C reader was not built (no C compiler)")

# ordinary distances, and now and then one near the ends of the float range (an overflow the C
# step leaves to Python) or next to zero (a neighbour on top of the robot)
coord = st.one_of(st.floats(-40.0, 40.0, allow_nan=False), st.sampled_from([1e300, -1e300, 5e-324, -0.0]))
# A few coordinates drawn from a small set, so that ties (equal distances, equal points, a point on
# the direction's normal) come up often.
tie_coord = st.sampled_from([-6.0, -3.0, 0.0, 3.0, 4.0, 6.0])
point = st.one_of(st.tuples(coord, coord), st.tuples(tie_coord, tie_coord))
points = st.lists(point, max_size=24)


def _on_top(pts) -> bool:
    """A neighbour too close to have a direction without rescaling: the C path leaves it to Python."""
    return any(math.hypot(*p) <= 1e-150 for p in pts)


def _same_bits(fast, python) -> bool:
    """Equal to the bit: == alone would take -0.0 for 0.0."""
    return fast is not None and struct.pack("2d", *fast) == struct.pack("2d", *python)


def _view(payload: bytes):
    view = plain_scan(payload)
    assert view is not None
    return view


@settings(max_examples=400, deadline=None)
@given(points, st.floats(0, 12), st.floats(0, 2), st.floats(0.5, 40))
def test_the_spacing_step_has_the_python_bits(pts, d0, gamma, dm):
    view = _view(pack_scan(0, 0, 0.0, [list(p) for p in pts], [0.0, 0.0]))
    fast = _answer.spacing_step(view[4], d0, gamma, dm)
    python = tuple(follower_step(SpacingCost(d0), [tuple(p) for p in pts], gamma, dm))
    assert _same_bits(fast, python) or fast is None and _on_top(pts)


@settings(max_examples=400, deadline=None)
@given(points, st.floats(0.5, 10), st.floats(0, 2), st.tuples(coord, coord).filter(lambda e: math.hypot(*e) > 1e-3),
       st.sampled_from([90.0, 60.0, 30.0]), st.floats(0, 2), st.floats(0.5, 40))
def test_the_line_step_has_the_python_bits(pts, d1, beta, direction, ahead_deg, gamma, dm):
    cost = LineCost(d1=d1, beta=beta, direction=direction, ahead_deg=ahead_deg)
    view = _view(pack_scan(0, 0, 0.0, [list(p) for p in pts], [0.0, 0.0]))
    e = cost.direction
    fast = _answer.line_step(view[4], d1, beta, e[0], e[1], math.cos(math.radians(ahead_deg)),
                             ahead_deg == 90.0, gamma, dm)
    python = tuple(follower_step(cost, [tuple(p) for p in pts], gamma, dm))
    assert _same_bits(fast, python) or fast is None and _on_top(pts)


def test_a_neighbour_on_top_of_the_robot_is_left_to_python():
    view = _view(pack_scan(0, 0, 0.0, [[0.0, 0.0], [3.0, 4.0]], [0.0, 0.0]))
    assert _answer.spacing_step(view[4], 8.0, 0.1, 28.0) is None


def _params(**changes) -> RobotParams:
    # amorphous first; east of x = 10 a line along +x; the V's other arm never fires here
    costs = {"amorphous": CostSpec("spacing", d0=8.0),
             "line": CostSpec("line", d1=6.0, beta=0.05, direction=(1.0, 0.0), ahead_deg=60.0)}
    plan = SwitchPlanSpec("amorphous", ((TriggerSpec("halfplane", point=(10.0, 0.0), normal=(1.0, 0.0)), "line"),))
    fields = dict(dim=2, dt_s=0.1, dm=28.5, gamma=0.1, costs=costs, plan=plan, leader_path=None)
    return RobotParams(**{**fields, **changes})


class _Kept:
    def __init__(self):
        self.payloads: list[bytes] = []

    def put(self, payload: bytes) -> None:
        self.payloads.append(payload)


def _steps(responder: Responder, scans: list[bytes]) -> list[tuple]:
    publisher = _Kept()
    responder.publisher = publisher
    for payload in scans:
        responder.respond(payload, 0.0)
    return [(c.seq, c.step) for c in (decode_command(p, 2) for p in publisher.payloads)]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(points, st.tuples(st.floats(-20, 40), st.floats(-5, 5)), st.integers(-1, 3)),
                min_size=1, max_size=12))
def test_a_robot_sends_the_same_commands_either_way(periods):
    # a run's scans: the fix walks across the switch line; some scans repeat or go back (dropped)
    scans, seq = [], 0
    for pts, fix, jump in periods:
        seq = max(0, seq + jump)
        scans.append(pack_scan(4, seq, 0.1 * seq, [list(p) for p in pts], list(fix)))
    fast = Responder(Controller(_params()), None, 4, 77, 2, DropCounter("fast"))
    python = Responder(Controller(_params()), None, 4, 77, 2, DropCounter("python"))
    python.fast = None
    assert fast.fast is not None
    assert _steps(fast, scans) == _steps(python, scans)
    assert fast.controller.cost_name == python.controller.cost_name
    assert fast.drops.counts() == python.drops.counts()


def test_only_plain_followers_take_the_fast_path(monkeypatch):
    leader = LeaderPathSpec(waypoints=((100.0, 0.0),), step_length=0.2, tolerance=1.0)
    assert FastAnswer.of(Controller(_params())) is not None
    assert FastAnswer.of(Controller(_params(leader_path=leader))) is None
    three = _params(dim=3, costs={"amorphous": CostSpec("spacing", d0=8.0)}, plan=SwitchPlanSpec("amorphous"))
    assert FastAnswer.of(Controller(three)) is None
    monkeypatch.setenv(OFF_VARIABLE, "1")
    assert FastAnswer.of(Controller(_params())) is None


def test_a_fix_past_the_float_range_fails_as_on_the_python_path():
    # the half-plane's test overflows (math.fsum): both paths raise, and both then count the
    # scan as answered, so its repeat is dropped as old
    plan = SwitchPlanSpec("amorphous", ((TriggerSpec("halfplane", point=(0.0, 0.0), normal=(1.0, 1.0)), "line"),))
    outcomes = []
    for use_c in (True, False):
        responder = Responder(Controller(_params(plan=plan)), _Kept(), 4, 77, 2, DropCounter("x"))
        if not use_c:
            responder.fast = None
        with pytest.raises(OverflowError):
            responder.respond(pack_scan(4, 1, 0.1, [[3.0, 4.0]], [1.7e308, 1.7e308]), 0.0)
        responder.respond(pack_scan(4, 1, 0.1, [[3.0, 4.0]], [0.0, 0.0]), 0.0)
        outcomes.append((responder.last_seq, responder.publisher.payloads, responder.drops.counts()))
    assert outcomes[0] == outcomes[1] and outcomes[0][2].get("old_scan") == 1
