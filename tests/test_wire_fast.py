"""The period's two messages read in C (swarm_contract/_wire_fast.c) against the Python decoders:
the same values for every form msgpack may give them, and never a message the Python decoder
refuses, damaged ones included."""

from __future__ import annotations

import math
import struct

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_contract import wire
from swarm_contract.wire import WIRE_VERSION, WireError, decode_command, decode_scan, pack_command, pack_scan

pytest.importorskip("swarm_contract._wire_fast", reason="the C reader was not built (no C compiler)")

coord = st.floats(-40.0, 40.0, allow_nan=False)
point = st.one_of(st.tuples(coord, coord), st.tuples(st.sampled_from([-3.0, 0.0, 4.0]), st.sampled_from([0.0, 3.0])))
points = st.lists(point, max_size=24)
number = st.one_of(st.floats(allow_nan=False, allow_infinity=False), st.integers(-2**63, 2**63 - 1))


def _view(payload: bytes):
    return wire.plain_scan(payload)


def _unpacked(view) -> list[tuple[float, float]]:
    flat = struct.unpack(f"{len(view[4]) // 8}d", view[4])
    return list(zip(flat[0::2], flat[1::2]))


def _python_takes(payload: bytes) -> bool:
    try:
        decode_scan(payload, 2)
        return True
    except WireError:
        return False


def _damaged(payload: bytes, data) -> bytes:
    out = bytearray(payload)
    cut = data.draw(st.sampled_from(["flip", "truncate", "append"]))
    if cut == "flip":
        out[data.draw(st.integers(0, len(out) - 1))] = data.draw(st.integers(0, 255))
    elif cut == "truncate":
        out = out[:data.draw(st.integers(0, len(out) - 1))]
    else:
        out += bytes(data.draw(st.lists(st.integers(0, 255), min_size=1, max_size=4)))
    return bytes(out)


@settings(max_examples=300, deadline=None)
@given(points, st.tuples(coord, coord), st.integers(0, 2**63 - 1), st.integers(0, 2**63 - 1),
       st.floats(0, 1e6))
def test_the_c_reader_gives_the_python_decoders_fields(pts, fix, slot, seq, t_s):
    payload = pack_scan(slot, seq, t_s, [list(p) for p in pts], list(fix))
    scan, view = decode_scan(payload, 2), _view(payload)
    assert view is not None
    assert (view[0], view[1], view[2], view[3]) == (scan.slot, scan.seq, scan.t_s, scan.fix)
    assert _unpacked(view) == list(scan.points)


@settings(max_examples=200, deadline=None)
@given(points, st.permutations(["v", "type", "slot", "seq", "t_s", "points", "fix"]),
       st.booleans(), st.booleans())
def test_any_key_order_and_number_form_the_python_decoder_takes(pts, order, single, as_ints):
    # msgpack's other encodings of the same values: float32, integers for coordinates, keys in any order
    values = {"v": WIRE_VERSION, "type": "scan", "slot": 5, "seq": 9, "t_s": 2,
              "points": [[round(x) if as_ints else x for x in p] for p in pts], "fix": [1, -2.5]}
    payload = msgpack.packb({k: values[k] for k in order}, use_single_float=single)
    scan, view = decode_scan(payload, 2), _view(payload)
    assert view is not None
    assert (view[0], view[1], view[2], view[3]) == (scan.slot, scan.seq, scan.t_s, scan.fix)
    assert _unpacked(view) == list(scan.points)


@settings(max_examples=500, deadline=None)
@given(points, st.data())
def test_a_damaged_scan_is_taken_only_where_python_takes_it(pts, data):
    payload = _damaged(pack_scan(1, 2, 0.5, [list(p) for p in pts], [0.0, 0.0]), data)
    view = _view(payload)
    if view is not None:
        assert _python_takes(payload)
        scan = decode_scan(payload, 2)
        assert (view[0], view[1], view[3]) == (scan.slot, scan.seq, scan.fix)
        assert _unpacked(view) == list(scan.points)


