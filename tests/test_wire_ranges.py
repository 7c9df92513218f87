"""The wire's optional fields for walls in the scan: a scan's readings (a bin of uint16), a
welcome's walls / autonomous / robust_clamp; round trips, malformed input refused by kind, and
messages without them exactly as before."""

from __future__ import annotations

import math

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_contract.specs import CostSpec, SwitchPlanSpec
from swarm_contract.wall_specs import AutonomousSpec, ClampNoiseSpec, WallSpec, quantization_error
from swarm_contract.wire import (WIRE_VERSION, RobotParams, Scan, Welcome, WireError, decode_reply,
                                 decode_scan, encode_scan, encode_welcome, pack_scan, quantize_ranges)

WALLS = WallSpec(beams=8, range=30.0, range_error=0.1, robot_radius=0.75, margin=0.25, slide=True,
                 scan_range_error=0.9, scan_angle_deg=12.0)


def test_a_scan_with_readings_round_trips_to_the_quantization():
    ranges = (0.0, 1.0, 2.5, 29.99, 30.0, 12.345678, 7.0, 30.0)
    scan = Scan(3, 7, 0.5, ((1.0, 2.0),), (4.0, 5.0), ranges)
    back = decode_scan(encode_scan(scan, 30.0), 2, WALLS)
    assert back.points == scan.points and back.fix == scan.fix
    assert back.ranges[0] == 0.0 and back.ranges[4] == 30.0 and back.ranges[7] == 30.0
    assert all(abs(a - b) <= quantization_error(30.0) + 1e-12 for a, b in zip(back.ranges, ranges))


def test_the_readings_are_compact():
    scan = Scan(0, 0, 0.0, (), (0.0, 0.0), (10.0,) * 72)
    walls72 = WallSpec(72, 30.0, 0.1, 0.75, 0.25)
    payload = encode_scan(scan, 30.0)
    plain = encode_scan(Scan(0, 0, 0.0, (), (0.0, 0.0)))
    assert len(payload) - len(plain) <= 2 * 72 + 12     # 144 bytes of bin, a key, a header
    assert len(decode_scan(payload, 2, walls72).ranges) == 72


def test_a_scan_without_readings_is_as_before():
    scan = Scan(1, 2, 0.0, ((1.0, 0.0),), (0.0, 0.0))
    payload = encode_scan(scan)
    assert set(msgpack.unpackb(payload)) == {"v", "type", "slot", "seq", "t_s", "points", "fix"}
    assert decode_scan(payload, 2) == scan and decode_scan(payload, 2).ranges is None
    assert pack_scan(1, 2, 0.0, [[1.0, 0.0]], [0.0, 0.0]) == payload


def _scan_with(ranges):
    return msgpack.packb({"v": WIRE_VERSION, "type": "scan", "slot": 0, "seq": 0, "t_s": 0.0,
                          "points": [], "fix": [0.0, 0.0], "ranges": ranges}, use_bin_type=True)


@pytest.mark.parametrize("bad, why", [
    (b"\x00" * 15, "bytes"),                 # 8 beams need 16 bytes
    ([1.0] * 8, "bin"),                      # a list is not the field's type
    ("text", "bin"),
])
def test_malformed_readings_are_refused_by_kind(bad, why):
    with pytest.raises(WireError, match=why) as caught:
        decode_scan(_scan_with(bad), 2, WALLS)
    assert caught.value.kind == "field"


def test_readings_must_match_the_robot():
    with_ranges = _scan_with(b"\x00" * 16)
    with pytest.raises(WireError, match="unexpected \\['ranges'\\]"):
        decode_scan(with_ranges, 2)                     # a robot without beams
    without = encode_scan(Scan(0, 0, 0.0, (), (0.0, 0.0)))
    with pytest.raises(WireError, match="missing \\['ranges'\\]"):
        decode_scan(without, 2, WALLS)                  # a robot with beams
    with pytest.raises(ValueError, match="beam range"):
        encode_scan(Scan(0, 0, 0.0, (), (0.0, 0.0), (1.0,)))


def _params(**extra) -> RobotParams:
    return RobotParams(dim=2, dt_s=0.04, dm=29.1, gamma=0.12,
                       costs={"amorphous": CostSpec("spacing", d0=10.0)},
                       plan=SwitchPlanSpec("amorphous"), leader_path=None, **extra)


def test_a_welcome_carries_walls_autonomous_and_the_robust_clamp():
    params = _params(walls=WALLS, autonomous=AutonomousSpec(), robust_clamp=ClampNoiseSpec(0.9, 12.0))
    back = decode_reply(encode_welcome(Welcome(4, 99, params)))
    assert back.params == params


def test_a_welcome_without_them_is_as_before():
    raw = msgpack.unpackb(encode_welcome(Welcome(0, 1, _params())))
    assert set(raw["params"]) == {"dim", "dt_s", "dm", "gamma", "costs", "plan", "leader_path",
                                  "free_clock"}


@pytest.mark.parametrize("field, value, named", [
    ("walls", {"beams": 7}, "walls.margin: missing"),
    ("walls", {**WALLS.to_dict(), "beams": 7}, "walls.beams"),
    ("walls", {**WALLS.to_dict(), "colour": 1}, "walls.colour"),
    ("autonomous", {"wide_width": 5.0, "narrow_width": 9.0}, "autonomous.wide_width"),
    ("robust_clamp", {"range_error": -1.0, "angle_error_deg": 12.0}, "robust_clamp.range_error"),
])
def test_a_malformed_welcome_field_is_refused_naming_it(field, value, named):
    raw = msgpack.unpackb(encode_welcome(Welcome(0, 1, _params(walls=WALLS))))
    raw["params"][field] = value
    with pytest.raises(WireError, match=named.replace(".", "\\.")) as caught:
        decode_reply(msgpack.packb(raw, use_bin_type=True))
    assert caught.value.kind == "field"


def test_autonomous_without_walls_is_refused():
    raw = msgpack.unpackb(encode_welcome(Welcome(0, 1, _params())))
    raw["params"]["autonomous"] = AutonomousSpec().to_dict()
    with pytest.raises(WireError, match="needs walls"):
        decode_reply(msgpack.packb(raw, use_bin_type=True))


@settings(max_examples=300)
@given(st.binary(max_size=300) | st.builds(_scan_with, st.binary(max_size=40)))
def test_decoding_with_walls_raises_only_wire_errors(payload):
    try:
        scan = decode_scan(payload, 2, WALLS)
    except WireError:
        return
    assert len(scan.ranges) == 8 and all(0.0 <= r <= 30.0 and math.isfinite(r) for r in scan.ranges)


@settings(max_examples=200)
@given(st.lists(st.floats(0.0, 30.0), min_size=8, max_size=8))
def test_quantization_error_is_half_a_step(ranges):
    back = decode_scan(_scan_with(quantize_ranges(ranges, 30.0)), 2, WALLS).ranges
    assert max(abs(a - b) for a, b in zip(back, ranges)) <= quantization_error(30.0) + 1e-12
