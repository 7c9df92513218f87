"""The run's public state on ``{prefix}/state``: what a read-only observer (``swarm view``) gets.

Three messages share the key, each a msgpack map with its own version ``v`` (STATE_VERSION,
independent of the robots' WIRE_VERSION) and a ``type``:

    scene   what does not change in a run: its name, n, dim, leader, dt, walls, the leader's
            waypoints, the cost names a mode index refers to. Sent once a second, so an
            observer that comes late has it within a second.
    state   one period: positions, links, who moved, who holds a slot, each robot's mode
            (the cost its plan gives on its true track: swarm_contract/mode_replay.py), each slot's
            scan-to-command latency and the world's own times.
    events  joins, leaves and faults the world wrote to its record since the last one (sent
            before the period's state, only while someone listens; each a type, kind, slot,
            world time and a short text: swarm_contract/event_words.py).
    end     the run is over, and why.

Arrays travel as little-endian byte strings (``<f4`` positions, ``<u2`` link pairs, bit-packed
flags): 8 bytes a robot plus 4 a link, not the 9-byte floats of a list. Any language reads them
with its own byte-order tools, no numpy needed. Every field, its type and unit:
docs/wire.md, section 12.

The decoder trusts nothing, like swarm_contract/wire.py's: a bounded buffer, exact fields,
byte lengths that match n and dim, finite numbers, link ends in range. A failure raises
``WireError`` with a counter name (``undecodable``, ``version``, ``type``, ``field``,
``non_finite``, ``too_large``) for the receiver to count and drop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import msgpack
import numpy as np

from swarm_contract.wire_fields import MAX_DIM, WireError, _int, _str, unpack_map
from swarm_contract.wire_fields import _float as _wire_float

STATE_VERSION = 1
MAX_STATE_BYTES = 8 << 20       # 65,535 robots in 3-D and ~1.5 M links still fit
MAX_ROBOTS = 65_535             # link ends travel as uint16
MAX_NAMES = 254                 # mode 255 means "no plan" (swarm_contract.mode_replay.UNKNOWN)
# The world's own times of one period, seconds (docs/record-format.md, `timing`).
TIMING_KEYS = ("wait_s", "late_s", "woke_s", "held_s", "stall_s", "apply_s", "move_s",
               "sense_s", "publish_s", "slip_s")


@dataclass(frozen=True)
class Scene:
    run: str                    # tells one run from the next on the same prefix
    name: str                   # the scenario's name
    n: int
    dim: int
    leader: int
    dt_s: float
    steps: int                  # periods asked for
    mode: str                   # "realtime", "lockstep", "free_running"
    robot_diameter: float
    walls: np.ndarray           # (w, 2, 2) float32, world frame
    waypoints: np.ndarray       # (p, dim) float32: the leader's path
    costs: tuple[str, ...]      # what a mode index names
    kinds: tuple[str, ...]      # each cost's kind ("spacing", "line", ...; "" if unknown)


@dataclass(frozen=True)
class State:
    run: str
    step: int
    t_s: float                  # world clock when the period closed, s
    positions: np.ndarray       # (n, dim) float32 ground truth after the period's motion
    links: np.ndarray           # (m, 2) uint16, i < j: the mutual sensing links
    applied: np.ndarray         # (n,) bool: whose command moved it this period
    held: np.ndarray            # (n,) bool: which slots a process holds
    modes: np.ndarray           # (n,) uint8 index into Scene.costs (255: no plan)
    latency_s: np.ndarray       # (n,) float32 scan published -> command arrived, NaN: none
    timing: dict[str, float] = field(default_factory=dict)   # TIMING_KEYS, s
    refused: int = 0            # answers refused as stale since the previous period

    @property
    def n(self) -> int:
        return len(self.positions)


EVENT_TYPES = ("join", "leave", "fault")
MAX_EVENTS = 200                # per message (more wait for the next one)


@dataclass(frozen=True)
class Event:
    type: str                   # "join", "leave", "fault"
    kind: str                   # the fault's kind ("crash", "drop", ...); "" for joins and leaves
    slot: int                   # -1: none
    t_s: float                  # world clock, s
    detail: str                 # "pid 4242 on host-a", "liveliness lost", ...


@dataclass(frozen=True)
class Events:
    run: str
    step: int                   # the period whose state follows (they happened before it)
    events: tuple[Event, ...]


@dataclass(frozen=True)
class End:
    run: str
    step: int                   # the last step, -1 if none
    reason: str                 # the summary's reason: "completed", "interrupted", ...


# ---------------------------------------------------------------- encoding

def _pack(type_: str, body: dict[str, Any]) -> bytes:
    return msgpack.packb({"v": STATE_VERSION, "type": type_, **body}, use_bin_type=True)


def _bits(flags: np.ndarray) -> bytes:
    return np.packbits(np.asarray(flags, dtype=bool), bitorder="little").tobytes()


def encode_scene(m: Scene) -> bytes:
    return _pack("scene", {
        "run": m.run, "name": m.name, "n": m.n, "dim": m.dim, "leader": m.leader,
        "dt_s": float(m.dt_s), "steps": m.steps, "mode": m.mode,
        "robot_diameter": float(m.robot_diameter),
        "walls": np.asarray(m.walls, "<f4").reshape(-1, 2, 2).tobytes(),
        "waypoints": np.asarray(m.waypoints, "<f4").reshape(-1, m.dim).tobytes(),
        "costs": list(m.costs), "kinds": list(m.kinds)})


def encode_state(m: State) -> bytes:
    return pack_state(m.run, m.step, m.t_s, m.positions, m.links, m.applied, m.held, m.modes,
                      m.latency_s, m.timing, m.refused)


def pack_state(run: str, step: int, t_s: float, positions: np.ndarray, links: np.ndarray,
               applied: np.ndarray, held: np.ndarray, modes: np.ndarray, latency_s: np.ndarray,
               timing: dict[str, float], refused: int) -> bytes:
    """A state straight from the world's arrays (no State object on its loop)."""
    n, dim = np.shape(positions)
    return _pack("state", {
        "run": run, "step": int(step), "t_s": float(t_s), "n": int(n), "dim": int(dim),
        "positions": np.asarray(positions, "<f4").tobytes(),
        "links": np.asarray(links, "<u2").reshape(-1, 2).tobytes(),
        "applied": _bits(applied), "held": _bits(held),
        "modes": np.asarray(modes, np.uint8).tobytes(),
        "latency_s": np.asarray(latency_s, "<f4").tobytes(),
        "timing": {key: float(timing.get(key) or 0.0) for key in TIMING_KEYS},
        "refused": int(refused)})


