"""The wire contract between the world server and robot processes, defined once.

Every message is a msgpack map with ``v`` (the wire version) and ``type``. Decoders trust
nothing: msgpack's own limits bound the buffer, arrays and maps; then every field is checked for
presence, type and finiteness, and unknown fields are refused. A failure raises ``WireError``
whose ``kind`` is a short counter name (``undecodable``, ``version``, ``field``, ...), so the
receiver can count it by kind, drop the message and go on.

Vectors travel as lists of floats; a scan's points as a list of such lists (an outside tool can
read them without knowing numpy). A scan's range-finder readings, where the scenario has beams,
travel as one bin of little-endian uint16 fractions of the beam range (docs/wire.md, 4.2).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any

import msgpack

from swarm_contract.specs import CostSpec, FreeClockSpec, LeaderPathSpec, SpecError, SwitchPlanSpec
from swarm_contract.wall_specs import (AutonomousSpec, ClampNoiseSpec, WallSpec, dequantize_ranges,
                                       quantize_ranges)

# 2: commands carry the robot's clock readings, joins its boot id
# 3: the locked bus: a welcome carries the tenancy and its credential, a join may claim a slot
# 4: walls sensed: a scan may carry range-finder readings, a welcome the beams, autonomous
#    switching and the robust clamp, a line cost its `ahead_deg` (all optional: absent, as in 3)
WIRE_VERSION = 4

# Hard ceilings, far above any real message: 10,000 neighbours in a scan is already absurd.
MAX_MESSAGE_BYTES = 1 << 20
MAX_ARRAY_LEN = 10_000
MAX_MAP_LEN = 64
MAX_STR_LEN = 4_096
MAX_DIM = 3


class WireError(ValueError):
    """A message that must be dropped; ``kind`` names the counter it belongs to."""

    def __init__(self, kind: str, message: str):
        super().__init__(f"{kind}: {message}")
        self.kind = kind


Vector = tuple[float, ...]


# ---------------------------------------------------------------- messages

@dataclass(frozen=True)
class Claim:
    """The slot a robot holds, proved by its lease: on the locked bus a robot asking again
    (after a silence) from its slot's session cannot be told apart by its session id."""
    slot: int
    lease: int


@dataclass(frozen=True)
class JoinRequest:
    pid: int
    host: str
    zid: str
    boot_id: str = ""   # the robot's kernel boot id: the same as the world's means one monotonic
    #                     clock, so the robot's clock readings in its commands can be compared
    claim: Claim | None = None


@dataclass(frozen=True)
class Credential:
    """A Zenoh user name and password (usrpwd): on the locked bus, one tenancy of one slot."""
    user: str
    password: str


@dataclass(frozen=True)
class RobotParams:
    """What a robot is told on joining: everything it needs, nothing about the others."""
    dim: int
    dt_s: float
    dm: float                      # dmax - range error: the constraint radius of Theorem 1
    gamma: float                   # gain of the gradient step (11)
    costs: dict[str, CostSpec]     # named costs this robot may switch between
    plan: SwitchPlanSpec           # its group's pre-loaded switch locations
    leader_path: LeaderPathSpec | None   # set for the (hidden) leader only
    free_clock: FreeClockSpec | None = None   # set in free-running runs: the robot's own clock
    walls: WallSpec | None = None             # set where the scenario has a range finder
    autonomous: AutonomousSpec | None = None  # set where followers switch on their own
    robust_clamp: ClampNoiseSpec | None = None  # set where steps are clamped against the noise


@dataclass(frozen=True)
class Welcome:
    slot: int
    lease: int          # secret of this tenancy of the slot; every command must carry it
    params: RobotParams
    tenancy: int | None = None          # locked bus: which time the slot is given out (its keys)
    credential: Credential | None = None    # locked bus: reopen the session as this user


@dataclass(frozen=True)
class BusTable:
    """The locked bus's users of one run, for a robot host's router to enforce the world's
    access-control list for its robots: each tenancy's password is derived from `secret`."""
    slots: int
    tenancies: int
    secret: bytes
    newcomer_password: str
    observer_password: str


