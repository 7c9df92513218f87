"""Pure steering maths: constraints (1), (2), costs (5), (6), (10), eq. (11), leader, switching.

Layer: pure functions only (no IO, no clock). Hand-computed cases first, then properties.
Units: world length units; every vector is in the robot's frame (world-parallel axes).
"""

from __future__ import annotations

import math
import random

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from robot_agent.constraints import (
    clamp_step, constraint_violations, max_step_length, satisfies_constraints)
from robot_agent.costs import LineCost, MaxDistanceCost, SpacingCost
from robot_agent.steering import LeaderPath, follower_step, gradient_step, leader_step
from robot_agent.switching import (
    Disk, HalfPlane, SwitchPlan, SwitchState, advance, current_cost_name)
from robot_agent.vec import add, dot, norm, scale, sub, unit

DMAX = 30.0
DR = 0.9                 # the paper's 0.03 dmax
DM = DMAX - DR           # 29.1


def approx_vec(v, tol=1e-9):
    return pytest.approx(tuple(v), abs=tol)


# ---------------------------------------------------------------- constraints, by hand

def test_single_neighbour_toward_away_sideways():
    n = [(10.0, 0.0)]
    assert max_step_length((1.0, 0.0), n, DM) == pytest.approx(10.0)             # (2): u . x_q
    assert max_step_length((-1.0, 0.0), n, DM) == pytest.approx((DM - 10) / 2)   # (1): 9.55
    # exactly sideways: x . x_k = 0 puts it in S_p (the paper's "<= 0")
    assert max_step_length((0.0, 1.0), n, DM) == pytest.approx((DM - 10) / 2)


def test_no_neighbours_allows_half_dm_in_every_direction():
    for u in [(1.0, 0.0), (0.0, -1.0), (0.6, 0.8), (0.0, 0.0, 1.0)]:
        assert max_step_length(u, [], DM) == DM / 2


def test_mixed_sets_take_the_smaller_bound():
    n = [(10.0, 0.0), (0.0, 20.0)]
    # S_q = {(10,0)} -> 10;  S_p = {(0,20)} -> (29.1 - 20)/2 = 4.55
    assert max_step_length((1.0, 0.0), n, DM) == pytest.approx(4.55)
    # diagonal: both ahead; u . x = 7.07 and 14.14, S_p empty -> dm/2 = 14.55
    u = unit((1.0, 1.0))
    assert max_step_length(u, n, DM) == pytest.approx(10 / math.sqrt(2))


def test_neighbour_beyond_dm_behind_forbids_moving_away():
    # range noise can report up to dmax + dr > dm; bound (1) is then negative, clamp to 0
    assert max_step_length((1.0, 0.0), [(-30.0, 0.0)], DM) == 0.0
    assert clamp_step((5.0, 0.0), [(-30.0, 0.0)], DM) == (0.0, 0.0)


def test_clamp_step_by_hand():
    n = [(10.0, 0.0)]
    assert clamp_step((20.0, 0.0), n, DM) == approx_vec((10.0, 0.0))
    assert clamp_step((3.0, 0.0), n, DM) == (3.0, 0.0)                 # short enough: unchanged
    assert clamp_step((-20.0, 0.0), n, DM) == approx_vec((-9.55, 0.0))
    assert clamp_step((0.0, 0.0), n, DM) == (0.0, 0.0)
    assert clamp_step((0.0, 0.0, 0.0), [], DM) == (0.0, 0.0, 0.0)


def test_satisfies_constraints_literal_cases():
    n = [(10.0, 0.0)]
    assert satisfies_constraints((10.0, 0.0), n, DM)
    assert not satisfies_constraints((10.1, 0.0), n, DM)
    assert satisfies_constraints((-9.55, 0.0), n, DM)
    assert not satisfies_constraints((-9.6, 0.0), n, DM)
    assert satisfies_constraints((0.0, 9.55), n, DM)
    assert not satisfies_constraints((0.0, 9.6), n, DM)
    # S_p empty: (1) is still |x| <= dm/2
    assert satisfies_constraints((14.55, 0.0), [], DM)
    assert not satisfies_constraints((14.6, 0.0), [], DM)
    assert satisfies_constraints((0.0, 0.0), [(1.0, 0.0)], DM)


