"""Pure maths of walls in the scan: the wall term (sweep, slide, route), reading the beams
(width, axis, openings), the robust clamp, and the clamp after the wall term.

Layer: pure functions only (robot_agent), checked by hand-computed cases first, then hypothesis
properties. Units: world lengths; vectors in the robot's frame (world-parallel axes).
"""

from __future__ import annotations

import math
import random

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from robot_agent.constraints import (clamp_step, robust_clamp_step, robust_max_step_length,
                                     satisfies_constraints)
from robot_agent.vec import add, norm, scale, sub
from robot_agent.beams import BeamRing, axis_of, passage_axis, read_walls
from robot_agent.walls import route, slide, sweep, wall_term

DMAX, DR, DTHETA = 30.0, 0.9, 12.0
DM = DMAX - DR
D = 1.5


def wall_points(x: float, y0: float, y1: float, spacing: float = 0.01):
    """Sample points of the segment x = const, y in [y0, y1] (a wall as beams would see it)."""
    n = int(round((y1 - y0) / spacing))
    return [(x, y0 + k * spacing) for k in range(n + 1)]


def ring_ranges(ring: BeamRing, walls, disks=()):
    """Exact readings of ``ring`` at the origin: the first of the wall segments and disks
    (centre, radius) each beam meets, else the range (a plain loop: the oracle)."""
    out = []
    for ux, uy in ring.directions:
        best = ring.range
        for (ax, ay), (bx, by) in walls:
            dx, dy = bx - ax, by - ay
            den = ux * dy - uy * dx
            if den == 0.0:
                continue
            t = (ax * dy - ay * dx) / den
            s = (ax * uy - ay * ux) / den
            if t >= 0.0 and 0.0 <= s <= 1.0:
                best = min(best, t)
        for (cx, cy), r in disks:
            along = cx * ux + cy * uy
            perp2 = cx * cx + cy * cy - along * along
            if along > 0.0 and perp2 <= r * r:
                best = min(best, along - math.sqrt(r * r - perp2))
        out.append(best)
    return out


# ---------------------------------------------------------------- the sweep and the slide, by hand

def test_sweep_stops_at_first_touch():
    assert sweep([(2.0, 0.0)], (0.0, 0.0), (1.0, 0.0), 1.0, 5.0) == (1.0, (-1.0, 0.0))
    s, n = sweep([(2.0, 0.5)], (0.0, 0.0), (1.0, 0.0), 1.0, 5.0)
    assert s == pytest.approx(2.0 - math.sqrt(0.75))                  # 1.134
    assert n == pytest.approx((-math.sqrt(0.75), -0.5))
    assert sweep([(-2.0, 0.0)], (0.0, 0.0), (1.0, 0.0), 1.0, 5.0) == (5.0, None)   # behind
    assert sweep([(2.0, 1.0)], (0.0, 0.0), (1.0, 0.0), 1.0, 5.0) == (5.0, None)    # grazes past
    assert sweep([(9.0, 0.0)], (0.0, 0.0), (1.0, 0.0), 1.0, 5.0) == (5.0, None)    # beyond reach


def test_sweep_inside_the_radius_blocks_only_motion_toward():
    assert sweep([(0.5, 0.0)], (0.0, 0.0), (1.0, 0.0), 1.0, 3.0) == (0.0, (-1.0, 0.0))
    assert sweep([(0.5, 0.0)], (0.0, 0.0), (-1.0, 0.0), 1.0, 3.0) == (3.0, None)


def test_slide_along_a_wall_by_hand():
    wall = wall_points(1.5, -5.0, 5.0)
    # Into the wall at 45 deg: touches after moving 0.5 in x (0.707 along the step), then the
    # rest, (0.5, 0.5), loses its x part: the robot ends at (0.5, 1.0).
    assert slide((1.0, 1.0), wall, 1.0) == pytest.approx((0.5, 1.0), abs=1e-3)
    # Straight into it: nothing to slide along, it stops at contact.
    assert slide((1.0, 0.0), wall, 1.0) == pytest.approx((0.5, 0.0), abs=1e-6)
    # Away from it or along it: unchanged.
    assert slide((-1.0, 0.3), wall, 1.0) == (-1.0, 0.3)
    assert slide((0.0, 2.0), wall, 1.0) == pytest.approx((0.0, 2.0))