@dataclass(frozen=True)
class Refusal:
    reason: str


@dataclass(frozen=True)
class Scan:
    slot: int
    seq: int            # the period this scan opens; the answering command must carry it
    t_s: float          # world clock at publication, seconds since the run started
    points: tuple[Vector, ...]   # relative positions of sensed robots, robot frame, unlabeled
    fix: Vector         # own world position with bounded noise: for switching and the path only
    ranges: tuple[float, ...] | None = None   # range-finder readings, beam b at angle 2 pi b / B;
    #                                           present only where the scenario has beams


@dataclass(frozen=True)
class Command:
    slot: int
    lease: int
    seq: int            # the scan this command answers
    step: Vector        # displacement the robot asks for, its own frame (= world axes)
    compute_s: float = 0.0   # the robot's own time from scan arrival to publish (timing studies)
    heard_at: float = 0.0    # the robot's monotonic clock when the scan arrived, s
    sent_at: float = 0.0     # ... and just before it published this command


@dataclass(frozen=True)
class Stop:
    reason: str


# ---------------------------------------------------------------- encoding

_packers = threading.local()     # one msgpack.Packer per thread: packb makes a new one per call


def _pack(type_: str, body: dict[str, Any]) -> bytes:
    # The same bytes as msgpack.packb(..., use_bin_type=True), which makes a Packer, and its
    # 256 KiB buffer, for every message. One Packer per thread, its buffer 1 KiB to start (it
    # grows as a message needs; at its default size it cost each robot 256 KB for two threads):
    # 0.3 ms less CPU for the world's round of 1,000 scans (benchmarks: docs/performance.md).
    packer = getattr(_packers, "packer", None)
    if packer is None:
        packer = _packers.packer = msgpack.Packer(use_bin_type=True, buf_size=1024)
    return packer.pack({"v": WIRE_VERSION, "type": type_, **body})


def encode_join_request(m: JoinRequest) -> bytes:
    claim = None if m.claim is None else {"slot": m.claim.slot, "lease": m.claim.lease}
    return _pack("join", {"pid": m.pid, "host": m.host, "zid": m.zid, "boot_id": m.boot_id,
                          "claim": claim})


def encode_welcome(m: Welcome) -> bytes:
    p = m.params
    params = {
        "dim": p.dim, "dt_s": p.dt_s, "dm": p.dm, "gamma": p.gamma,
        "costs": {name: spec.to_dict() for name, spec in p.costs.items()},
        "plan": p.plan.to_dict(),
        "leader_path": None if p.leader_path is None else p.leader_path.to_dict(),
        "free_clock": None if p.free_clock is None else p.free_clock.to_dict(),
    }
    # Optional: only where the scenario has them, so a welcome without them is as before.
    if p.walls is not None:
        params["walls"] = p.walls.to_dict()
    if p.autonomous is not None:
        params["autonomous"] = p.autonomous.to_dict()
    if p.robust_clamp is not None:
        params["robust_clamp"] = p.robust_clamp.to_dict()
    credential = (None if m.credential is None else
                  {"user": m.credential.user, "password": m.credential.password})
    return _pack("welcome", {"slot": m.slot, "lease": m.lease, "params": params,
                             "tenancy": m.tenancy, "credential": credential})


def encode_refusal(m: Refusal) -> bytes:
    return _pack("refusal", {"reason": m.reason})


def encode_scan(m: Scan, range_max: float | None = None) -> bytes:
    """`range_max`: the beam range, needed where the scan has readings (they are quantized)."""
    ranges = None
    if m.ranges is not None:
        if range_max is None:
            raise ValueError("encode_scan: a scan with readings needs the beam range to quantize them")
        ranges = quantize_ranges(m.ranges, range_max)
    return pack_scan(m.slot, m.seq, m.t_s, [list(p) for p in m.points], list(m.fix), ranges)


