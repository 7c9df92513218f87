"""The cone rule in C (world_server/_cone.c) against the numpy path it stands in for and the
plain-loop oracle; and the numpy path itself, which runs where the C kernel was not built."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from world_server import sensing, sensing_reference as ref
from world_server.sensing import SensorModel, visible

D = 1.5
EXACT = SensorModel(dmax=30.0, range_error=0.0, angle_error_deg=0.0, robot_diameter=D)
kernel = pytest.mark.skipif(sensing._cone_kernel is None, reason="world_server._cone was not built")


def numpy_visible(x: np.ndarray, model: SensorModel) -> np.ndarray:
    saved, sensing._cone_kernel = sensing._cone_kernel, None
    try:
        return visible(x, model)
    finally:
        sensing._cone_kernel = saved


def lattice(side: int, spacing: float) -> np.ndarray:
    return np.stack(np.meshgrid(np.arange(float(side)), np.arange(float(side))), -1).reshape(-1, 2) * spacing


@kernel
@settings(max_examples=60, deadline=None, database=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 40), spacing=st.floats(0.5, 12.0),
       dim=st.sampled_from([2, 3]), dmax=st.floats(3.0, 40.0))
def test_kernel_matches_numpy_and_reference(seed, n, spacing, dim, dmax):
    # No minimum gap: overlapping disks (d <= r, a 90-degree cone) come up too.
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, spacing * n ** (1 / dim), (n, dim))
    model = SensorModel(dmax=dmax, range_error=0.0, angle_error_deg=0.0, robot_diameter=D)
    got = visible(x, model)
    np.testing.assert_array_equal(got, ref.visible(x, model))
    np.testing.assert_array_equal(got, numpy_visible(x, model))


@kernel
@pytest.mark.parametrize("spacing", [1.0, 2.0, 4.0, 6.0])
def test_kernel_on_lattice_ties_and_coincident_robots(spacing):
    x = lattice(6, spacing)
    x[7] = x[3]                 # coincident: hides everything farther from either
    np.testing.assert_array_equal(visible(x, EXACT), ref.visible(x, EXACT))


@kernel
def test_kernel_matches_numpy_in_a_dense_swarm():
    # ~190 robots in range of each, as scenarios/scale.toml contracts to (the numpy path takes
    # its two-stage test there); too big for the oracle.
    rng = np.random.default_rng(7)
    x = lattice(25, 3.7) + rng.uniform(-0.8, 0.8, (625, 2))
    assert sensing._padded(625, *sensing._close_pairs(x, 30.0))[3].mean() > 150
    np.testing.assert_array_equal(visible(x, EXACT), numpy_visible(x, EXACT))


@kernel
def test_kernel_refuses_buffers_that_do_not_match():
    x = np.zeros((3, 2))
    ia, ib, dist = np.array([0]), np.array([1]), np.array([1.0])
    out = np.zeros((3, 3), dtype=bool)
    with pytest.raises(ValueError, match="do not match"):
        sensing._cone_kernel(x, ia, ib, dist, out, 4, 2, 1, 0.75)
    with pytest.raises(ValueError, match="out of range"):
        sensing._cone_kernel(x, ia, np.array([5]), dist, out, 3, 2, 1, 0.75)


def test_numpy_path_matches_reference_where_no_kernel_runs():
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 40, (60, 2))
    np.testing.assert_array_equal(numpy_visible(x, EXACT), ref.visible(x, EXACT))
    dense = lattice(12, 2.0)
    dense += rng.uniform(-0.2, 0.2, dense.shape) * (np.arange(len(dense)) % 2)[:, None]
    np.testing.assert_array_equal(numpy_visible(dense, EXACT), ref.visible(dense, EXACT))
