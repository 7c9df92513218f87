"""The bus's bounded decoding, shared by every message of the contract (swarm_contract/wire.py
for the robots', swarm_contract/state.py for the public state): hard limits, the one msgpack
map decoder, and the field checkers that name what is wrong. A failure is a ``WireError``
whose ``kind`` is the counter a receiver drops the message under."""

from __future__ import annotations

import math
from typing import Any

import msgpack
from swarm_contract.errors import BadInput

# Hard ceilings, far above any real message: 10,000 neighbours in a scan is already absurd.
MAX_MESSAGE_BYTES = 1 << 20
MAX_ARRAY_LEN = 10_000
MAX_MAP_LEN = 64
MAX_STR_LEN = 4_096
MAX_DIM = 3


class WireError(BadInput):
    """A message that must be dropped; ``kind`` names the counter it belongs to."""

    def __init__(self, kind: str, message: str):
        super().__init__(f"{kind}: {message}")
        self.kind = kind


Vector = tuple[float, ...]


def unpack_map(payload: bytes, max_bytes: int, max_array_len: int, max_bin_len: int) -> dict[str, Any]:
    """A msgpack map, decoded within hard limits (the buffer, arrays, maps, strings, bytes),
    or WireError ``too_large`` / ``undecodable``: the one decoder of every bus message."""
    if len(payload) > max_bytes:
        raise WireError("too_large", f"{len(payload)} bytes > {max_bytes}")
    try:
        # unpackb has no buffer limit of its own: the length check above is that limit.
        obj = msgpack.unpackb(payload, raw=False, strict_map_key=True, use_list=True,
                              max_array_len=max_array_len, max_map_len=MAX_MAP_LEN,
                              max_str_len=MAX_STR_LEN, max_bin_len=max_bin_len, max_ext_len=0)
    except ValueError as exc:   # msgpack's limit errors are ValueErrors too
        raise WireError("undecodable", f"not a msgpack message ({exc})") from None
    except Exception as exc:    # ExtraData, FormatError, StackError, ...
        raise WireError("undecodable", f"not a msgpack message ({type(exc).__name__})") from None
    if not isinstance(obj, dict):
        raise WireError("undecodable", f"expected a map, got {type(obj).__name__}")
    return obj


def _int(obj: dict, key: str, lo: int = 0, hi: int = (1 << 63) - 1) -> int:
    value = obj[key]
    if type(value) is not int or not lo <= value <= hi:
        raise WireError("field", f"{key!r} must be an integer in [{lo}, {hi}], got {value!r}")
    return value


def _float(obj: dict, key: str) -> float:
    value = obj[key]
    if type(value) not in (int, float):
        raise WireError("field", f"{key!r} must be a number, got {type(value).__name__}")
    if not math.isfinite(value):
        raise WireError("non_finite", f"{key!r} is {value!r}")
    return float(value)


def _str(obj: dict, key: str) -> str:
    value = obj[key]
    if not isinstance(value, str):
        raise WireError("field", f"{key!r} must be a string, got {type(value).__name__}")
    return value


_NUMBERS = {int, float}


def _vector(value: Any, what: str, dim: int | None = None) -> Vector:
    if not isinstance(value, list) or not 1 <= len(value) <= MAX_DIM:
        raise WireError("field", f"{what} must be a list of 1..{MAX_DIM} numbers")
    if dim is not None and len(value) != dim:
        raise WireError("field", f"{what} has {len(value)} coordinates, expected {dim}")
    for x in value:
        if type(x) not in (int, float):
            raise WireError("field", f"{what} holds a {type(x).__name__}, not a number")
        if not math.isfinite(x):
            raise WireError("non_finite", f"{what} holds {x!r}")
    return tuple(float(x) for x in value)


def _points(value: Any, dim: int) -> tuple[Vector, ...]:
    """A scan's points: the rules of _vector for every point, checked in bulk (a robot decodes
    one scan a period, and per-point checks were most of that work). Anything the bulk test
    does not pass goes through _vector point by point, which names what is wrong."""
    if not isinstance(value, list):
        raise WireError("field", "'points' must be a list of vectors")
    # tuple() of a list, not of a generator: CPython builds a tuple from a generator at size 10
    # and resizes it, so a freed N-point tuple went to the free list for size N and never came
    # back out of it, 2,000 per size: a robot's memory grew for an hour (docs/performance.md).
    if all(type(p) is list and len(p) == dim for p in value):
        flat = [x for p in value for x in p]
        if {type(x) for x in flat} <= _NUMBERS and math.isfinite(sum(flat)):
            return tuple([tuple(map(float, p)) for p in value])
    return tuple([_vector(p, "a scan point", dim) for p in value])


def _map(obj: dict, key: str, fields: set[str]) -> dict | None:
    """A nested map with exactly these fields, or None where the message holds nil."""
    value = obj[key]
    if value is None:
        return None
    if not isinstance(value, dict) or set(value) != fields:
        raise WireError("field", f"{key!r} must be nil or a map of {sorted(fields)}")
    return value