def test_slide_into_a_corner_stops():
    corner = wall_points(1.5, -5.0, 1.5) + [(x, 1.5) for x, _ in wall_points(-5.0, 1.5, 1.5)]
    corner += [(-5.0 + k * 0.01, 1.5) for k in range(651)]
    out = slide((2.0, 2.0), corner, 1.0)
    assert out == pytest.approx((0.5, 0.5), abs=2e-3)


def test_slide_with_nothing_in_reach_is_the_step_itself():
    assert slide((0.3, -0.4), [(10.0, 0.0)], 1.0) == (0.3, -0.4)
    assert slide((0.0, 0.0), [(1.0, 0.0)], 1.0) == (0.0, 0.0)


# ---------------------------------------------------------------- reading the beams, by hand

CORRIDOR = [((-20.0, 2.0), (20.0, 2.0)), ((-20.0, -2.0), (20.0, -2.0))]   # 4 wide, along x


def test_a_corridor_reads_its_width_and_axis():
    ring = BeamRing.of(72, 30.0)
    view = read_walls(ring, ring_ranges(ring, CORRIDOR), D, 0.0, 18.0)
    assert view.width == pytest.approx(4.0)             # beams 18 and 54: straight across
    assert view.width_beam == 18
    doubled, length = passage_axis(view.pieces)
    assert length > 20.0
    assert axis_of(doubled) == pytest.approx((1.0, 0.0), abs=1e-9)
    # Seen from inside, the corridor's two ends are openings 4 wide, one each way along x.
    assert sorted(round(g.width, 6) for g in view.gaps) == pytest.approx([4.0, 4.0], abs=0.3)
    assert sorted(round(abs(g.axis[0]), 3) for g in view.gaps) == [1.0, 1.0]


def test_a_robot_is_not_a_wall():
    ring = BeamRing.of(72, 30.0)
    ranges = ring_ranges(ring, [], disks=[((3.0, 0.0), D / 2)])
    view = read_walls(ring, ranges, D, 0.0, 18.0)
    assert any(p is not None for p in view.points)      # the disk returns the beams ...
    assert not any(view.wall)                           # ... but it is no wall
    assert view.width >= ring.range and not view.gaps     # chords through it say nothing
    # A robot touching a wall: the scan explains its returns, the rest of the wall stays one.
    wall = [((-10.0, 3.0), (10.0, 3.0))]
    ranges = ring_ranges(ring, wall, disks=[((0.0, 3.0 - D / 2), D / 2)])
    view = read_walls(ring, ranges, D, 0.0, 18.0, robots=[(0.0, 3.0 - D / 2)],
                      scan_error=(0.0, 0.0))
    hits = [b for b, p in enumerate(view.points) if p is not None]
    assert any(view.wall[b] for b in hits) and not view.wall[18]    # beam 18: straight at it


def test_passage_axis_gated_by_a_reference():
    pieces = [(1.0, 0.0), (1.0, 0.0), (0.0, 3.0)]         # two along x, one longer along y
    assert axis_of(passage_axis(pieces)[0]) == pytest.approx((0.0, 1.0))     # 3 > 2
    doubled, length = passage_axis(pieces, reference=(1.0, 0.0))
    assert length == 2.0 and axis_of(doubled) == pytest.approx((1.0, 0.0))


def test_route_heads_for_the_opening_when_a_wall_blocks():
    # A face x = 3 for y <= 1 and y >= 5 (a mouth from y 1 to 5), the robot at the origin
    # asked to go straight at the face: it turns toward the mouth, keeping its step's length.
    ring = BeamRing.of(72, 30.0)
    face = [((3.0, -20.0), (3.0, 1.0)), ((3.0, 5.0), (3.0, 20.0)),
            ((3.0, 1.0), (20.0, 1.0)), ((3.0, 5.0), (20.0, 5.0))]
    view = read_walls(ring, ring_ranges(ring, face), D, 0.0, 18.0)
    assert view.gaps
    out = route((2.5, 0.0), view, 1.1)
    assert norm(out) == pytest.approx(2.5)
    assert out[1] > 0.5                                 # up, toward the mouth
    assert route((0.0, -0.5), view, 1.1) == (0.0, -0.5)         # not blocked: unchanged