def pack_scan(slot: int, seq: int, t_s: float, points: list[list[float]], fix: list[float],
              ranges: bytes | None = None) -> bytes:
    """A scan straight from lists (the world's hot path: no Scan object, no tuple copies).
    `ranges`: the readings already quantized (quantize_ranges), or None: no field at all."""
    body = {"slot": slot, "seq": seq, "t_s": t_s, "points": points, "fix": fix}
    if ranges is not None:
        body["ranges"] = ranges
    return _pack("scan", body)


def encode_command(m: Command) -> bytes:
    return pack_command(m.slot, m.lease, m.seq, m.step, m.compute_s, m.heard_at, m.sent_at)


def pack_command(slot: int, lease: int, seq: int, step: Vector, compute_s: float,
                 heard_at: float, sent_at: float) -> bytes:
    """A command straight from its fields (the robot's hot path: no Command object)."""
    return _pack("cmd", {"slot": slot, "lease": lease, "seq": seq, "step": list(step),
                         "compute_s": compute_s, "heard_at": heard_at, "sent_at": sent_at})


def encode_bus_table(m: BusTable) -> bytes:
    return _pack("bus_table", {"slots": m.slots, "tenancies": m.tenancies, "secret": m.secret,
                               "newcomer_password": m.newcomer_password,
                               "observer_password": m.observer_password})


def encode_stop(m: Stop) -> bytes:
    return _pack("stop", {"reason": m.reason})


# ---------------------------------------------------------------- decoding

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


def _unpack(payload: bytes, type_: str, fields: set[str]) -> dict[str, Any]:
    obj = unpack_map(payload, MAX_MESSAGE_BYTES, MAX_ARRAY_LEN, MAX_STR_LEN)
    if type(obj.get("v")) is not int or obj["v"] != WIRE_VERSION:
        raise WireError("version", f"wire version {obj.get('v')!r}, this build speaks {WIRE_VERSION}")
    if obj.get("type") != type_:
        raise WireError("type", f"expected a {type_!r} message, got {obj.get('type')!r}")
    keys = set(obj) - {"v", "type"}
    if keys != fields:
        missing, extra = sorted(fields - keys), sorted(keys - fields)
        raise WireError("field", f"{type_}: missing {missing}, unexpected {extra}")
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


def decode_join_request(payload: bytes) -> JoinRequest:
    obj = _unpack(payload, "join", {"pid", "host", "zid", "boot_id", "claim"})
    claim = _map(obj, "claim", {"slot", "lease"})
    return JoinRequest(pid=_int(obj, "pid"), host=_str(obj, "host"), zid=_str(obj, "zid"),
                       boot_id=_str(obj, "boot_id"),
                       claim=None if claim is None else Claim(_int(claim, "slot"), _int(claim, "lease")))