def test_constraint_violations_say_which_constraint_and_where():
    msgs = constraint_violations((11.0, 0.0), [(10.0, 0.0), (-20.0, 0.0)], DM)
    assert len(msgs) == 2
    assert "neighbour 0" in msgs[0] and "(2)" in msgs[0]
    assert "neighbour 1" in msgs[1] and "(1)" in msgs[1]
    assert constraint_violations((1.0, 0.0), [(10.0, 0.0)], DM) == []


def test_bad_dm_is_rejected():
    with pytest.raises(ValueError, match="dm"):
        max_step_length((1.0, 0.0), [], 0.0)


# ---------------------------------------------------------------- costs, by hand

def test_max_distance_gradient_picks_the_farthest():
    n = [(3.0, 4.0), (-6.0, 0.0), (0.0, 1.0)]
    assert MaxDistanceCost().gradient(n) == approx_vec((1.0, 0.0))
    assert MaxDistanceCost().value((0.0, 0.0), n) == pytest.approx(6.0)
    # eq. (11) moves toward it
    assert gradient_step(MaxDistanceCost(), n, 2.0) == approx_vec((-2.0, 0.0))


def test_spacing_gradient_by_hand():
    # (10,0) is 2 too far: pulled toward it; (0,-4) is 4 too close: pushed away from it
    # grad = 2(10-8)(-(1,0)) + 2(4-8)(-(0,-1)) = (-4, 0) + (0, -8)
    n = [(10.0, 0.0), (0.0, -4.0)]
    cost = SpacingCost(8.0)
    assert cost.gradient(n) == approx_vec((-4.0, -8.0))
    assert cost.value((0.0, 0.0), n) == pytest.approx(4.0 + 16.0)
    assert gradient_step(cost, n, 0.5) == approx_vec((2.0, 4.0))
    # gamma = 1 asks for (4, 8); toward (10,0) constraint (2) allows u . x_q = 10/sqrt(5)
    assert follower_step(cost, n, 1.0, DM) == approx_vec((2.0, 4.0))


def test_line_cost_picks_nearest_robot_ahead_not_nearest_overall():
    cost = LineCost(d1=4.0, beta=0.5, direction=(2.0, 0.0))
    n = [(6.0, 8.0), (3.0, -4.0), (-2.0, 0.0)]      # nearest overall (-2,0) is behind
    assert cost.target_index(n) == 1
    # line: d1 e - x_a = (1, 4); (6,8): 2*0.5*(10-4)*(-(0.6,0.8)) = (-3.6,-4.8);
    # (-2,0): 2*0.5*(2-4)*(-(-1,0)) = (-2, 0)
    assert cost.gradient(n) == approx_vec((-4.6, -0.8))
    assert cost.value((0.0, 0.0), n) == pytest.approx(0.5 * 17 + 0.5 * (36 + 4))


def test_line_cost_counts_exactly_sideways_as_ahead():
    cost = LineCost(d1=4.0, beta=0.0, direction=(1.0, 0.0))
    assert cost.target_index([(0.0, 3.0), (5.0, 0.0)]) == 0          # x . e_l = 0 is ">= 0"
    assert cost.gradient([(0.0, 3.0)]) == approx_vec((4.0, -3.0))    # target (0,3) - 4 e_l


def test_line_cost_front_robot_fallback_keeps_spacing_and_does_not_lead():
    cost = LineCost(d1=4.0, beta=1.0, direction=(1.0, 0.0))
    n = [(-3.0, 0.0), (-4.0, 3.0)]                                   # nobody ahead
    assert cost.target_index(n) is None
    # (-3,0): 2(3-4)(1,0) = (-2,0); (-4,3): 2(5-4)(0.8,-0.6) = (1.6,-1.2)
    assert cost.gradient(n) == approx_vec((-0.4, -1.2))
    assert cost.gradient(n) == approx_vec(SpacingCost(4.0).gradient(n))
    assert cost.value((0.0, 0.0), n) == pytest.approx(1.0 + 1.0)
    # at spacing d1 behind it there is no pull forward at all: it stays put
    assert cost.gradient([(-4.0, 0.0)]) == approx_vec((0.0, 0.0))
    assert LineCost(4.0, 0.0, (1.0, 0.0)).gradient(n) == approx_vec((0.0, 0.0))