# ---------------------------------------------------------------- the robust clamp, by hand

def test_robust_clamp_by_hand():
    e = math.radians(DTHETA)
    # Straight toward a neighbour 10 away: the worst consistent position is 9.1 away, 12 deg off.
    assert robust_max_step_length((1.0, 0.0), [(10.0, 0.0)], DM, DR, DTHETA) == pytest.approx(
        9.1 * math.cos(e))
    # 80 deg off its bearing: it may truly be behind, so (1) holds too, and (2): r cos 80.
    u = (math.cos(math.radians(80.0)), math.sin(math.radians(80.0)))
    assert robust_max_step_length(u, [(10.0, 0.0)], DM, DR, DTHETA) == pytest.approx(
        min((DM - 10.0) / 2, 10.0 * math.cos(math.radians(80.0))))
    # Behind: (1) as the paper writes it.
    assert robust_max_step_length((-1.0, 0.0), [(10.0, 0.0)], DM, DR, DTHETA) == pytest.approx(
        (DM - 10.0) / 2)
    # The case that breaks the paper's clamp under noise: a neighbour at the edge of the range,
    # nearly square to the step; the paper allows the step, the robust clamp forbids it.
    x_k = (29.7 * math.cos(math.radians(88.0)), 29.7 * math.sin(math.radians(88.0)))
    assert clamp_step((1.0, 0.0), [x_k], DM) == pytest.approx((1.0, 0.0))
    assert robust_clamp_step((1.0, 0.0), [x_k], DM, DR, DTHETA) == (0.0, 0.0)
    assert robust_clamp_step((0.0, 0.0), [x_k], DM, DR, DTHETA) == (0.0, 0.0)


# ---------------------------------------------------------------- properties

coord = st.floats(-1.0, 1.0)
points = st.lists(st.tuples(st.floats(-6.0, 6.0), st.floats(-6.0, 6.0)), max_size=40)
steps = st.tuples(st.floats(-8.0, 8.0), st.floats(-8.0, 8.0))


def _segment_distance(p, a, b):
    ab = sub(b, a)
    den = ab[0] ** 2 + ab[1] ** 2
    t = 0.0 if den == 0.0 else max(0.0, min(1.0, ((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / den))
    return norm(sub(p, add(a, scale(ab, t))))


@settings(max_examples=400)
@given(points, steps, st.floats(0.5, 2.0))
def test_slide_never_grows_and_its_segment_stays_clear(pts, step, radius):
    clear = [p for p in pts if norm(p) > radius]        # the robot starts clear of them all
    out = slide(step, clear, radius)
    assert norm(out) <= norm(step) + 1e-12
    for p in clear:
        assert _segment_distance(p, (0.0, 0.0), out) >= radius - 1e-7, (p, out)


@settings(max_examples=300)
@given(points, steps, st.floats(0.5, 2.0))
def test_slide_is_the_step_where_nothing_is_in_reach(pts, step, radius):
    far = [p for p in pts if norm(p) > norm(step) + radius]
    assert slide(step, far, radius) == (float(step[0]), float(step[1]))


@settings(max_examples=400)
@given(points, steps, st.floats(0.5, 2.0),
       st.lists(st.tuples(st.floats(-DM, DM), st.floats(-DM, DM)), max_size=8))
def test_the_clamp_after_the_wall_term_obeys_1_and_2_and_stays_clear(pts, step, radius, scan):
    clear = [p for p in pts if norm(p) > radius]
    out = clamp_step(slide(step, clear, radius), scan, DM)
    assert satisfies_constraints(out, scan, DM)
    for p in clear:     # the clamp shortens along the direction: still inside the free space
        assert _segment_distance(p, (0.0, 0.0), out) >= radius - 1e-7
    robust = robust_clamp_step(slide(step, clear, radius), scan, DM, DR, DTHETA)
    assert satisfies_constraints(robust, scan, DM)
    assert norm(robust) <= norm(out) + 1e-9             # stricter than the paper's, never looser


def _measured(true, rng: random.Random):
    """A bounded-error measurement of ``true``, as the world's sensor draws one."""
    r = norm(true)
    phi = math.atan2(true[1], true[0]) + math.radians(rng.uniform(-DTHETA, DTHETA))
    r = max(0.0, r + rng.uniform(-DR, DR))
    return (r * math.cos(phi), r * math.sin(phi))


@settings(max_examples=600)
@given(st.floats(2.0, DMAX), st.floats(-math.pi, math.pi), steps, steps, st.integers(0, 2**31))
def test_robust_clamp_keeps_a_link_under_bounded_noise(d, angle, want_i, want_j, seed):
    """Two linked robots, each measuring the other with bounded range and bearing error, both
    clamp robustly: whatever they wanted, the true distance stays within dmax (the link may
    survive). The paper's clamp does not promise this (test_robust_clamp_by_hand)."""
    rng = random.Random(seed)
    xi, xj = (0.0, 0.0), (d * math.cos(angle), d * math.sin(angle))
    seen_by_i, seen_by_j = _measured(sub(xj, xi), rng), _measured(sub(xi, xj), rng)
    step_i = robust_clamp_step(scale(want_i, 2.0), [seen_by_i], DM, DR, DTHETA)
    step_j = robust_clamp_step(scale(want_j, 2.0), [seen_by_j], DM, DR, DTHETA)
    after = norm(sub(add(xj, step_j), add(xi, step_i)))
    assert after <= max(DMAX, d) + 1e-9, (d, after, step_i, step_j)


@settings(max_examples=200)
@given(st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)), min_size=1, max_size=12),
       st.floats(0.1, 10.0))
