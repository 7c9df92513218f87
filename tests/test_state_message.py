"""The public state message (swarm_contract/state.py) and the mode replay (swarm_contract/mode_replay.py):
round trips, every malformed form refused with its counter name, modes equal to the analysis's."""

from __future__ import annotations

import math

import msgpack
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from quietswarm.analysis.formation import replay_plan
from swarm_contract.mode_replay import UNKNOWN, ModeTracker, cost_names, replay_modes
from swarm_contract.specs import SwitchPlanSpec, TriggerSpec
from swarm_contract.state import (STATE_VERSION, TIMING_KEYS, End, Scene, State, decode_observation,
                                  encode_end, encode_scene, encode_state)
from swarm_contract.wire import WireError

N = 5
TIMING = {key: 0.001 * (i + 1) for i, key in enumerate(TIMING_KEYS)}


def a_state(**kw) -> State:
    fields = dict(run="r1", step=7, t_s=1.25,
                  positions=np.arange(N * 2, dtype=np.float32).reshape(N, 2) / 3,
                  links=np.array([[0, 1], [1, 4], [2, 3]], np.uint16),
                  applied=np.array([1, 0, 1, 1, 0], bool), held=np.array([1, 1, 1, 1, 0], bool),
                  modes=np.array([0, 1, 1, UNKNOWN, 0], np.uint8),
                  latency_s=np.array([0.004, np.nan, 0.002, 0.003, np.nan], np.float32),
                  timing=TIMING, refused=2)
    return State(**{**fields, **kw})


def a_scene() -> Scene:
    return Scene(run="r1", name="corridor", n=N, dim=2, leader=4, dt_s=0.04, steps=100,
                 mode="realtime", robot_diameter=1.5,
                 walls=np.array([[[0, 0], [10, 0]], [[10, 0], [10, 5]]], np.float32),
                 waypoints=np.array([[5, 5], [9, 1]], np.float32),
                 costs=("amorphous", "line_east"), kinds=("spacing", "line"))


def test_state_round_trip():
    sent = a_state()
    got = decode_observation(encode_state(sent))
    assert isinstance(got, State)
    assert (got.run, got.step, got.t_s, got.refused, got.timing) == ("r1", 7, 1.25, 2, TIMING)
    np.testing.assert_array_equal(got.positions, sent.positions)
    np.testing.assert_array_equal(got.links, sent.links)
    np.testing.assert_array_equal(got.applied, sent.applied)
    np.testing.assert_array_equal(got.held, sent.held)
    np.testing.assert_array_equal(got.modes, sent.modes)
    np.testing.assert_array_equal(got.latency_s, sent.latency_s)     # NaN where none


def test_scene_and_end_round_trip():
    got = decode_observation(encode_scene(a_scene()))
    assert isinstance(got, Scene) and got.costs == ("amorphous", "line_east")
    assert got.walls.shape == (2, 2, 2) and got.waypoints.tolist() == [[5, 5], [9, 1]]
    assert decode_observation(encode_end(End("r1", 99, "completed"))) == End("r1", 99, "completed")


def test_state_is_compact():
    # 300 robots, 1,500 links: 8 bytes a robot for positions, 4 a link, ~2 a robot besides
    n, m = 300, 1500
    rng = np.random.default_rng(0)
    i = rng.integers(0, n - 1, m)
    state = a_state(positions=rng.uniform(-50, 50, (n, 2)), links=np.stack([i, i + 1], 1),
                    applied=np.ones(n, bool), held=np.ones(n, bool), modes=np.zeros(n, np.uint8),
                    latency_s=np.full(n, 0.003))
    size = len(encode_state(state))
    assert size < 8 * n + 4 * m + 6 * n + 400, size


def _raw(**changes) -> bytes:
    obj = msgpack.unpackb(encode_state(a_state()), raw=False)
    obj.update(changes)
    for key in [k for k, v in changes.items() if v is ...]:
        del obj[key]
    return msgpack.packb(obj, use_bin_type=True)