def test_front_robot_is_overtaken_by_the_leader():
    follower = LineCost(d1=5.0, beta=0.5, direction=(1.0, 0.0))
    path = LeaderPath(((120.0, 0.5),), step_length=1.0, tolerance=0.5)
    lead, fol, index = (-5.0, 0.5), (0.0, 0.0), 0       # follower starts ahead, slightly offset
    overtaken = False
    for _ in range(300):
        s_lead, index = leader_step(path, index, lead, [sub(fol, lead)], DM)
        s_fol = follower_step(follower, [sub(lead, fol)], 0.5, DM)
        lead, fol = add(lead, s_lead), add(fol, s_fol)
        assert norm(sub(lead, fol)) <= DM + 1e-9
        overtaken = overtaken or lead[0] > fol[0]
    assert overtaken and index == 1


def test_no_neighbours_gives_zero_gradients():
    assert MaxDistanceCost().gradient([]) == (0.0, 0.0)
    assert SpacingCost(5.0, dim=3).gradient([]) == (0.0, 0.0, 0.0)
    assert LineCost(5.0, 1.0, (0.0, 0.0, 2.0)).gradient([]) == (0.0, 0.0, 0.0)
    assert follower_step(SpacingCost(5.0), [], 1.0, DM) == (0.0, 0.0)


def test_neighbour_at_origin_does_not_divide_by_zero():
    assert MaxDistanceCost().gradient([(0.0, 0.0)]) == (0.0, 0.0)
    assert SpacingCost(8.0).gradient([(0.0, 0.0), (10.0, 0.0)]) == approx_vec((-4.0, 0.0))
    line = LineCost(4.0, 1.0, (1.0, 0.0))
    assert line.gradient([(0.0, 0.0)]) == approx_vec((4.0, 0.0))      # it is "ahead", at 0
    assert line.gradient([(0.0, 0.0), (-2.0, 0.0)]) == approx_vec((4.0 - 4.0, 0.0))


def test_cost_validation_names_the_field():
    with pytest.raises(ValueError, match="direction"):
        LineCost(4.0, 1.0, (0.0, 0.0))
    with pytest.raises(ValueError, match="d1"):
        LineCost(-1.0, 1.0, (1.0, 0.0))
    with pytest.raises(ValueError, match="beta"):
        LineCost(4.0, -0.1, (1.0, 0.0))
    with pytest.raises(ValueError, match="d0"):
        SpacingCost(-2.0)
    with pytest.raises(ValueError, match="d0"):
        SpacingCost(math.nan)
    assert LineCost(4.0, 1.0, (3.0, 4.0)).direction == approx_vec((0.6, 0.8))


def test_tie_break_does_not_depend_on_scan_order():
    n = [(0.0, 5.0), (5.0, 0.0), (-3.0, 0.0)]
    for cost in (MaxDistanceCost(), LineCost(2.0, 0.3, (1.0, 1.0))):
        assert cost.gradient(n) == approx_vec(cost.gradient(n[::-1]))


# ---------------------------------------------------------------- gradients vs finite differences

def _point(dim, lo=1.0, hi=29.0):
    # a neighbour at distance lo..hi: away from the origin, where |z_k| has its kink
    direction = st.lists(st.floats(-1, 1), min_size=dim, max_size=dim).filter(lambda d: norm(d) > 0.1)
    return st.tuples(direction, st.floats(lo, hi)).map(lambda t: scale(t[0], t[1] / norm(t[0])))


@st.composite
def scans(draw, min_size=1):
    dim = draw(st.sampled_from([2, 3]))
    return dim, draw(st.lists(_point(dim), min_size=min_size, max_size=8))


def _central_difference(cost, neighbours, dim, h=1e-6):
    grad = []
    for i in range(dim):
        e = tuple(h if j == i else 0.0 for j in range(dim))
        grad.append((cost.value(e, neighbours) - cost.value(scale(e, -1.0), neighbours)) / (2 * h))
    return tuple(grad)


def _assert_matches_fd(cost, neighbours, dim):
    fd = _central_difference(cost, neighbours, dim)
    g = cost.gradient(neighbours)
    assert len(g) == dim
    for a, b in zip(g, fd):
        assert a == pytest.approx(b, abs=1e-4 * (1 + abs(b)))


@given(scans(), st.floats(0.0, 30.0))
def test_spacing_gradient_matches_finite_difference(scan, d0):
    dim, n = scan
    _assert_matches_fd(SpacingCost(d0, dim=dim), n, dim)