def encode_events(m: Events) -> bytes:
    return _pack("events", {"run": m.run, "step": int(m.step), "events": [
        {"type": e.type, "kind": e.kind, "slot": int(e.slot), "t_s": float(e.t_s), "detail": e.detail}
        for e in m.events[:MAX_EVENTS]]})


def encode_end(m: End) -> bytes:
    return _pack("end", {"run": m.run, "step": m.step, "reason": m.reason})


# ---------------------------------------------------------------- decoding

FIELDS = {
    "scene": {"run", "name", "n", "dim", "leader", "dt_s", "steps", "mode", "robot_diameter",
              "walls", "waypoints", "costs", "kinds"},
    "state": {"run", "step", "t_s", "n", "dim", "positions", "links", "applied", "held", "modes",
              "latency_s", "timing", "refused"},
    "events": {"run", "step", "events"},
    "end": {"run", "step", "reason"},
}
EVENT_FIELDS = {"type", "kind", "slot", "t_s", "detail"}


def _unpack(payload: bytes) -> dict[str, Any]:
    obj = unpack_map(payload, MAX_STATE_BYTES, MAX_NAMES, MAX_STATE_BYTES)
    if type(obj.get("v")) is not int or obj["v"] != STATE_VERSION:
        raise WireError("version", f"state version {obj.get('v')!r}, this build reads {STATE_VERSION}")
    kind = obj.get("type")
    if kind not in FIELDS:
        raise WireError("type", f"expected a scene, state, events or end message, got {kind!r}")
    keys = set(obj) - {"v", "type"}
    if keys != FIELDS[kind]:
        missing, extra = sorted(FIELDS[kind] - keys), sorted(keys - FIELDS[kind])
        raise WireError("field", f"{kind}: missing {missing}, unexpected {extra}")
    return obj


def _float(obj: dict, key: str, lo: float = -math.inf) -> float:
    value = _wire_float(obj, key)           # a finite number, as the robots' messages check it
    if value < lo:
        raise WireError("field", f"{key!r} must be >= {lo}, got {value!r}")
    return value


def _array(obj: dict, key: str, dtype: str, count: int = -1, group: int = 1) -> np.ndarray:
    """A byte string of exactly `count` items of `dtype` (any whole number of `group`-item
    rows where count is -1), as a read-only numpy array."""
    raw = obj[key]
    if not isinstance(raw, bytes):
        raise WireError("field", f"{key!r} must be a byte string, got {type(raw).__name__}")
    size = np.dtype(dtype).itemsize
    if count >= 0 and len(raw) != count * size:
        raise WireError("field", f"{key!r} holds {len(raw)} bytes, expected {count * size}")
    if len(raw) % (size * group):
        raise WireError("field", f"{key!r} holds {len(raw)} bytes, not whole rows of "
                                 f"{group} {dtype}")
    return np.frombuffer(raw, dtype=dtype)