@pytest.mark.parametrize("body, why", [
    ({"v": WIRE_VERSION, "type": "scan", "slot": 1, "seq": 1, "t_s": 0.0, "points": [], "fix": [0.0, 0.0],
      "ranges": b"\x00\x00"}, "a range finder's readings"),
    ({"v": WIRE_VERSION, "type": "scan", "slot": 1, "seq": 1, "t_s": 0.0, "points": [[0.0, 0.0, 0.0]],
      "fix": [0.0, 0.0]}, "a 3-D point"),
    ({"v": WIRE_VERSION, "type": "scan", "slot": 1, "seq": -1, "t_s": 0.0, "points": [], "fix": [0.0, 0.0]},
     "a negative sequence"),
    ({"v": WIRE_VERSION, "type": "scan", "slot": 1, "seq": 1, "t_s": True, "points": [], "fix": [0.0, 0.0]},
     "a boolean time"),
    ({"v": WIRE_VERSION, "type": "scan", "slot": 1, "seq": 1, "t_s": 0.0, "points": [[math.inf, 0.0]],
      "fix": [0.0, 0.0]}, "an infinite coordinate"),
    ({"v": WIRE_VERSION - 1, "type": "scan", "slot": 1, "seq": 1, "t_s": 0.0, "points": [], "fix": [0.0, 0.0]},
     "another wire version"),
    ({"v": WIRE_VERSION, "type": "cmd", "slot": 1, "seq": 1, "t_s": 0.0, "points": [], "fix": [0.0, 0.0]},
     "another message type"),
])
def test_what_is_not_a_plain_scan_is_left_to_python(body, why):
    assert _view(msgpack.packb(body)) is None, why


def _python_command(payload: bytes):
    """decode_command without the C reader."""
    reader, wire._wire_fast = wire._wire_fast, None
    try:
        return decode_command(payload, 2)
    finally:
        wire._wire_fast = reader


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**63 - 1), st.integers(0, 2**63 - 1), st.integers(0, 2**63 - 1), st.tuples(number, number),
       number, number, number)
def test_a_command_reads_as_the_python_decoder_reads_it(slot, lease, seq, step, compute_s, heard_at, sent_at):
    payload = pack_command(slot, lease, seq, step, compute_s, heard_at, sent_at)
    assert wire._wire_fast.command_view(payload, WIRE_VERSION, wire.MAX_MESSAGE_BYTES) is not None
    assert decode_command(payload, 2) == _python_command(payload)


@settings(max_examples=500, deadline=None)
@given(st.data())
def test_a_damaged_command_is_refused_as_the_python_decoder_refuses_it(data):
    payload = _damaged(pack_command(3, 99, 12, (0.5, -0.25), 1e-4, 10.0, 10.001), data)
    try:
        python = _python_command(payload)
    except WireError as exc:
        with pytest.raises(WireError) as fast:
            decode_command(payload, 2)
        assert (fast.value.kind, str(fast.value)) == (exc.kind, str(exc))
    else:
        assert decode_command(payload, 2) == python


def test_a_three_d_command_is_left_to_python():
    payload = pack_command(1, 2, 3, (0.1, 0.2, 0.3), 0.0, 0.0, 0.0)
    assert wire._wire_fast.command_view(payload, WIRE_VERSION, wire.MAX_MESSAGE_BYTES) is None
    assert decode_command(payload, 3).step == (0.1, 0.2, 0.3)


def test_unknown_keys_of_both_kinds_are_a_field_error():
    # msgpack lets a peer send bin keys beside str ones; naming them must not fail to compare
    body = {"v": WIRE_VERSION, "type": "cmd", "slot": 1, "lease": 2, "seq": 3, "step": [0.0, 0.0],
            "compute_s": 0.0, "heard_at": 0.0, "sent_at": 0.0, b"x": 1, "y": 2}
    with pytest.raises(WireError) as refused:
        decode_command(msgpack.packb(body), 2)
    assert refused.value.kind == "field" and "unexpected" in str(refused.value)


def test_an_array_header_longer_than_the_scan_is_left_to_python():
    head = msgpack.packb({"v": WIRE_VERSION, "type": "scan", "slot": 1, "seq": 1, "t_s": 0.0,
                          "fix": [0.0, 0.0]})
    payload = bytes([head[0] + 1]) + head[1:] + msgpack.packb("points") + b"\xdd\x00\x00\x27\x10"
    assert _view(payload) is None and not _python_takes(payload)