@given(scans())
def test_max_distance_gradient_matches_finite_difference(scan):
    dim, n = scan
    norms = sorted(norm(x) for x in n)
    assume(len(norms) == 1 or norms[-1] - norms[-2] > 1e-3)   # a unique farthest: J is smooth
    _assert_matches_fd(MaxDistanceCost(dim=dim), n, dim)


@given(scans(), st.floats(0.5, 25.0), st.floats(0.0, 3.0), st.data())
def test_line_gradient_matches_finite_difference(scan, d1, beta, data):
    dim, n = scan
    direction = data.draw(st.lists(st.floats(-1, 1), min_size=dim, max_size=dim)
                          .filter(lambda d: norm(d) > 0.1))
    _assert_matches_fd(LineCost(d1, beta, tuple(direction)), n, dim)


# ---------------------------------------------------------------- THE property: no link breaks

coord = st.floats(-1.0, 1.0)


@st.composite
def cliques(draw):
    """2..8 robots whose pairwise true distances are all <= dm, plus one proposed step each."""
    n = draw(st.integers(2, 8))
    raw = draw(st.lists(st.tuples(coord, coord), min_size=n, max_size=n))
    diameter = max(norm(sub(p, q)) for p in raw for q in raw)
    assume(diameter > 1e-3)
    spread = draw(st.sampled_from([1.0, 0.999999]) | st.floats(0.02, 1.0))
    positions = [scale(p, spread * DM / diameter) for p in raw]
    return positions, [draw(_proposal(positions, i)) for i in range(n)]


def _proposal(positions, i):
    """Random steps, plus the hard ones: straight at (or past) a neighbour, or square to it."""
    free = st.tuples(st.floats(-DM, DM), st.floats(-DM, DM))
    others = [sub(p, positions[i]) for j, p in enumerate(positions) if j != i]
    aimed = st.tuples(st.sampled_from(others), st.floats(-3.0, 3.0), st.booleans()).map(
        lambda t: scale((-t[0][1], t[0][0]) if t[2] else t[0], t[1]))
    return free | aimed


def _move_all(positions, links, proposals):
    """Each robot clamps its own step against what it senses; then all move at once."""
    steps = []
    for i, p in enumerate(positions):
        seen = [sub(positions[j], p) for j in sorted(links[i])]
        random.Random(i).shuffle(seen)        # scans are unlabeled: order must not matter
        step = clamp_step(proposals[i], seen, DM)
        assert satisfies_constraints(step, seen, DM), (i, step, seen)
        steps.append(step)
    return [add(p, s) for p, s in zip(positions, steps)]


def _assert_links_survive(before, after, links):
    for i in range(len(before)):
        for j in links[i]:
            d = norm(sub(after[i], after[j]))
            # exact measurements: Theorem 1 keeps every link within dm; dmax has dr to spare
            assert d <= DM + 1e-9, (i, j, d)
            assert d <= DM + DR


@settings(max_examples=400)
@given(cliques())
def test_clamped_steps_never_break_a_link_everyone_sees_everyone(config):
    positions, proposals = config
    links = [{j for j in range(len(positions)) if j != i} for i in range(len(positions))]
    after = _move_all(positions, links, proposals)
    _assert_links_survive(positions, after, links)