def _flags(obj: dict, key: str, n: int) -> np.ndarray:
    packed = _array(obj, key, "u1", (n + 7) // 8)
    return np.unpackbits(packed, count=n, bitorder="little").astype(bool)


def _finite(values: np.ndarray, key: str) -> np.ndarray:
    if not np.isfinite(values).all():
        raise WireError("non_finite", f"{key!r} holds a value that is not finite")
    return values


def _names(obj: dict, key: str) -> tuple[str, ...]:
    raw = obj[key]
    if not isinstance(raw, list) or not all(isinstance(x, str) for x in raw):
        raise WireError("field", f"{key!r} must be a list of strings")
    return tuple(raw)


def decode_observation(payload: bytes) -> Scene | State | Events | End:
    """Any message on the state key; raises WireError (its ``kind`` names the counter)."""
    obj = _unpack(payload)
    decoders: dict[str, Callable[[dict], Scene | State | Events | End]] = {
        "scene": _scene, "state": _state, "events": _events, "end": _end}
    return decoders[obj["type"]](obj)


def _events(obj: dict) -> Events:
    raw = obj["events"]
    if not isinstance(raw, list) or len(raw) > MAX_EVENTS:
        raise WireError("field", f"'events' must be a list of at most {MAX_EVENTS} maps")
    out = []
    for e in raw:
        if not isinstance(e, dict) or set(e) != EVENT_FIELDS:
            raise WireError("field", f"an event must be a map of exactly {', '.join(sorted(EVENT_FIELDS))}")
        if e["type"] not in EVENT_TYPES:
            raise WireError("field", f"event type {e['type']!r}: not one of {', '.join(EVENT_TYPES)}")
        out.append(Event(type=e["type"], kind=_str(e, "kind"), slot=_int(e, "slot", -1, MAX_ROBOTS),
                         t_s=_float(e, "t_s"), detail=_str(e, "detail")))
    return Events(run=_str(obj, "run"), step=_int(obj, "step"), events=tuple(out))


def _scene(obj: dict) -> Scene:
    n, dim = _int(obj, "n", 1, MAX_ROBOTS), _int(obj, "dim", 1, MAX_DIM)
    costs, kinds = _names(obj, "costs"), _names(obj, "kinds")
    if len(kinds) != len(costs):
        raise WireError("field", f"'kinds' names {len(kinds)} costs, 'costs' {len(costs)}")
    walls = _finite(_array(obj, "walls", "<f4", group=4), "walls").reshape(-1, 2, 2)
    waypoints = _finite(_array(obj, "waypoints", "<f4", group=dim), "waypoints").reshape(-1, dim)
    return Scene(run=_str(obj, "run"), name=_str(obj, "name"), n=n, dim=dim,
                 leader=_int(obj, "leader", 0, n - 1), dt_s=_float(obj, "dt_s", 0.0),
                 steps=_int(obj, "steps"), mode=_str(obj, "mode"),
                 robot_diameter=_float(obj, "robot_diameter", 0.0), walls=walls,
                 waypoints=waypoints, costs=costs, kinds=kinds)


def _state(obj: dict) -> State:
    n, dim = _int(obj, "n", 1, MAX_ROBOTS), _int(obj, "dim", 1, MAX_DIM)
    positions = _finite(_array(obj, "positions", "<f4", n * dim), "positions").reshape(n, dim)
    links = _array(obj, "links", "<u2", group=2).reshape(-1, 2)
    if len(links) and not ((links[:, 0] < links[:, 1]) & (links[:, 1] < n)).all():
        raise WireError("field", f"'links' must be pairs i < j < {n}")
    latency = _array(obj, "latency_s", "<f4", n)
    if np.isinf(latency).any() or (latency < 0).any():      # NaN: no command, kept
        raise WireError("field", "'latency_s' must be >= 0 and finite, or NaN for none")
    timing = obj["timing"]
    if not isinstance(timing, dict) or set(timing) != set(TIMING_KEYS):
        raise WireError("field", f"'timing' must hold exactly {', '.join(TIMING_KEYS)}")
    return State(run=_str(obj, "run"), step=_int(obj, "step"), t_s=_float(obj, "t_s"),
                 positions=positions, links=links, applied=_flags(obj, "applied", n),
                 held=_flags(obj, "held", n), modes=_array(obj, "modes", "u1", n),
                 latency_s=latency, timing={key: _float(timing, key) for key in TIMING_KEYS},
                 refused=_int(obj, "refused"))


def _end(obj: dict) -> End:
    return End(run=_str(obj, "run"), step=_int(obj, "step", -1), reason=_str(obj, "reason"))
