"""Tests for world_server.motion: hand-computed contacts, properties, determinism.

The property tests check results against brute-force references written here (dense
pairwise maths), not against the helpers under test.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from world_server.contact import close_pairs
from world_server.motion import (
    CONTACT_GAP,
    apply_steps,
    crosses_wall,
    overlapping_pairs,
    wall_clearance,
)

D = 1.5          # the paper's disk diameter
R = D / 2.0
TOL = 1e-12      # float slack for the test's own distance arithmetic
STOP_TOL = 1e-8  # stopped robots end within the contact gap (1e-9) of the limit


# ---------------------------------------------------------------- brute-force references

def ref_point_seg(p, a, b):
    """Distance from points p to segments a-b, all (..., dim)."""
    ab = b - a
    den = np.sum(ab * ab, axis=-1)
    t = np.sum((p - a) * ab, axis=-1) / np.where(den > 0, den, 1.0)
    t = np.where(den > 0, np.clip(t, 0.0, 1.0), 0.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def ref_seg_seg(p0, p1, q0, q1):
    """Distance between segments p0-p1 and q0-q1, all (..., dim), any dim."""
    ends = np.minimum.reduce([
        ref_point_seg(p0, q0, q1), ref_point_seg(p1, q0, q1),
        ref_point_seg(q0, p0, p1), ref_point_seg(q1, p0, p1),
    ])
    u, v, w = p1 - p0, q1 - q0, p0 - q0
    a, b, c = np.sum(u * u, -1), np.sum(u * v, -1), np.sum(v * v, -1)
    d, e = np.sum(u * w, -1), np.sum(v * w, -1)
    den = a * c - b * b
    ok = den > 1e-12 * np.maximum(a * c, 1e-300)
    safe = np.where(ok, den, 1.0)
    s, t = (b * e - c * d) / safe, (a * e - b * d) / safe
    inside = ok & (s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)
    mid = np.linalg.norm(w + s[..., None] * u - t[..., None] * v, axis=-1)
    return np.where(inside, np.minimum(ends, mid), ends)


def ref_cap(steps, max_step):
    length = np.linalg.norm(steps, axis=1)
    scale = np.where(length > max_step, max_step / np.where(length > 0, length, 1.0), 1.0)
    return steps * scale[:, None]


def ref_min_motion_distance(p, cap, stop):
    """(n, n) min over t in [0, 1] of |x_j(t) - x_i(t)|, x(t) = p + min(t, stop) cap.

    The world's model: full speed along the capped step, halt at the stop time. The
    offset is linear on [0, t_lo] and on [t_lo, t_hi] (t_lo, t_hi = the pair's two stop
    times); inf on the diagonal.
    """
    def piece(e, v):                               # min over s in [0, 1] of |e + s v|
        vv = np.sum(v * v, -1)
        s = np.clip(-np.sum(e * v, -1) / np.where(vv > 0, vv, 1.0), 0.0, 1.0)
        return np.linalg.norm(e + s[..., None] * v, axis=-1)

    def at(t):                                     # (n, n, dim) offsets at times t (n, n)
        xi = p[:, None] + np.minimum(t, stop[:, None])[..., None] * cap[:, None]
        xj = p[None, :] + np.minimum(t, stop[None, :])[..., None] * cap[None, :]
        return xj - xi

    t_lo = np.minimum(stop[:, None], stop[None, :])
    t_hi = np.maximum(stop[:, None], stop[None, :])
    e0, e1, e2 = at(np.zeros_like(t_lo)), at(t_lo), at(t_hi)
    dist = np.minimum(piece(e0, e1 - e0), piece(e1, e2 - e1))
    np.fill_diagonal(dist, np.inf)
    return dist


def assert_invariants(p, steps, max_step, walls, res):
    """Everything apply_steps promises, checked densely."""
    n = len(p)
    cap = ref_cap(steps, max_step)
    a = res.applied_steps
    np.testing.assert_array_equal(res.positions, p + a)
    # Applied is a prefix of the capped command: same direction, not longer.
    cap_len, a_len = np.linalg.norm(cap, axis=1), np.linalg.norm(a, axis=1)
    assert np.all(a_len <= cap_len * (1 + 1e-12) + TOL)
    assert np.all(a_len <= max_step * (1 + 1e-15))
    assert np.all(np.sum(a * cap, axis=1) >= -TOL)
    unit = cap / np.where(cap_len > 0, cap_len, 1.0)[:, None]
    perp = a - np.sum(a * unit, axis=1)[:, None] * unit
    assert np.all(np.linalg.norm(perp, axis=1) <= 1e-12 * (1 + a_len))
    # No overlap at the end nor at any moment of the simultaneous motion.
    stop = np.sum(a * cap, axis=1) / np.where(cap_len > 0, cap_len**2, 1.0)
    moved = cap_len > 0
    np.testing.assert_allclose(res.stop_times[moved], stop[moved], rtol=1e-12, atol=1e-12)
    assert np.all((res.stop_times >= 0) & (res.stop_times <= 1))
    start = ref_min_motion_distance(p, cap, np.zeros(n))
    during = ref_min_motion_distance(p, cap, stop)
    assert np.all(during >= np.minimum(D, start) - TOL), during.min()
    assert len(overlapping_pairs(res.positions, D, tol=TOL)) == 0
    # Walls: the whole centre path keeps clearance r, so it cannot cross either.
    if len(walls):
        k = len(walls)
        pp = np.repeat(p, k, axis=0)
        path = ref_seg_seg(pp, pp + np.repeat(a, k, axis=0),
                           np.tile(walls[:, 0], (n, 1)), np.tile(walls[:, 1], (n, 1)))
        assert np.all(path >= R - TOL), path.min()
        assert not crosses_wall(p, res.positions, walls).any()
    # Flags agree with what happened.
    full = np.all(np.isclose(a, cap, rtol=1e-14, atol=1e-300), axis=1)
    assert np.all(full | res.blocked_by_wall | res.blocked_by_disk)
    assert not np.any(res.blocked_by_disk & full & (cap_len > 0))
    np.testing.assert_array_equal(res.capped, np.linalg.norm(steps, axis=1) > max_step)
    return cap


def free_robots(p, cap, walls):
    """(n,) bool: the swept path touches nothing, whoever else stops where."""
    n = len(p)
    ii, jj = np.triu_indices(n, 1)
    sweep = ref_seg_seg(p[ii], p[ii] + cap[ii], p[jj], p[jj] + cap[jj])
    clash = np.zeros(n, dtype=bool)
    close = sweep < D + 1e-6
    clash[ii[close]] = clash[jj[close]] = True
    if len(walls):
        k = len(walls)
        pp = np.repeat(p, k, axis=0)
        path = ref_seg_seg(pp, pp + np.repeat(cap, k, axis=0),
                           np.tile(walls[:, 0], (n, 1)), np.tile(walls[:, 1], (n, 1)))
        clash |= (path < R + 1e-6).reshape(n, k).any(axis=1)
    return ~clash


# ---------------------------------------------------------------- hand-computed cases

def test_head_on_disks_stop_touching():
    p = np.array([[0.0, 0.0], [3.0, 0.0]])
    res = apply_steps(p, np.array([[1.0, 0.0], [-1.0, 0.0]]), D, 2.0, None)
    np.testing.assert_allclose(res.positions, [[0.75, 0.0], [2.25, 0.0]], atol=STOP_TOL)
    assert np.linalg.norm(res.positions[1] - res.positions[0]) >= D
    assert res.blocked_by_disk.all() and not res.blocked_by_wall.any()
    assert res.rounds == 1


def test_disk_into_wall_stops_at_radius():
    wall = np.array([[[5.0, -5.0], [5.0, 5.0]]])
    res = apply_steps(np.array([[3.0, 0.0]]), np.array([[2.0, 0.0]]), D, 3.0, wall)
    np.testing.assert_allclose(res.positions, [[5.0 - R, 0.0]], atol=STOP_TOL)
    assert wall_clearance(res.positions, wall)[0] >= R
    assert res.blocked_by_wall.all() and not res.blocked_by_disk.any()


def test_disk_sliding_along_touching_wall_is_free():
    wall = np.array([[[-10.0, 0.0], [10.0, 0.0]]])
    p = np.array([[0.0, R]])                          # touching exactly
    res = apply_steps(p, np.array([[1.0, 0.0]]), D, 2.0, wall)
    np.testing.assert_array_equal(res.positions, [[1.0, R]])
    assert not res.blocked_by_wall.any()


def test_disk_stopped_by_diagonal_wall_then_slides_freely():
    wall = np.array([[[0.0, 0.0], [10.0, 10.0]]])
    normal = np.array([1.0, -1.0]) / np.sqrt(2.0)      # points from the wall to the disk
    p = np.array([[5.0, 5.0]]) + 2.0 * normal
    first = apply_steps(p, -2.0 * normal[None], D, 3.0, wall)
    assert first.blocked_by_wall.all()
    np.testing.assert_allclose(wall_clearance(first.positions, wall), [R], atol=STOP_TOL)
    along = np.array([[1.0, 1.0]]) / np.sqrt(2.0)     # tangential, with round-off in it
    second = apply_steps(first.positions, along, D, 3.0, wall)
    np.testing.assert_array_equal(second.applied_steps, along)
    assert not second.blocked_by_wall.any()


def test_capped_step_keeps_direction():
    res = apply_steps(np.zeros((1, 2)), np.array([[3.0, 4.0]]), D, 1.0, None)
    np.testing.assert_allclose(res.applied_steps, [[0.6, 0.8]], rtol=1e-15)
    assert res.capped.all() and np.linalg.norm(res.applied_steps) <= 1.0


def test_step_through_wall_end_cap():
    # Wall end at the origin; a centre passing 0.5 below it meets the end cap's disk at
    # |(x, -0.5)| = r, i.e. x = -sqrt(r^2 - 0.25).
    wall = np.array([[[0.0, 0.0], [0.0, 5.0]]])
    res = apply_steps(np.array([[-3.0, -0.5]]), np.array([[4.0, 0.0]]), D, 5.0, wall)
    np.testing.assert_allclose(res.positions[0, 0], -np.sqrt(R**2 - 0.25), atol=STOP_TOL)
    assert res.blocked_by_wall.all()
    # 0.8 below the end clears the cap (0.8 > r): moves fully.
    res = apply_steps(np.array([[-3.0, -0.8]]), np.array([[4.0, 0.0]]), D, 5.0, wall)
    np.testing.assert_array_equal(res.positions, [[1.0, -0.8]])


def test_touching_disk_moves_away_or_tangentially_but_not_in():
    p = np.array([[0.0, 0.0], [D, 0.0]])              # touching exactly
    for step, moves in (([-1.0, 0.0], True), ([0.0, 1.0], True), ([-0.5, 0.7], True),
                        ([0.3, 0.0], False), ([0.3, 0.7], False)):
        steps = np.array([step, [0.0, 0.0]])
        res = apply_steps(p, steps, D, 2.0, None)
        expected = steps if moves else np.zeros_like(steps)
        np.testing.assert_array_equal(res.applied_steps, expected, err_msg=str(step))


def test_no_motion_changes_nothing():
    p = np.array([[0.0, 0.0], [D, 0.0], [0.0, 7.0]])
    wall = np.array([[[-1.0, -R], [5.0, -R]]])
    res = apply_steps(p, np.zeros_like(p), D, 1.0, wall)
    np.testing.assert_array_equal(res.positions, p)
    assert res.rounds == 0
    assert not (res.capped.any() or res.blocked_by_disk.any() or res.blocked_by_wall.any())


def test_following_disk_is_not_stopped_by_leader_moving_away():
    p = np.array([[0.0, 0.0], [D, 0.0]])
    steps = np.array([[1.0, 0.0], [1.0, 0.0]])        # same speed: the gap never shrinks
    res = apply_steps(p, steps, D, 1.0, None)
    np.testing.assert_array_equal(res.applied_steps, steps)


def test_rear_ended_disk_is_not_stopped():
    # Rear disk (speed 1) closes a 0.2 gap on the front one (speed 0.5) at t = 0.4 and
    # halts; the front one moves away from the contact and goes on.
    p = np.array([[0.0, 0.0], [D + 0.2, 0.0]])
    res = apply_steps(p, np.array([[1.0, 0.0], [0.5, 0.0]]), D, 1.0, None)
    np.testing.assert_allclose(res.applied_steps[0], [0.4, 0.0], atol=STOP_TOL)
    np.testing.assert_array_equal(res.applied_steps[1], [0.5, 0.0])
    np.testing.assert_array_equal(res.blocked_by_disk, [True, False])


def test_pushing_again_into_a_stopped_contact_does_not_creep():
    wall = np.array([[[0.0, 0.0], [10.0, 10.0]]])
    normal = np.array([1.0, -1.0]) / np.sqrt(2.0)
    p = np.array([[5.0, 5.0], [5.0 + D, 5.0]]) + 2.0 * normal
    push = np.array([-normal, [-1.0, 0.0]])           # 0 into the wall, 1 into 0
    for _ in range(5):
        res = apply_steps(p, push, D, 3.0, wall)
        p = res.positions
    np.testing.assert_array_equal(res.applied_steps, np.zeros((2, 2)))
    assert wall_clearance(p, wall).min() >= R + CONTACT_GAP / 2
    assert np.linalg.norm(p[1] - p[0]) >= D + CONTACT_GAP / 2


def test_convoy_into_wall_piles_up_behind_the_front():
    # Front disk can go 0.35 before the wall; each one behind it 0.1 further (spacing
    # 1.6 vs D = 1.5), until the 8th one no longer reaches the pile.
    x = 18.9 - 1.6 * np.arange(10)
    p = np.stack((x, np.zeros(10)), axis=1)
    steps = np.tile([1.0, 0.0], (10, 1))
    wall = np.array([[[20.0, -3.0], [20.0, 3.0]]])
    res = apply_steps(p, steps, D, 1.0, wall)
    expected = np.minimum(1.0, 0.35 + 0.1 * np.arange(10))
    np.testing.assert_allclose(res.applied_steps[:, 0], expected, atol=1e-7)
    assert res.rounds == 6 and not res.unresolved.any()        # one per queued robot
    assert_invariants(p, steps, 1.0, wall, res)
    # With too few rounds the fallback zeroes the unresolved tail: still safe.
    res = apply_steps(p, steps, D, 1.0, wall, max_rounds=2)
    assert res.unresolved.any()
    assert_invariants(p, steps, 1.0, wall, res)


def test_three_dimensional_disks_stop_touching():
    p = np.array([[0.0, 0.0, 0.0], [2.0, 2.0, 2.0]])
    res = apply_steps(p, np.array([[1.0, 1.0, 1.0], [-1.0, -1.0, -1.0]]), D, 5.0)
    np.testing.assert_allclose(np.linalg.norm(res.positions[1] - res.positions[0]), D,
                               atol=STOP_TOL)


def test_bad_input_is_rejected():
    p = np.zeros((2, 2))
    wall = np.array([[[0.0, 0.0], [1.0, 0.0]]])
    with pytest.raises(ValueError, match="non-finite"):
        apply_steps(p, np.array([[np.nan, 0.0], [0.0, 0.0]]), D, 1.0)
    with pytest.raises(ValueError, match="non-finite"):
        apply_steps(p, np.array([[np.inf, 0.0], [0.0, 0.0]]), D, 1.0)
    with pytest.raises(ValueError, match="dim=3"):
        apply_steps(np.zeros((2, 3)), np.zeros((2, 3)), D, 1.0, wall)
    with pytest.raises(ValueError, match="shape"):
        apply_steps(p, np.zeros((3, 2)), D, 1.0)
    with pytest.raises(ValueError, match="diameter"):
        apply_steps(p, p, 0.0, 1.0)
    # dim 3 with an empty wall list is fine, and so is an empty world.
    apply_steps(np.zeros((1, 3)), np.ones((1, 3)), D, 1.0, np.empty((0, 2, 2)))
    assert apply_steps(np.zeros((0, 2)), np.zeros((0, 2)), D, 1.0).positions.shape == (0, 2)


# ---------------------------------------------------------------- helpers

def test_overlapping_pairs_and_wall_clearance():
    p = np.array([[0.0, 0.0], [1.0, 0.0], [10.0, 0.0], [10.0, D]])
    np.testing.assert_array_equal(overlapping_pairs(p, D), [[0, 1]])
    wall = np.array([[[0.0, 3.0], [10.0, 3.0]], [[20.0, 0.0], [20.0, 1.0]]])
    np.testing.assert_allclose(wall_clearance(p, wall), [3.0, 3.0, 3.0, 3.0 - D])
    assert np.all(np.isinf(wall_clearance(p, None)))


def test_crosses_wall_cases():
    wall = np.array([[[0.0, 0.0], [0.0, 2.0]]])
    start = np.array([[-1, 1], [-1, 3], [-1, 0], [0, -2], [0, 3], [0, 1], [1, 1], [-1, -1]],
                     dtype=float)
    end = np.array([[1, 1], [1, 3], [0, 0], [0, -1], [0, 1], [0, 1], [1, 1], [1, 1]],
                   dtype=float)
    # crossing, passing above, touching the end, collinear short, collinear overlap,
    # zero-length on the wall, zero-length off it, diagonal through (0, 0).
    expected = [True, False, True, False, True, True, False, True]
    np.testing.assert_array_equal(crosses_wall(start, end, wall), expected)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(0, 80), dim=st.integers(1, 5),
       cutoff=st.floats(0.0, 5.0))
def test_close_pairs_matches_brute_force(seed, n, dim, cutoff):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-10, 10, (n, dim)) * rng.choice([1e-3, 1.0, 1e3])
    pts[rng.random(n) < 0.2] = 0.0                     # duplicates
    i, j = close_pairs(pts, cutoff)
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    bi, bj = np.nonzero(np.triu(d <= cutoff, 1))
    np.testing.assert_array_equal(np.stack((i, j)), np.stack((bi, bj)))


# ---------------------------------------------------------------- properties

def random_world(seed, n, dim=2, touching=False):
    """Non-overlapping disks (some exactly touching), walls away from them, steps."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(n ** (1.0 / dim))) + 2
    cells = rng.choice(side**dim, size=n, replace=False)
    idx = np.stack(np.unravel_index(cells, (side,) * dim), axis=1).astype(float)
    if touching:                                   # exact lattice: neighbours touch
        p = idx * D
    else:                                          # jittered grid: gaps >= 0.1
        p = idx * 2.4 + rng.uniform(-0.4, 0.4, (n, dim))
    max_step = float(rng.uniform(0.2, 2.0))
    steps = rng.normal(size=(n, dim)) * rng.uniform(0, 2 * max_step, (n, 1)) / np.sqrt(dim)
    steps[rng.random(n) < 0.2] = 0.0
    aim = rng.random(n) < 0.3                      # some head straight for someone
    steps[aim] = (p[rng.integers(0, n, n)] - p)[aim] * rng.uniform(0.2, 1.0)
    walls = np.empty((0, 2, 2))
    if dim == 2:
        span = p.max() + 3
        cand = rng.uniform(-3, span, (int(rng.integers(0, 8)), 2, 2))
        if rng.random() < 0.5:                     # axis-aligned walls too
            cand[:, 1, 0] = cand[:, 0, 0]
        k = len(cand)
        if k:
            clear = ref_point_seg(np.repeat(p, k, 0), np.tile(cand[:, 0], (n, 1)),
                                  np.tile(cand[:, 1], (n, 1))).reshape(n, k)
            walls = cand[(clear >= R + 0.01).all(axis=0)]
    return p, steps, max_step, walls


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 30), touching=st.booleans())
def test_apply_steps_is_safe_and_only_shortens(seed, n, touching):
    p, steps, max_step, walls = random_world(seed, n, touching=touching)
    res = apply_steps(p, steps, D, max_step, walls)
    cap = assert_invariants(p, steps, max_step, walls, res)
    free = free_robots(p, cap, walls)
    np.testing.assert_allclose(res.applied_steps[free], cap[free], rtol=1e-14, atol=0)
    assert not (res.blocked_by_disk[free] | res.blocked_by_wall[free]).any()


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 30), dim=st.sampled_from([1, 3]),
       touching=st.booleans())