@st.composite
def partial_graphs(draw):
    """Robots in a box wider than dm; a random symmetric subset of the in-range pairs sense
    each other (mutual sensing: occlusion hides a link from both ends)."""
    n = draw(st.integers(2, 8))
    positions = [scale(p, DM) for p in draw(st.lists(st.tuples(coord, coord),
                                                     min_size=n, max_size=n))]
    links = [set() for _ in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            if norm(sub(positions[i], positions[j])) <= DM and draw(st.booleans()):
                links[i].add(j)
                links[j].add(i)
    return positions, links, [draw(_proposal(positions, i)) for i in range(n)]


@settings(max_examples=400)
@given(partial_graphs())
def test_clamped_steps_never_break_a_sensed_link(config):
    positions, links, proposals = config
    after = _move_all(positions, links, proposals)
    _assert_links_survive(positions, after, links)


@settings(max_examples=30, deadline=None)
@given(cliques(), st.sampled_from(["spacing", "max", "line"]))
def test_cost_driven_group_stays_connected_for_many_periods(config, kind):
    positions, _ = config
    cost = {"spacing": SpacingCost(8.0), "max": MaxDistanceCost(),
            "line": LineCost(6.0, 0.2, (1.0, 0.0))}[kind]
    pairs = [(i, j) for i in range(len(positions)) for j in range(len(positions)) if i != j]
    for _ in range(25):
        steps = [follower_step(cost, [sub(q, p) for j, q in enumerate(positions) if j != i],
                               0.4, DM)
                 for i, p in enumerate(positions)]
        positions = [add(p, s) for p, s in zip(positions, steps)]
        assert all(norm(sub(positions[i], positions[j])) <= DM + 1e-9 for i, j in pairs)


# ---------------------------------------------------------------- clamp properties

@given(st.lists(st.tuples(st.floats(-35, 35), st.floats(-35, 35)), max_size=8),
       st.tuples(st.floats(-40, 40), st.floats(-40, 40)))
def test_clamp_never_stretches_keeps_direction_and_is_tight(neighbours, step):
    out = clamp_step(step, neighbours, DM)
    assert norm(out) <= norm(step) + 1e-12
    assert satisfies_constraints(out, neighbours, DM)
    if norm(out) > 0:
        assert dot(unit(out), unit(step)) == pytest.approx(1.0, abs=1e-12)
    if norm(step) == 0:
        return
    u = unit(step)
    s_max = max_step_length(u, neighbours, DM)
    assert s_max >= 0.0
    # the clamp is the largest allowed: a little longer breaks (1) or (2)
    assume(1e-3 < s_max and all(abs(dot(u, x)) > 1e-6 for x in neighbours))
    assert not satisfies_constraints(scale(u, s_max * (1 + 1e-6)), neighbours, DM, tol=1e-12)


@given(st.lists(st.tuples(st.floats(-35, 35), st.floats(-35, 35)), max_size=8),
       st.floats(0, 2 * math.pi))
def test_max_step_length_is_never_negative_and_half_dm_in_free_directions(neighbours, angle):
    u = (math.cos(angle), math.sin(angle))
    assert max_step_length(u, neighbours, DM) >= 0.0
    ahead_only = [x for x in neighbours if dot(u, x) >= DM / 2]   # none behind, none close ahead
    assert max_step_length(u, ahead_only, DM) == DM / 2


# ---------------------------------------------------------------- leader

def test_leader_reaches_the_end_of_a_straight_path_in_free_space():
    path = LeaderPath(((10.0, 0.0), (50.0, 0.0), (50.0, 30.0)), step_length=4.0, tolerance=0.5)
    fix, index, seen = (0.0, 0.0), 0, {0}
    for _ in range(100):
        step, index = leader_step(path, index, fix, [], DM)
        assert norm(step) <= 4.0 + 1e-12
        seen.add(index)
        if index == 3:
            break
        fix = add(fix, step)
    assert index == 3 and seen == {0, 1, 2, 3}
    assert norm(sub(fix, (50.0, 30.0))) <= 0.5
    assert leader_step(path, 3, fix, [], DM) == ((0.0, 0.0), 3)            # stays put at the end
    assert leader_step(path, 3, (0.0, 0.0), [(1.0, 0.0)], DM) == ((0.0, 0.0), 3)


def test_leader_passes_several_close_waypoints_in_one_call():
    path = LeaderPath(((0.0, 0.0), (0.1, 0.0), (10.0, 0.0)), step_length=20.0, tolerance=0.5)
    step, index = leader_step(path, 0, (0.0, 0.0), [], DM)
    assert index == 2 and step == approx_vec((10.0, 0.0))                  # min(step, distance)


def test_leader_step_is_clamped_by_neighbours():
    path = LeaderPath(((100.0, 0.0),), step_length=20.0, tolerance=0.5)
    assert leader_step(path, 0, (0.0, 0.0), [], DM)[0] == approx_vec((DM / 2, 0.0))
    assert leader_step(path, 0, (0.0, 0.0), [(-10.0, 0.0)], DM)[0] == approx_vec((9.55, 0.0))
    assert leader_step(path, 0, (0.0, 0.0), [(3.0, 1.0)], DM)[0] == approx_vec((3.0, 0.0))


def test_leader_path_validation():
    with pytest.raises(ValueError, match="tolerance"):
        LeaderPath(((1.0, 0.0),), 1.0, 0.0)
    with pytest.raises(ValueError, match="waypoints"):
        LeaderPath((), 1.0, 0.5)
    with pytest.raises(ValueError, match="index"):
        leader_step(LeaderPath(((1.0, 0.0),), 1.0, 0.5), 2, (0.0, 0.0), [], DM)


# ---------------------------------------------------------------- switching

PLAN = SwitchPlan("amorphous", (
    (HalfPlane(point=(10.0, 0.0), normal=(1.0, 0.0)), "line"),
    (Disk(center=(-50.0, 0.0), radius=5.0), "amorphous_again"),
    (HalfPlane(point=(0.0, 20.0), normal=(0.0, 1.0)), "v_left"),
))


def test_triggers_fire_on_their_regions_boundary_included():
    hp, disk = PLAN.switches[0][0], PLAN.switches[1][0]
    assert hp.contains((10.0, -99.0)) and hp.contains((11.0, 3.0)) and not hp.contains((9.9, 0.0))
    assert disk.contains((-45.0, 0.0)) and disk.contains((-50.0, 1.0))
    assert not disk.contains((-44.9, 0.0))


def test_switches_fire_in_order_one_per_call_once_each():
    assert current_cost_name(PLAN, 0) == "amorphous"
    assert advance(PLAN, 0, (0.0, 0.0)) == ("amorphous", 0)
    # inside the disk but the half-plane (switch 0) has not fired: order is strict
    assert advance(PLAN, 0, (-50.0, 0.0)) == ("amorphous", 0)
    # past the half-plane and also above y = 20 (switch 2): only one fires per call
    assert advance(PLAN, 0, (12.0, 25.0)) == ("line", 1)
    assert advance(PLAN, 1, (12.0, 25.0)) == ("line", 1)                # needs the disk first
    # leaving a region does not undo a switch
    assert advance(PLAN, 1, (0.0, 0.0)) == ("line", 1)
    assert advance(PLAN, 1, (-50.0, 30.0)) == ("line", 1)               # disk radius 5: outside
    assert advance(PLAN, 1, (-50.0, 4.0)) == ("amorphous_again", 2)
    assert advance(PLAN, 2, (-50.0, 4.0)) == ("amorphous_again", 2)
    assert advance(PLAN, 2, (-50.0, 21.0)) == ("v_left", 3)
    assert advance(PLAN, 3, (-50.0, 21.0)) == ("v_left", 3)             # plan exhausted


def test_a_robot_past_every_trigger_walks_through_them_over_consecutive_periods():
    plan = SwitchPlan("a", ((Disk((0.0, 0.0), 10.0), "b"), (Disk((1.0, 0.0), 10.0), "c"),
                            (HalfPlane((0.0, 0.0), (0.0, 1.0)), "d")))
    state, names = SwitchState(), []
    for _ in range(5):
        name, state = state.advance(plan, (0.0, 0.0))
        names.append(name)
    assert names == ["b", "c", "d", "d", "d"] and state.next_index == 3


def test_switching_validation():
    with pytest.raises(ValueError, match="normal"):
        HalfPlane((0.0, 0.0), (0.0, 0.0))
    with pytest.raises(ValueError, match="radius"):
        Disk((0.0, 0.0), -1.0)
    with pytest.raises(ValueError, match="next_index"):
        advance(PLAN, 4, (0.0, 0.0))
    with pytest.raises(ValueError, match="switches"):
        SwitchPlan("a", ((Disk((0.0, 0.0), 1.0), ""),))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(-50, 50), st.floats(-50, 50)), max_size=30), st.floats(0.5, 20.0))
def test_spacing_gradient_is_bit_for_bit_the_one_through_unit_or_zero(points, d):
    """The inlined unit vector (robot_agent/costs.py) divides as vec.unit does: the same bits,
    so a lockstep run still equals the in-process reference recorded before it."""
    from robot_agent.vec import unit_or_zero
    acc = [0.0, 0.0]
    for x_k in points:
        pull = -2.0 * (math.hypot(*x_k) - d)
        for i, c in enumerate(unit_or_zero(x_k)):
            acc[i] += pull * c
    assert SpacingCost(d).gradient(points) == tuple(acc)