@pytest.mark.parametrize("payload, kind", [
    (b"\xc1", "undecodable"),
    (msgpack.packb([1, 2]), "undecodable"),
    (b"\x00" * (9 << 20), "too_large"),
    (_raw(v=STATE_VERSION + 1), "version"),
    (_raw(type="scan"), "type"),
    (_raw(extra=1), "field"),
    (_raw(refused=...), "field"),
    (_raw(step=-1), "field"),
    (_raw(n=4), "field"),                                           # lengths no longer match
    (_raw(positions=b"\x00" * 39), "field"),
    (_raw(positions=np.full(10, np.inf, "<f4").tobytes()), "non_finite"),
    (_raw(positions=[0.0] * 10), "field"),                           # a list, not bytes
    (_raw(links=np.array([[1, 0]], "<u2").tobytes()), "field"),       # i > j
    (_raw(links=np.array([[0, 5]], "<u2").tobytes()), "field"),       # j >= n
    (_raw(links=b"\x00\x00\x01"), "field"),
    (_raw(applied=b""), "field"),
    (_raw(latency_s=np.full(5, -1.0, "<f4").tobytes()), "field"),
    (_raw(latency_s=np.full(5, np.inf, "<f4").tobytes()), "field"),
    (_raw(timing={"wait_s": 0.0}), "field"),
    (_raw(timing={**TIMING, "wait_s": math.nan}), "non_finite"),
    (_raw(t_s="soon"), "field"),
])
def test_malformed_state_is_refused_by_kind(payload, kind):
    with pytest.raises(WireError) as err:
        decode_observation(payload)
    assert err.value.kind == kind


def test_malformed_scene_is_refused():
    obj = msgpack.unpackb(encode_scene(a_scene()), raw=False)
    for change in ({"walls": b"\x00" * 12}, {"leader": N}, {"kinds": ["spacing"]},
                   {"waypoints": b"\x00" * 4}, {"dt_s": -1.0}):
        with pytest.raises(WireError) as err:
            decode_observation(msgpack.packb({**obj, **change}, use_bin_type=True))
        assert err.value.kind == "field", change


@given(st.binary(max_size=300))
def test_garbage_never_escapes_as_anything_but_wire_error(data):
    try:
        decode_observation(data)
    except WireError:
        pass


# ---------------------------------------------------------------- modes

HALF = TriggerSpec("halfplane", point=(0.0, 0.0), normal=(1.0, 0.0))
DISK = TriggerSpec("disk", center=(5.0, 0.0), radius=1.0)
PLAN = SwitchPlanSpec("a", ((HALF, "b"), (DISK, "a")))


def test_switches_fire_in_order_one_per_period():
    tracker = ModeTracker(2, {0: PLAN, 1: PLAN}, ["a", "b"])
    inside_both = np.array([[5.0, 0.0], [-3.0, 0.0]])       # slot 0 is past both triggers
    assert tracker.modes.tolist() == [0, 0]
    assert tracker.update(inside_both).tolist() == [1, 0]   # one switch a period
    assert tracker.update(inside_both).tolist() == [0, 0]   # then the next
    assert tracker.update(inside_both).tolist() == [0, 0]   # and no more


def test_a_slot_without_plan_is_unknown():
    assert ModeTracker(3, {0: PLAN}, ["a", "b"]).update(np.zeros((3, 2))).tolist() == [1, UNKNOWN, UNKNOWN]


def test_cost_names_take_the_costs_first_then_plan_names():
    assert cost_names({0: PLAN}, ["z", "b"]) == ["z", "b", "a"]


@given(st.lists(st.tuples(st.floats(-10, 10), st.floats(-10, 10)), min_size=1, max_size=40))
def test_replay_modes_equals_the_analysis_replay(track):
    track = np.array(track)                                  # (T, 2), one robot
    names = ["a", "b"]
    modes = replay_modes(track[:, None, :], {0: PLAN}, names)
    assert [names[i] for i in modes[:, 0]] == replay_plan(PLAN, track)
