"""Sensor model: hand-computed geometry, agreement with the plain-loop oracle, noise bounds,
unlabeled (shuffled) scans, and determinism."""

from __future__ import annotations

import contextlib
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from world_server import sensing, sensing_reference as ref
from world_server.sensing import (
    SensorModel,
    link_count,
    link_pairs,
    localization_fixes,
    mutual_links,
    noisy_scans,
    sense,
    visible,
)

D = 1.5  # robot diameter (paper, section V)
R = D / 2
PAPER = SensorModel(dmax=30.0, range_error=0.9, angle_error_deg=12.0, robot_diameter=D)
EXACT = {
    occ: SensorModel(dmax=30.0, range_error=0.0, angle_error_deg=0.0, robot_diameter=D, occlusion=occ)
    for occ in ("cone", "line_of_sight")
}
RULES = pytest.mark.parametrize("occ", ["cone", "line_of_sight"])


def scatter(rng: np.random.Generator, n: int, spacing: float, dim: int = 2, gap: float = D) -> np.ndarray:
    """n disk centres, no two closer than gap (no overlap), at roughly the given spacing."""
    side = spacing * n ** (1 / dim)
    pts = np.empty((0, dim))
    while len(pts) < n:
        p = rng.uniform(0, side, dim)
        if len(pts) == 0 or np.min(np.linalg.norm(pts - p, axis=1)) >= gap * 1.001:
            pts = np.vstack([pts, p])
    return pts


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(m,) angles in radians between rows of a and b (atan2 form: accurate near 0)."""
    cross = np.linalg.norm(a[:, :, None] * b[:, None, :] - a[:, None, :] * b[:, :, None], axis=(1, 2))
    return np.arctan2(cross / math.sqrt(2), np.einsum("md,md->m", a, b))


# ---------------------------------------------------------------- the model's own checks


@pytest.mark.parametrize(
    "field, value",
    [("dmax", 0.0), ("dmax", float("nan")), ("range_error", -0.1), ("range_error", 30.0),
     ("angle_error_deg", -1.0), ("angle_error_deg", 181.0), ("robot_diameter", -1.0),
     ("robot_diameter", True), ("occlusion", "walls")],
)
def test_model_rejects_bad_fields_by_name(field, value):
    kwargs = dict(dmax=30.0, range_error=0.9, angle_error_deg=12.0, robot_diameter=D)
    kwargs[field] = value
    with pytest.raises(ValueError, match=field):
        SensorModel(**kwargs)


# ---------------------------------------------------------------- hand-computed geometry


@RULES
def test_range_limit_29_in_31_out(occ):
    near = np.array([[0.0, 0.0], [29.0, 0.0]])
    far = np.array([[0.0, 0.0], [31.0, 0.0]])
    assert mutual_links(near, EXACT[occ]).tolist() == [[False, True], [True, False]]
    assert not mutual_links(far, EXACT[occ]).any()


@RULES
def test_collinear_middle_robot_hides_the_far_one(occ):
    x = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    seen = visible(x, EXACT[occ])
    assert seen.tolist() == [[False, True, False], [True, False, True], [False, True, False]]
    assert link_pairs(mutual_links(x, EXACT[occ])).tolist() == [[0, 1], [1, 2]]


def test_cone_partly_hidden_counts_as_hidden():
    # From robot 0: robot 1 at 10 covers +-asin(0.75/10) = +-4.30 deg. Robot 2 at 5 deg
    # off the line, half-width asin(0.75/20.08) = 2.14 deg: its centre is outside 1's cone
    # (5 > 4.30) but its disk is not (5 < 4.30 + 2.14), so it is hidden. The segment 0-2
    # passes 10 sin 5 deg = 0.87 > r from robot 1, so line of sight does not block it.
    y = 20 * math.tan(math.radians(5.0))
    x = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, y]])
    assert not visible(x, EXACT["cone"])[0, 2]
    assert visible(x, EXACT["line_of_sight"])[0, 2]
    # At 7 deg the intervals no longer overlap (7 > 6.43): visible under both rules.
    x[2, 1] = 20 * math.tan(math.radians(7.0))
    assert visible(x, EXACT["cone"])[0, 2]
    assert visible(x, EXACT["line_of_sight"])[0, 2]


def test_cone_rule_is_asymmetric_and_mutual_links_drop_the_one_sided_link():
    # i = 0 and j = 1 are 20 apart; k = 2 sits near j, 1.1 off the line.
    # From i: k is 18.03 away at 3.50 deg, cones 2.38 + 2.15 = 4.53 > 3.50: j is hidden.
    # From j: k is 2.28 away at 28.8 deg, cones 19.18 + 2.15 = 21.3 < 28.8: i is seen.
    x = np.array([[0.0, 0.0], [20.0, 0.0], [18.0, 1.1]])
    seen = visible(x, EXACT["cone"])
    assert not seen[0, 1] and seen[1, 0]
    links = mutual_links(x, EXACT["cone"])
    assert not links[0, 1] and not links[1, 0]
    assert link_pairs(links).tolist() == [[0, 2], [1, 2]]
    # Line of sight: the segment passes 1.1 > r from k, both see each other.
    assert link_count(mutual_links(x, EXACT["line_of_sight"])) == 3


def test_degenerate_sizes():
    for n in (0, 1):
        x = np.zeros((n, 2))
        assert visible(x, PAPER).shape == (n, n)
        frame = sense(x, PAPER, np.random.default_rng(0))
        assert len(frame.scans) == n and frame.pairs.shape == (0, 2)
    with pytest.raises(ValueError, match="positions"):
        visible(np.zeros((3, 1)), PAPER)


# ---------------------------------------------------------------- agreement with the oracle


@contextlib.contextmanager
def two_stage_cone_test(near: int, block: int | None = None):
    """Force the cone test's two stages (normally only for dense swarms), with `near` nearest
    occluders in the first, so that small configurations exercise the second stage too; a
    small `block` makes every chunk split into blocks of a few rows."""
    saved = sensing._TWO_STAGE_MIN_WIDTH, sensing._NEAR_OCCLUDERS, sensing._BLOCK_ELEMENTS
    sensing._TWO_STAGE_MIN_WIDTH, sensing._NEAR_OCCLUDERS = -1, near
    sensing._BLOCK_ELEMENTS = block or saved[2]
    try:
        yield
    finally:
        sensing._TWO_STAGE_MIN_WIDTH, sensing._NEAR_OCCLUDERS, sensing._BLOCK_ELEMENTS = saved


@settings(max_examples=40, deadline=None, database=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 28),
    spacing=st.floats(2.5, 12.0),
    dim=st.sampled_from([2, 3]),
    dmax=st.floats(5.0, 40.0),
    occ=st.sampled_from(["cone", "line_of_sight"]),
)
def test_vectorised_matches_reference(seed, n, spacing, dim, dmax, occ):
    x = scatter(np.random.default_rng(seed), n, spacing, dim)
    model = SensorModel(dmax=dmax, range_error=0.0, angle_error_deg=0.0, robot_diameter=D, occlusion=occ)
    expected = ref.visible(x, model)
    np.testing.assert_array_equal(visible(x, model), expected)
    np.testing.assert_array_equal(mutual_links(x, model), ref.mutual_links(x, model))
    if occ == "cone":       # and the two-stage test that dense swarms get, forced
        with two_stage_cone_test(near=1 + seed % 6):
            np.testing.assert_array_equal(visible(x, model), expected)


@RULES
@pytest.mark.parametrize("spacing", [1.0, 4.0, 6.0])  # 1.0 overlaps; 6.0 puts j at exactly 30
def test_lattice_ties_and_overlaps_match_reference(occ, spacing):
    # A perfect lattice has many equal distances (equal never hides) and exact dmax hits.
    x = np.stack(np.meshgrid(np.arange(6.0), np.arange(6.0)), -1).reshape(-1, 2) * spacing
    np.testing.assert_array_equal(visible(x, EXACT[occ]), ref.visible(x, EXACT[occ]))


@pytest.mark.parametrize("near, block", [(1, None), (2, None), (5, None), (1, 40), (3, 200)])
def test_two_stage_cone_test_on_lattice_ties_and_coincident_robots(near, block):
    x = np.stack(np.meshgrid(np.arange(6.0), np.arange(6.0)), -1).reshape(-1, 2) * 4.0
    x[7] = x[3]
    with two_stage_cone_test(near, block):
        got = visible(x, EXACT["cone"])
    np.testing.assert_array_equal(got, ref.visible(x, EXACT["cone"]))


def test_a_dense_swarm_takes_the_two_stage_test_and_matches_reference():
    # 144 robots 2 apart: ~130 candidates in range of each, most hidden (and many ties).
    x = np.stack(np.meshgrid(np.arange(12.0), np.arange(12.0)), -1).reshape(-1, 2) * 2.0
    x += np.random.default_rng(5).uniform(-0.2, 0.2, x.shape) * (np.arange(len(x)) % 2)[:, None]
    width = np.count_nonzero(np.linalg.norm(x[:, None] - x[None], axis=2) <= 30.0, axis=1) - 1
    assert width.mean() > sensing._TWO_STAGE_MIN_WIDTH
    np.testing.assert_array_equal(visible(x, EXACT["cone"]), ref.visible(x, EXACT["cone"]))


def test_coincident_robots_match_reference():
    x = scatter(np.random.default_rng(3), 20, 5.0)
    x[7] = x[3]
    for model in EXACT.values():
        np.testing.assert_array_equal(visible(x, model), ref.visible(x, model))


def test_line_of_sight_is_symmetric_and_cone_is_not():
    x = scatter(np.random.default_rng(11), 150, 4.0)
    los = visible(x, EXACT["line_of_sight"])
    np.testing.assert_array_equal(los, los.T)
    cone = visible(x, EXACT["cone"])
    assert (cone != cone.T).any()  # dense crowds always have one-sided cone views
    links = mutual_links(x, EXACT["cone"])
    np.testing.assert_array_equal(links, cone & cone.T)
    assert not links.diagonal().any()


# ---------------------------------------------------------------- noise and scans


def isolated_pairs(rng: np.random.Generator, m: int, dim: int) -> np.ndarray:
    """m pairs, 100 apart from each other, partners 2..30 apart: one link per robot."""
    centres = np.zeros((m, dim))
    centres[:, 0] = np.arange(m) * 100.0
    direction = rng.standard_normal((m, dim))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    partner = centres + direction * rng.uniform(2.0, 30.0, (m, 1))
    return np.concatenate([centres, partner])  # robot i pairs with robot i + m


@pytest.mark.parametrize("dim", [2, 3])
def test_noise_stays_inside_its_bounds(dim):
    rng = np.random.default_rng(dim)
    m = 2000
    x = isolated_pairs(rng, m, dim)
    frame = sense(x, PAPER, rng)
    assert frame.pairs.tolist() == [[i, i + m] for i in range(m)]
    meas = np.concatenate(frame.scans)  # one row per robot, robot order
    true = np.concatenate([x[m:] - x[:m], x[:m] - x[m:]])
    bearing = angle_between(meas, true)
    ranging = np.linalg.norm(meas, axis=1) - np.linalg.norm(true, axis=1)
    bound = math.radians(PAPER.angle_error_deg)
    assert bearing.max() <= bound + 1e-9
    assert np.abs(ranging).max() <= PAPER.range_error + 1e-9
    # ... and uses them: uniform draws reach close to both ends.
    assert bearing.max() > 0.98 * bound
    assert ranging.min() < -0.98 * PAPER.range_error and ranging.max() > 0.98 * PAPER.range_error


def star() -> np.ndarray:
    """A centre robot and 12 on a ring of radius 10 (30 deg apart: nobody occludes)."""
    a = np.radians(np.arange(12) * 30.0)
    return np.vstack([[0.0, 0.0], 10 * np.stack([np.cos(a), np.sin(a)], axis=1)])


def test_scans_are_shuffled_but_hold_the_same_rows():
    x = star()
    links = mutual_links(x, EXACT["cone"])
    assert links[0].sum() == 12
    truth = x[1:] - x[0]
    orders = set()
    for seed in range(20):
        scan = noisy_scans(x, links, EXACT["cone"], np.random.default_rng(seed))[0]
        # Zero noise: the multiset of rows is the truth, up to rounding.
        rows = scan[np.lexsort(scan.T[::-1])]
        np.testing.assert_allclose(rows, truth[np.lexsort(truth.T[::-1])], atol=1e-12)
        match = np.argmin(np.linalg.norm(scan[:, None] - truth[None], axis=2), axis=1)
        orders.add(tuple(match))
    assert len(orders) >= 18  # 12! orders: repeats among 20 draws would mean no shuffle


def test_scans_agree_with_links():
    x = scatter(np.random.default_rng(5), 120, 5.0)
    frame = sense(x, PAPER, np.random.default_rng(9))
    assert [len(s) for s in frame.scans] == frame.links.sum(axis=1).tolist()
    np.testing.assert_array_equal(frame.visible, visible(x, PAPER))
    np.testing.assert_array_equal(frame.links, mutual_links(x, PAPER))
    np.testing.assert_array_equal(frame.pairs, link_pairs(frame.links))
    assert link_count(frame.links) == len(frame.pairs) > 0
    assert (frame.pairs[:, 0] < frame.pairs[:, 1]).all()
    assert frame.pairs.tolist() == sorted(frame.pairs.tolist())
    assert all(s.shape[1] == 2 and s.dtype == np.float64 for s in frame.scans)
    assert not frame.links.flags.writeable and not frame.scans[0].flags.writeable


def test_link_helpers_reject_one_sided_links():
    x = np.array([[0.0, 0.0], [20.0, 0.0], [18.0, 1.1]])
    with pytest.raises(ValueError, match="symmetric"):
        link_pairs(visible(x, EXACT["cone"]))
    with pytest.raises(ValueError, match="positions"):
        noisy_scans(x, np.zeros((2, 2), dtype=bool), PAPER, np.random.default_rng(0))


# ---------------------------------------------------------------- localization and determinism


@pytest.mark.parametrize("dim", [2, 3])
def test_localization_fix_stays_in_its_ball(dim):
    x = np.random.default_rng(1).uniform(0, 100, (5000, dim))
    fix = localization_fixes(x, 2.0, np.random.default_rng(2))
    err = np.linalg.norm(fix - x, axis=1)
    assert err.max() <= 2.0 + 1e-12 and err.max() > 1.98
    # Uniform in the ball: the share inside half the radius is (1/2)^dim.
    assert abs((err < 1.0).mean() - 0.5**dim) < 0.03
    np.testing.assert_array_equal(localization_fixes(x, 0.0, np.random.default_rng(2)), x)
    with pytest.raises(ValueError, match="fix_error"):
        localization_fixes(x, -1.0, np.random.default_rng(2))


@RULES
def test_same_seed_same_frame_bit_for_bit(occ):
    x = scatter(np.random.default_rng(4), 80, 5.0)
    model = SensorModel(30.0, 0.9, 12.0, D, occ)
    a, b = sense(x, model, np.random.default_rng(42)), sense(x, model, np.random.default_rng(42))
    for field in ("visible", "links", "pairs"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert all(np.array_equal(s, t) for s, t in zip(a.scans, b.scans, strict=True))
    c = sense(x, model, np.random.default_rng(43))
    assert not all(np.array_equal(s, t) for s, t in zip(a.scans, c.scans, strict=True))
    np.testing.assert_array_equal(
        localization_fixes(x, 1.0, np.random.default_rng(7)),
        localization_fixes(x, 1.0, np.random.default_rng(7)),
    )