def decode_reply(payload: bytes) -> Welcome | Refusal:
    """A join reply: a welcome with a slot, or a refusal that says why."""
    try:
        obj = _unpack(payload, "refusal", {"reason"})
        return Refusal(reason=_str(obj, "reason"))
    except WireError as exc:
        if exc.kind != "type":
            raise
    obj = _unpack(payload, "welcome", {"slot", "lease", "params", "tenancy", "credential"})
    raw = obj["params"]
    if not isinstance(raw, dict):
        raise WireError("field", "'params' must be a map")
    expected = {"dim", "dt_s", "dm", "gamma", "costs", "plan", "leader_path", "free_clock"}
    optional = {"walls", "autonomous", "robust_clamp"}
    if not expected <= set(raw) <= expected | optional:
        raise WireError("field", f"params: missing {sorted(expected - set(raw))}, "
                                 f"unexpected {sorted(set(raw) - expected - optional)}")
    try:
        if not isinstance(raw["costs"], dict):
            raise SpecError("params.costs must be a map of name -> cost")
        costs = {str(name): CostSpec.from_dict(spec, f"costs.{name}")
                 for name, spec in raw["costs"].items()}
        plan = SwitchPlanSpec.from_dict(raw["plan"], "plan")
        path = None if raw["leader_path"] is None else LeaderPathSpec.from_dict(raw["leader_path"], "leader_path")
        clock = None if raw["free_clock"] is None else FreeClockSpec.from_dict(raw["free_clock"], "free_clock")
        walls = WallSpec.from_dict(raw["walls"], "walls") if "walls" in raw else None
        auto = AutonomousSpec.from_dict(raw["autonomous"], "autonomous") if "autonomous" in raw else None
        if auto is not None and walls is None:
            raise SpecError("autonomous: needs walls (a range finder) to switch on")
        robust = (ClampNoiseSpec.from_dict(raw["robust_clamp"], "robust_clamp")
                  if "robust_clamp" in raw else None)
    except SpecError as exc:
        raise WireError("field", str(exc)) from None
    params = RobotParams(dim=_int(raw, "dim", 1, MAX_DIM), dt_s=_float(raw, "dt_s"),
                         dm=_float(raw, "dm"), gamma=_float(raw, "gamma"),
                         costs=costs, plan=plan, leader_path=path, free_clock=clock,
                         walls=walls, autonomous=auto, robust_clamp=robust)
    unknown = {plan.initial, *(name for _, name in plan.switches)} - set(costs)
    if unknown:
        raise WireError("field", f"plan names costs {sorted(unknown)} that are not in params.costs")
    credential = _map(obj, "credential", {"user", "password"})
    return Welcome(slot=_int(obj, "slot"), lease=_int(obj, "lease"), params=params,
                   tenancy=None if obj["tenancy"] is None else _int(obj, "tenancy"),
                   credential=None if credential is None else
                   Credential(_str(credential, "user"), _str(credential, "password")))


def decode_scan(payload: bytes, dim: int, walls: WallSpec | None = None) -> Scan:
    """`walls`: the robot's range finder (from its welcome); the scan must then carry readings
    for exactly its beams, and without one it must carry none."""
    fields = {"slot", "seq", "t_s", "points", "fix"}
    obj = _unpack(payload, "scan", fields if walls is None else fields | {"ranges"})
    ranges = None
    if walls is not None:
        if not isinstance(obj["ranges"], bytes):
            raise WireError("field", f"'ranges' must be a bin, got {type(obj['ranges']).__name__}")
        try:
            ranges = dequantize_ranges(obj["ranges"], walls.beams, walls.range)
        except ValueError as exc:
            raise WireError("field", str(exc)) from None
    return Scan(slot=_int(obj, "slot"), seq=_int(obj, "seq"), t_s=_float(obj, "t_s"),
                points=_points(obj["points"], dim), fix=_vector(obj["fix"], "'fix'", dim),
                ranges=ranges)


def decode_command(payload: bytes, dim: int) -> Command:
    obj = _unpack(payload, "cmd", {"slot", "lease", "seq", "step", "compute_s", "heard_at", "sent_at"})
    return Command(slot=_int(obj, "slot"), lease=_int(obj, "lease"), seq=_int(obj, "seq"),
                   step=_vector(obj["step"], "'step'", dim), compute_s=_float(obj, "compute_s"),
                   heard_at=_float(obj, "heard_at"), sent_at=_float(obj, "sent_at"))


def decode_bus_table(payload: bytes) -> BusTable:
    obj = _unpack(payload, "bus_table", {"slots", "tenancies", "secret", "newcomer_password",
                                         "observer_password"})
    secret = obj["secret"]
    if not isinstance(secret, bytes) or len(secret) < 16:
        raise WireError("field", "'secret' must be bin of 16 bytes or more")
    return BusTable(_int(obj, "slots", 1, 1 << 20), _int(obj, "tenancies", 1, 1 << 10), secret,
                    _str(obj, "newcomer_password"), _str(obj, "observer_password"))


def decode_stop(payload: bytes) -> Stop:
    obj = _unpack(payload, "stop", {"reason"})
    return Stop(reason=_str(obj, "reason"))
