"""The world's range finder (world_server/rangefinder.py): ray casting by hand and against a
plain-loop oracle, bounded noise, its own random stream, and the wire's quantization.

And the promise to scenarios without beams: the world draws exactly what it drew before, so a
scenario whose beams no robot uses moves exactly as the same scenario without them.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quietswarm.simulation import simulate
from swarm_contract.scenario import parse_scenario
from swarm_contract.wall_specs import RangefinderSpec
from swarm_contract.wire import quantize_ranges
from tests.helpers import ROOT
from world_server.ground_truth import WorldCore
from world_server.rangefinder import beam_directions, noisy_readings, quantize, true_ranges

D = 1.5
WALL = np.array([[[5.0, -10.0], [5.0, 10.0]]])      # x = 5, y in [-10, 10]


def test_beams_by_hand():
    spec = RangefinderSpec(beams=8, range=30.0, range_error=0.0)
    t = true_ranges(np.array([[0.0, 0.0]]), spec, WALL, D)[0]
    assert t[0] == pytest.approx(5.0)                    # along +x
    assert t[1] == pytest.approx(5.0 * math.sqrt(2))     # 45 deg
    assert t[2] == math.inf                              # +y: parallel, never meets it
    assert t[4] == math.inf                              # -x: away from it


def test_disks_block_beams_unless_told_not_to():
    x = np.array([[0.0, 0.0], [3.0, 0.0]])
    blocking = RangefinderSpec(beams=8, range=30.0, range_error=0.0, disks_block=True)
    assert true_ranges(x, blocking, WALL, D)[0, 0] == pytest.approx(3.0 - D / 2)
    assert true_ranges(x, blocking, WALL, D)[1, 4] == pytest.approx(3.0 - D / 2)   # and back
    clear = RangefinderSpec(beams=8, range=30.0, range_error=0.0, disks_block=False)
    assert true_ranges(x, clear, WALL, D)[0, 0] == pytest.approx(5.0)


def _oracle(x, spec, walls, diameter):
    """The first hit of every beam, one beam, one wall, one disk at a time."""
    out = np.full((len(x), spec.beams), np.inf)
    for i, p in enumerate(x):
        for b in range(spec.beams):
            a = 2 * math.pi * b / spec.beams
            u = (math.cos(a), math.sin(a))
            for (ax, ay), (bx, by) in walls:
                dx, dy = bx - ax, by - ay
                den = u[0] * dy - u[1] * dx
                if den == 0:
                    continue
                fx, fy = ax - p[0], ay - p[1]
                with np.errstate(over="ignore"):
                    t, s = (fx * dy - fy * dx) / den, (fx * u[1] - fy * u[0]) / den
                if t >= 0 and 0 <= s <= 1:
                    out[i, b] = min(out[i, b], t)
            if spec.disks_block:
                for j, q in enumerate(x):
                    if j == i:
                        continue
                    fx, fy = q[0] - p[0], q[1] - p[1]
                    along = fx * u[0] + fy * u[1]
                    perp2 = fx * fx + fy * fy - along * along
                    r = diameter / 2
                    if along > 0 and perp2 <= r * r:
                        out[i, b] = min(out[i, b], along - math.sqrt(r * r - perp2))
    return out


@st.composite
def worlds(draw):
    n = draw(st.integers(1, 6))
    spots = draw(st.lists(st.tuples(st.floats(-20, 20), st.floats(-20, 20)), min_size=n, max_size=n,
                          unique=True))
    x = np.array(spots, dtype=float)
    for i in range(n):                   # disks apart (the world keeps them so)
        for j in range(i):
            if np.linalg.norm(x[i] - x[j]) < D:
                x[i] = x[j] + np.array([D * (1 + i), 0.0])
    walls = draw(st.lists(st.tuples(st.tuples(st.floats(-30, 30), st.floats(-30, 30)),
                                    st.tuples(st.floats(-30, 30), st.floats(-30, 30))), max_size=6))
    walls = [w for w in walls if w[0] != w[1]]
    spec = RangefinderSpec(beams=draw(st.sampled_from([4, 12, 36])), range=draw(st.floats(5.0, 40.0)),
                           range_error=0.0, disks_block=draw(st.booleans()))
    return x, np.array(walls, dtype=float).reshape(-1, 2, 2), spec


@settings(max_examples=150)
@given(worlds())
def test_the_vectorised_beams_equal_the_plain_loop(world):
    x, walls, spec = world
    fast = true_ranges(x, spec, walls, D)
    slow = _oracle(x, spec, walls, D)
    near = slow <= spec.range                       # beyond the range both may differ: unused
    assert np.allclose(np.where(near, fast, 0.0), np.where(near, slow, 0.0), atol=1e-9)
    assert np.array_equal(fast <= spec.range, near)


@settings(max_examples=100)
@given(worlds(), st.floats(0.0, 2.0), st.integers(0, 2**32 - 1))
def test_readings_stay_within_their_bound(world, error, seed):
    x, walls, spec = world
    spec = RangefinderSpec(spec.beams, spec.range, min(error, spec.range / 2), spec.disks_block)
    true = true_ranges(x, spec, walls, D)
    read = noisy_readings(true, spec, np.random.default_rng(seed))
    hit = true <= spec.range
    assert np.all(read[~hit] == spec.range)          # no return: exactly the range
    assert np.all(np.abs(read[hit] - true[hit]) <= spec.range_error + 1e-12)
    assert np.all((read >= 0.0) & (read <= spec.range))


@settings(max_examples=200)
@given(st.lists(st.floats(-5.0, 60.0), min_size=1, max_size=80), st.floats(1.0, 50.0))
def test_numpy_quantization_is_the_wire_quantization(readings, range_max):
    fast = quantize(np.array([readings]), range_max)[0].tobytes()
    assert fast == quantize_ranges(readings, range_max)


def _raw(name: str) -> dict:
    return tomllib.loads((ROOT / "scenarios" / name).read_text())


def test_beams_draw_from_their_own_stream():
    """Stream 2 (scan noise, shuffles, fixes) draws the same with and without beams."""
    raw = _raw("paper_corridor.toml")
    plain, beams = parse_scenario(raw), parse_scenario({**raw, "rangefinder": {}})
    a, b = WorldCore(plain), WorldCore(beams)
    for _ in range(3):
        oa, ob = a.observe(), b.observe()
        assert oa.ranges is None and ob.ranges.shape == (10, 72) and ob.ranges.dtype == np.dtype("<u2")
        assert all(np.array_equal(p, q) for p, q in zip(oa.scans, ob.scans))
        assert np.array_equal(oa.fixes, ob.fixes) and np.array_equal(oa.pairs, ob.pairs)


def test_beams_no_robot_uses_change_nothing():
    """With [rangefinder] but the wall term off and no autonomous switching, the robots steer as
    without beams: the same positions, bit for bit."""
    raw = _raw("paper_corridor.toml")
    plain = simulate(parse_scenario(raw, steps=150))
    unused = simulate(parse_scenario({**raw, "rangefinder": {"beams": 36},
                                      "steering": {**raw["steering"], "wall_slide": False}},
                                     steps=150))
    assert np.array_equal(plain.positions, unused.positions)


def test_directions_are_the_robots_directions():
    from robot_agent.beams import BeamRing
    assert np.allclose(beam_directions(72), np.array(BeamRing.of(72, 30.0).directions), atol=1e-15)