def test_apply_steps_other_dimensions(seed, n, dim, touching):
    p, steps, max_step, walls = random_world(seed, n, dim=dim, touching=touching)
    res = apply_steps(p, steps, D, max_step, walls)
    cap = assert_invariants(p, steps, max_step, walls, res)
    free = free_robots(p, cap, walls)
    np.testing.assert_allclose(res.applied_steps[free], cap[free], rtol=1e-14, atol=0)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 30))
def test_deterministic_and_permutation_equivariant(seed, n):
    p, steps, max_step, walls = random_world(seed, n)
    a = apply_steps(p, steps, D, max_step, walls)
    b = apply_steps(p.copy(), steps.copy(), D, max_step, walls.copy())
    for name in ("positions", "applied_steps", "capped", "blocked_by_disk",
                 "blocked_by_wall", "unresolved"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    # Robots have no IDs: relabelling them relabels the result, bit for bit.
    perm = np.random.default_rng(seed).permutation(n)
    c = apply_steps(p[perm], steps[perm], D, max_step, walls)
    np.testing.assert_array_equal(c.positions, a.positions[perm])


def test_many_periods_in_a_crowded_box_stay_safe_and_do_not_creep():
    # Robots keep pushing in random directions inside a walled box for many periods:
    # stopped contacts sit at limit + gap and never creep below the limit.
    rng = np.random.default_rng(7)
    p, _, _, _ = random_world(11, 30)
    lo, hi = p.min() - 1.0, p.max() + 1.0
    box = np.array([[[lo, lo], [hi, lo]], [[hi, lo], [hi, hi]],
                    [[hi, hi], [lo, hi]], [[lo, hi], [lo, lo]]])
    goal = rng.uniform(lo, hi, (1, 2))
    for _ in range(150):
        steps = (goal - p) * 0.5 + rng.normal(scale=0.3, size=p.shape)
        res = apply_steps(p, steps, D, 1.0, box)
        assert_invariants(p, steps, 1.0, box, res)
        assert wall_clearance(res.positions, box).min() >= R
        p = res.positions
    assert res.blocked_by_disk.any()                   # the crowd really is in contact
    d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(len(p)) * 1e9
    assert D <= d.min() < D + 1e-6                      # touching, never overlapping
