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

import threading
from dataclasses import dataclass
from typing import Any

import msgpack

# The limits, the decoder and the field checkers; imported from here too, as they always were.
from swarm_contract.wire_fields import (MAX_ARRAY_LEN, MAX_DIM, MAX_MAP_LEN, MAX_MESSAGE_BYTES,  # noqa: F401
                                        MAX_STR_LEN, Vector, WireError, _float, _int, _map, _points,
                                        _str, _vector, unpack_map)
from swarm_contract.specs import CostSpec, FreeClockSpec, LeaderPathSpec, SpecError, SwitchPlanSpec
from swarm_contract.wall_specs import (AutonomousSpec, ClampNoiseSpec, WallSpec, dequantize_ranges,
                                       quantize_ranges)

try:    # the period's two messages read in C (swarm_contract/_wire_fast.c), where it was built
    import swarm_contract._wire_fast as _wire_fast
except ImportError:
    _wire_fast = None
C_READER = _wire_fast is not None       # plain_scan can read scans (and decode_command reads in C)

# 2: commands carry the robot's clock readings, joins its boot id
# 3: the locked bus: a welcome carries the tenancy and its credential, a join may claim a slot
# 4: walls sensed: a scan may carry range-finder readings, a welcome the beams, autonomous
#    switching and the robust clamp, a line cost its `ahead_deg` (all optional: absent, as in 3)
WIRE_VERSION = 4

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
    host_newcomers: tuple[Credential, ...] = ()     # --hosts: each robot host's own newcomer


@dataclass(frozen=True)
class Refusal:
    reason: str
    retry: bool = False     # asking again may help (every free slot reserved for now); optional on the wire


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
    # `retry` only where it is true: a refusal without it carries the same bytes as before
    return _pack("refusal", {"reason": m.reason, **({"retry": True} if m.retry else {})})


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
                               "observer_password": m.observer_password,
                               **({"host_newcomers": {c.user: c.password for c in m.host_newcomers}}
                                  if m.host_newcomers else {})})


def encode_stop(m: Stop) -> bytes:
    return _pack("stop", {"reason": m.reason})


# ---------------------------------------------------------------- decoding

def _unpack(payload: bytes, type_: str, fields: set[str], optional: frozenset[str] | set[str] = frozenset()
            ) -> dict[str, Any]:
    obj = unpack_map(payload, MAX_MESSAGE_BYTES, MAX_ARRAY_LEN, MAX_STR_LEN)
    if type(obj.get("v")) is not int or obj["v"] != WIRE_VERSION:
        raise WireError("version", f"wire version {obj.get('v')!r}, this build speaks {WIRE_VERSION}")
    if obj.get("type") != type_:
        raise WireError("type", f"expected a {type_!r} message, got {obj.get('type')!r}")
    keys = set(obj) - {"v", "type"} - (optional & set(obj))
    if keys != fields:
        # (by repr: a peer may send bin keys beside str ones, which do not compare)
        missing, extra = sorted(fields - keys), sorted(keys - fields, key=repr)
        raise WireError("field", f"{type_}: missing {missing}, unexpected {extra}")
    return obj


def decode_join_request(payload: bytes) -> JoinRequest:
    obj = _unpack(payload, "join", {"pid", "host", "zid", "boot_id", "claim"})
    claim = _map(obj, "claim", {"slot", "lease"})
    return JoinRequest(pid=_int(obj, "pid"), host=_str(obj, "host"), zid=_str(obj, "zid"),
                       boot_id=_str(obj, "boot_id"),
                       claim=None if claim is None else Claim(_int(claim, "slot"), _int(claim, "lease")))


def decode_reply(payload: bytes) -> Welcome | Refusal:
    """A join reply: a welcome with a slot, or a refusal that says why."""
    try:
        obj = _unpack(payload, "refusal", {"reason"}, optional={"retry"})
        if "retry" in obj and obj["retry"] is not True:
            raise WireError("field", f"'retry' must be true where present, got {obj['retry']!r}")
        return Refusal(reason=_str(obj, "reason"), retry="retry" in obj)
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
                                 f"unexpected {sorted(set(raw) - expected - optional, key=repr)}")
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


def plain_scan(payload: bytes) -> tuple | None:
    """A plain 2-D scan (no range readings) read in C: (slot, seq, t_s, fix, points as 2n native
    doubles in a bytes object), the values decode_scan(payload, 2) gives; None where it is not
    plain or the C reader was not built (decode_scan then decodes it, or says what is wrong)."""
    return None if _wire_fast is None else _wire_fast.scan_view(payload, WIRE_VERSION, MAX_MESSAGE_BYTES,
                                                                MAX_ARRAY_LEN)


def decode_command(payload: bytes, dim: int) -> Command:
    if dim == 2 and _wire_fast is not None:     # the world's intake: the Python decoder's values, in C
        view = _wire_fast.command_view(payload, WIRE_VERSION, MAX_MESSAGE_BYTES)
        if view is not None:
            return Command(*view)
    obj = _unpack(payload, "cmd", {"slot", "lease", "seq", "step", "compute_s", "heard_at", "sent_at"})
    return Command(slot=_int(obj, "slot"), lease=_int(obj, "lease"), seq=_int(obj, "seq"),
                   step=_vector(obj["step"], "'step'", dim), compute_s=_float(obj, "compute_s"),
                   heard_at=_float(obj, "heard_at"), sent_at=_float(obj, "sent_at"))


def decode_bus_table(payload: bytes) -> BusTable:
    obj = _unpack(payload, "bus_table", {"slots", "tenancies", "secret", "newcomer_password",
                                         "observer_password"}, optional={"host_newcomers"})
    secret = obj["secret"]
    if not isinstance(secret, bytes) or len(secret) < 16:
        raise WireError("field", "'secret' must be bin of 16 bytes or more")
    hosts = obj.get("host_newcomers", {})
    if not isinstance(hosts, dict) or not all(isinstance(u, str) and isinstance(p, str) for u, p in hosts.items()):
        raise WireError("field", "'host_newcomers' must be a map of user to password")
    host_newcomers = tuple(Credential(u, p) for u, p in hosts.items())
    return BusTable(_int(obj, "slots", 1, 1 << 20), _int(obj, "tenancies", 1, 1 << 10), secret,
                    _str(obj, "newcomer_password"), _str(obj, "observer_password"), host_newcomers)


def decode_stop(payload: bytes) -> Stop:
    obj = _unpack(payload, "stop", {"reason"})
    return Stop(reason=_str(obj, "reason"))