def test_passage_axis_has_no_sign(pieces, k):
    assume(any(norm(p) > 1e-6 for p in pieces))
    pieces = [p for p in pieces if norm(p) > 1e-6]
    a, la = passage_axis(pieces)
    b, lb = passage_axis([scale(p, -k) for p in pieces])        # reversed, rescaled
    assert lb == pytest.approx(k * la)
    assert b[0] == pytest.approx(k * a[0], abs=1e-9) and b[1] == pytest.approx(k * a[1], abs=1e-9)


# ---------------------------------------------------------------- connectivity with the wall term

RING = BeamRing.of(36, DMAX)
spot = st.tuples(st.floats(-12.0, 12.0), st.floats(-12.0, 12.0))


@settings(max_examples=150, deadline=None)
@given(st.lists(spot, min_size=2, max_size=5), st.lists(steps, min_size=5, max_size=5),
       spot, spot, st.floats(0.0, 0.5))
def test_the_wall_term_leaves_every_link_within_dm(spots, wanted, a, b, margin):
    """Theorem 1 with walls sensed: robots read their beams (exact) and the scan (exact), each
    keeps its wanted step off the walls (wall_term) and clamps it by (1) and (2) last. Whatever
    they wanted and wherever the wall is, no pair within dm before is farther than dm after:
    the wall term changes where a robot goes, never how far the clamp lets it."""
    wall = (a, b)
    assume(norm(sub(a, b)) > 1.0)
    robots = []
    for p in spots:         # disks apart, centres clear of the wall (as the world keeps them)
        if all(norm(sub(p, q)) > D for q in robots) and _segment_distance(p, a, b) > D / 2:
            robots.append(p)
    assume(len(robots) >= 2)
    radius = D / 2 + margin
    moved = []
    for i, p in enumerate(robots):
        scan = [sub(q, p) for j, q in enumerate(robots) if j != i and norm(sub(q, p)) <= DM]
        local_wall = [(sub(wall[0], p), sub(wall[1], p))]
        ranges = ring_ranges(RING, local_wall, [(x, D / 2) for x in scan])
        view = read_walls(RING, ranges, D, 0.0, DMAX, scan)
        step = clamp_step(wall_term(scale(wanted[i], 2.0), view, radius), scan, DM)
        assert satisfies_constraints(step, scan, DM)
        moved.append(add(p, step))
    for i in range(len(robots)):
        for j in range(i + 1, len(robots)):
            if norm(sub(robots[i], robots[j])) <= DM:
                assert norm(sub(moved[i], moved[j])) <= DM + 1e-9
