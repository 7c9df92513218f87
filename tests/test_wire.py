"""The wire contract: round trips of every message, malformed input refused by kind, a fuzz
test that decoders never raise anything but WireError, and the key expressions."""

from __future__ import annotations

import math

import msgpack
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarm_contract.keys import Keys
from swarm_contract.specs import CostSpec, LeaderPathSpec, SwitchPlanSpec, TriggerSpec
from swarm_contract.wire import (BusTable, Claim, Credential, decode_bus_table, encode_bus_table, MAX_ARRAY_LEN,
                                 MAX_MESSAGE_BYTES, WIRE_VERSION, Command, JoinRequest,
                                 Refusal, RobotParams, Scan, Stop, Welcome, WireError, decode_command,
                                 decode_join_request, decode_reply, decode_scan, decode_stop, encode_command,
                                 encode_join_request, encode_refusal, encode_scan, encode_stop,
                                 encode_welcome)

FUZZ = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def pack(obj) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)


def msg(type_: str, **body) -> bytes:
    return pack({"v": WIRE_VERSION, "type": type_, **body})


# ---------------------------------------------------------------- strategies

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
positive = st.floats(min_value=1e-6, max_value=1e6, allow_nan=False)
uint = st.integers(min_value=0, max_value=(1 << 63) - 1)
text = st.text(max_size=40)
dims = st.sampled_from([2, 3])


def vectors(dim: int):
    return st.tuples(*([finite] * dim))


def nonzero_vectors(dim: int):
    return vectors(dim).filter(lambda v: any(v))


@st.composite
def scans(draw, dim=None):
    dim = dim or draw(dims)
    points = draw(st.lists(vectors(dim), max_size=25))
    return dim, Scan(slot=draw(uint), seq=draw(uint), t_s=draw(finite), points=tuple(points),
                     fix=draw(vectors(dim)))


@st.composite
def commands(draw):
    dim = draw(dims)
    return dim, Command(slot=draw(uint), lease=draw(uint), seq=draw(uint),
                        step=draw(vectors(dim)), compute_s=draw(finite))


@st.composite
def cost_specs(draw, dim: int):
    kind = draw(st.sampled_from(["max_distance", "spacing", "line"]))
    if kind == "spacing":
        return CostSpec("spacing", d0=draw(positive))
    if kind == "line":
        return CostSpec("line", d1=draw(positive), beta=draw(st.floats(0, 10)),
                        direction=draw(nonzero_vectors(dim)))
    return CostSpec("max_distance")


@st.composite
def trigger_specs(draw, dim: int):
    if draw(st.booleans()):
        return TriggerSpec("halfplane", point=draw(vectors(dim)), normal=draw(nonzero_vectors(dim)))
    return TriggerSpec("disk", center=draw(vectors(dim)), radius=draw(positive))


@st.composite
def welcomes(draw):
    dim = draw(dims)
    names = draw(st.lists(st.text(min_size=1, max_size=12), min_size=1, max_size=4, unique=True))
    costs = {name: draw(cost_specs(dim)) for name in names}
    switches = draw(st.lists(st.tuples(trigger_specs(dim), st.sampled_from(names)), max_size=4))
    plan = SwitchPlanSpec(draw(st.sampled_from(names)), tuple(switches))
    path = draw(st.none() | st.builds(
        LeaderPathSpec, waypoints=st.lists(vectors(dim), min_size=1, max_size=5).map(tuple),
        step_length=positive, tolerance=positive))
    params = RobotParams(dim=dim, dt_s=draw(positive), dm=draw(positive), gamma=draw(positive),
                         costs=costs, plan=plan, leader_path=path)
    secure = draw(st.booleans())
    return Welcome(slot=draw(uint), lease=draw(uint), params=params,
                   tenancy=draw(uint) if secure else None,
                   credential=Credential(draw(text), draw(text)) if secure else None)


# ---------------------------------------------------------------- round trips

@given(scans())
@settings(deadline=None)
def test_scan_round_trip(case):
    dim, scan = case
    assert decode_scan(encode_scan(scan), dim) == scan


@given(commands())
@settings(deadline=None)
def test_command_round_trip(case):
    dim, cmd = case
    assert decode_command(encode_command(cmd), dim) == cmd


@given(st.builds(JoinRequest, pid=uint, host=text, zid=text, boot_id=text,
                 claim=st.none() | st.builds(Claim, slot=uint, lease=uint)))
def test_join_request_round_trip(request):
    assert decode_join_request(encode_join_request(request)) == request


@given(welcomes())
@settings(deadline=None)
def test_welcome_round_trip(welcome):
    assert decode_reply(encode_welcome(welcome)) == welcome


@given(st.builds(Refusal, reason=text))
def test_refusal_round_trip(refusal):
    assert decode_reply(encode_refusal(refusal)) == refusal


@given(st.builds(Stop, reason=text))
def test_stop_round_trip(stop):
    assert decode_stop(encode_stop(stop)) == stop


def test_empty_scan_and_default_compute_time():
    scan = Scan(slot=0, seq=0, t_s=0.0, points=(), fix=(1.0, 2.0))
    assert decode_scan(encode_scan(scan), 2) == scan
    cmd = Command(slot=1, lease=2, seq=3, step=(0.0, 0.0, 0.0))
    assert decode_command(encode_command(cmd), 3).compute_s == 0.0


# ---------------------------------------------------------------- malformed input, by kind

GOOD_SCAN = {"slot": 0, "seq": 4, "t_s": 0.5, "points": [[1.0, 2.0], [3.0, -4.0]], "fix": [0.0, 0.0]}
GOOD_CMD = {"slot": 0, "lease": 7, "seq": 4, "step": [0.1, 0.2], "compute_s": 0.001,
            "heard_at": 812.25, "sent_at": 812.2501}


def expect(kind: str, fn, *args):
    with pytest.raises(WireError) as info:
        fn(*args)
    assert info.value.kind == kind, str(info.value)
    assert isinstance(info.value, ValueError)
    return info.value


def test_good_fixtures_decode():
    assert decode_scan(msg("scan", **GOOD_SCAN), 2).seq == 4
    assert decode_command(msg("cmd", **GOOD_CMD), 2).lease == 7


@pytest.mark.parametrize("payload", [b"", b"\xc1", b"\x92\x01", b"not msgpack at all \xff",
                                     pack({"v": 1}) + b"\x00"])    # trailing bytes
def test_not_msgpack_is_undecodable(payload):
    expect("undecodable", decode_scan, payload, 2)
    expect("undecodable", decode_stop, payload)


@pytest.mark.parametrize("obj", [[1, 2, 3], 5, "scan", None, b"bytes", 1.5])
def test_msgpack_non_map_is_undecodable(obj):
    expect("undecodable", decode_command, pack(obj), 2)


def test_map_with_non_string_keys_is_undecodable():
    expect("undecodable", decode_stop, pack({1: "x", "v": 1, "type": "stop"}))


@pytest.mark.parametrize("version", [0, 1, WIRE_VERSION - 1, WIRE_VERSION + 1, None,
                                     str(WIRE_VERSION), 99])
def test_wrong_version(version):
    expect("version", decode_scan, pack({**GOOD_SCAN, "v": version, "type": "scan"}), 2)


def test_missing_version():
    expect("version", decode_stop, pack({"type": "stop", "reason": "x"}))


@pytest.mark.parametrize("version", [True, 1.0])
def test_version_must_be_the_integer_one(version):
    expect("version", decode_stop, pack({"v": version, "type": "stop", "reason": "x"}))


def test_wrong_type():
    expect("type", decode_scan, msg("cmd", **GOOD_CMD), 2)
    expect("type", decode_command, msg("scan", **GOOD_SCAN), 2)
    expect("type", decode_join_request, msg("stop", reason="x"))
    expect("type", decode_reply, msg("stop", reason="x"))
    expect("type", decode_stop, pack({"v": WIRE_VERSION, "reason": "x"}))


@pytest.mark.parametrize("field", sorted(GOOD_SCAN))
def test_missing_field(field):
    body = {k: v for k, v in GOOD_SCAN.items() if k != field}
    expect("field", decode_scan, msg("scan", **body), 2)


def test_extra_field():
    expect("field", decode_scan, msg("scan", **GOOD_SCAN, colour="red"), 2)
    expect("field", decode_command, msg("cmd", **GOOD_CMD, extra=1), 2)
    expect("field", decode_stop, msg("stop", reason="x", why="y"))


@pytest.mark.parametrize("field,value", [
    ("slot", "0"), ("slot", 1.0), ("slot", -1), ("slot", None), ("seq", [4]),
    ("t_s", "now"), ("t_s", None), ("points", {"a": 1}), ("points", [[1.0, "x"]]),
    ("points", [1.0, 2.0]), ("fix", "here"), ("fix", []), ("fix", [1.0, 2.0, 3.0, 4.0]),
])
def test_wrong_field_type_in_scan(field, value):
    expect("field", decode_scan, msg("scan", **{**GOOD_SCAN, field: value}), 2)


@pytest.mark.parametrize("field,value", [("lease", "7"), ("step", None), ("compute_s", "fast"),
                                         ("step", [0.1, b"\x00"])])
def test_wrong_field_type_in_command(field, value):
    expect("field", decode_command, msg("cmd", **{**GOOD_CMD, field: value}), 2)


def test_wrong_field_type_in_join_and_stop():
    expect("field", decode_join_request, msg("join", pid="12", host="h", zid="z", boot_id=""))
    expect("field", decode_join_request, msg("join", pid=12, host=5, zid="z", boot_id=""))
    expect("field", decode_join_request, msg("join", pid=12, host="h", zid="z", boot_id=7))
    expect("field", decode_join_request, msg("join", pid=12, host="h", zid="z"))   # a v1 robot
    expect("field", decode_stop, msg("stop", reason=3))
    expect("field", decode_reply, msg("refusal", reason=["no"]))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_values(bad):
    expect("non_finite", decode_scan, msg("scan", **{**GOOD_SCAN, "fix": [bad, 0.0]}), 2)
    expect("non_finite", decode_scan, msg("scan", **{**GOOD_SCAN, "points": [[0.0, bad]]}), 2)
    expect("non_finite", decode_scan, msg("scan", **{**GOOD_SCAN, "t_s": bad}), 2)
    expect("non_finite", decode_command, msg("cmd", **{**GOOD_CMD, "step": [bad, 0.0]}), 2)
    expect("non_finite", decode_command, msg("cmd", **{**GOOD_CMD, "compute_s": bad}), 2)
    expect("non_finite", decode_command, msg("cmd", **{**GOOD_CMD, "heard_at": bad}), 2)
    expect("non_finite", decode_command, msg("cmd", **{**GOOD_CMD, "sent_at": bad}), 2)


def test_huge_array_is_refused_by_the_unpacker():
    points = [[0.0, 0.0]] * (MAX_ARRAY_LEN + 1)
    expect("undecodable", decode_scan, msg("scan", **{**GOOD_SCAN, "points": points}), 2)
    # at the limit it is still a message
    at_limit = [[0.0, 0.0]] * MAX_ARRAY_LEN
    assert len(decode_scan(msg("scan", **{**GOOD_SCAN, "points": at_limit}), 2).points) == MAX_ARRAY_LEN


def test_payload_over_the_byte_limit_is_too_large():
    payload = msg("stop", reason="x") + b"\x00" * MAX_MESSAGE_BYTES
    expect("too_large", decode_stop, payload)
    expect("too_large", decode_scan, payload, 2)


@pytest.mark.parametrize("field", ["slot", "seq"])
def test_bool_where_int_expected(field):
    expect("field", decode_scan, msg("scan", **{**GOOD_SCAN, field: True}), 2)


def test_bool_in_vectors_and_ints():
    expect("field", decode_command, msg("cmd", **{**GOOD_CMD, "lease": False}), 2)
    expect("field", decode_command, msg("cmd", **{**GOOD_CMD, "step": [True, 0.0]}), 2)
    expect("field", decode_join_request, msg("join", pid=True, host="h", zid="z"))


def test_wrong_dimension():
    expect("field", decode_scan, msg("scan", **GOOD_SCAN), 3)
    expect("field", decode_scan, msg("scan", **{**GOOD_SCAN, "points": [[1.0, 2.0, 3.0]]}), 2)
    expect("field", decode_command, msg("cmd", **GOOD_CMD), 3)
    expect("field", decode_command, msg("cmd", **{**GOOD_CMD, "step": [1.0]}), 2)


def _welcome_body(**params_changes):
    params = {"dim": 2, "dt_s": 0.1, "dm": 29.1, "gamma": 0.25,
              "costs": {"a": {"kind": "spacing", "d0": 8.0}},
              "plan": {"initial": "a", "switches": []}, "leader_path": None, "free_clock": None}
    params.update(params_changes)
    return msg("welcome", slot=0, lease=9, params=params, tenancy=None, credential=None)


def test_locked_bus_fields_are_checked():
    good_join = dict(pid=12, host="h", zid="z", boot_id="", claim=None)
    assert decode_join_request(msg("join", **good_join)).claim is None
    assert decode_join_request(msg("join", **{**good_join, "claim": {"slot": 3, "lease": 9}})).claim == Claim(3, 9)
    for claim in ({"slot": 3}, {"slot": -1, "lease": 9}, {"slot": 3, "lease": 9, "x": 1}, [3, 9], "3"):
        expect("field", decode_join_request, msg("join", **{**good_join, "claim": claim}))
    body = msgpack.unpackb(_welcome_body())
    welcome = decode_reply(pack({**body, "tenancy": 2, "credential": {"user": "slot-0-2", "password": "pw"}}))
    assert (welcome.tenancy, welcome.credential) == (2, Credential("slot-0-2", "pw"))
    for changes in ({"tenancy": -1}, {"tenancy": "2"}, {"credential": {"user": "u"}},
                    {"credential": {"user": 1, "password": "p"}}, {"credential": "u:p"}):
        expect("field", decode_reply, pack({**body, **changes}))


def test_welcome_checks_its_params():
    assert decode_reply(_welcome_body()).params.costs["a"].d0 == 8.0
    expect("field", decode_reply, _welcome_body(dim=4))
    expect("field", decode_reply, _welcome_body(dim=True))
    expect("field", decode_reply, _welcome_body(costs={"a": {"kind": "teleport"}}))
    expect("field", decode_reply, _welcome_body(costs=[1]))
    expect("field", decode_reply, _welcome_body(plan={"initial": "nope"}))
    expect("field", decode_reply, _welcome_body(leader_path={"waypoints": []}))
    expect("non_finite", decode_reply, _welcome_body(gamma=math.inf))
    expect("field", decode_reply, msg("welcome", slot=0, lease=9, params=[1, 2]))
    body = msgpack.unpackb(_welcome_body())
    del body["params"]["gamma"]
    expect("field", decode_reply, pack(body))


@pytest.mark.parametrize("params", [
    {"costs": {"a": {"kind": []}}},
    {"plan": {"initial": "a", "switches": [{"at": {"kind": {}}, "cost": "a"}]}},
])
def test_welcome_with_unhashable_kind_is_a_wire_error(params):
    expect("field", decode_reply, _welcome_body(**params))


# ---------------------------------------------------------------- fuzz: only WireError escapes

def _decoders():
    return [lambda b: decode_scan(b, 2), lambda b: decode_scan(b, 3),
            lambda b: decode_command(b, 2), lambda b: decode_command(b, 3),
            decode_join_request, decode_reply, decode_stop]


def only_wire_errors(payload: bytes) -> None:
    for decode in _decoders():
        try:
            decode(payload)
        except WireError:
            pass


msgpack_ints = st.integers(min_value=-(1 << 63), max_value=(1 << 64) - 1)
objects = st.recursive(
    st.none() | st.booleans() | msgpack_ints | st.floats() | st.text(max_size=20)
    | st.binary(max_size=20),
    lambda children: st.lists(children, max_size=6)
    | st.dictionaries(st.text(max_size=8) | msgpack_ints | st.binary(max_size=4), children,
                      max_size=6),
    max_leaves=30)


@given(st.binary(max_size=300))
@FUZZ
def test_fuzz_arbitrary_bytes(payload):
    only_wire_errors(payload)


@given(objects)
@FUZZ
def test_fuzz_arbitrary_msgpack_objects(obj):
    only_wire_errors(pack(obj))


FIELDS = {"scan": ["slot", "seq", "t_s", "points", "fix"],
          "cmd": ["slot", "lease", "seq", "step", "compute_s", "heard_at", "sent_at"],
          "join": ["pid", "host", "zid", "boot_id"], "stop": ["reason"], "refusal": ["reason"],
          "welcome": ["slot", "lease", "params"]}


@st.composite
def near_messages(draw):
    """Maps with the right version, type and field names but arbitrary values: reaches every
    field check, not only the envelope."""
    type_ = draw(st.sampled_from(sorted(FIELDS)))
    body = {name: draw(objects) for name in FIELDS[type_]}
    return {"v": WIRE_VERSION, "type": type_, **body}


@given(near_messages())
@FUZZ
def test_fuzz_well_formed_envelopes_with_arbitrary_fields(obj):
    only_wire_errors(pack(obj))


@given(scans(), st.integers(0, 200))
@settings(max_examples=100, deadline=None)
def test_fuzz_cut_or_flipped_scans(case, where):
    dim, scan = case
    payload = encode_scan(scan)
    cut = where % (len(payload) + 1)
    only_wire_errors(payload[:cut])
    flipped = bytearray(payload)
    flipped[where % len(payload)] ^= 0xFF
    only_wire_errors(bytes(flipped))


# ---------------------------------------------------------------- keys

def test_key_strings():
    k = Keys()
    assert k.world_alive == "quietswarm/world/alive"
    assert k.robot_alive("abc123") == "quietswarm/robot/alive/abc123"
    assert k.robot_alive_all == "quietswarm/robot/alive/*"
    assert k.join == "quietswarm/join"
    assert k.scan(3) == "quietswarm/slot/3/scan"
    assert k.cmd(3) == "quietswarm/slot/3/cmd"
    assert k.cmd_all == "quietswarm/slot/*/cmd"
    assert k.stop == "quietswarm/ctl/stop"
    assert Keys("lab/run7").cmd(0) == "lab/run7/slot/0/cmd"


def test_the_state_key_is_the_runs_one_public_key():
    assert Keys().state == "quietswarm/state"
    assert Keys("lab/run7").state == "lab/run7/state"
    assert Keys().slot_of_cmd(Keys().state) is None


@pytest.mark.parametrize("prefix", ["", "a*", "a/$b", "/a", "a/", "q?", "x#"])
def test_bad_prefixes_are_refused(prefix):
    with pytest.raises(ValueError):
        Keys(prefix)


@pytest.mark.parametrize("prefix", ["quietswarm", "lab/run7"])
def test_slot_of_cmd_parses_only_command_keys(prefix):
    k = Keys(prefix)
    for slot in (0, 3, 4999):
        assert k.slot_of_cmd(k.cmd(slot)) == slot
    for key in (k.scan(3), k.join, k.stop, k.world_alive, k.robot_alive("z"),
                f"{prefix}/slot/x/cmd", f"{prefix}/slot/-1/cmd", f"{prefix}/slot//cmd",
                f"{prefix}/slot/3/cmd/more", f"{prefix}/slot/3", "other/slot/3/cmd",
                f"{prefix}x/slot/3/cmd", f"x/{prefix}/slot/3/cmd", f"{prefix}/slot/1.5/cmd"):
        assert k.slot_of_cmd(key) is None, key


@pytest.mark.parametrize("digits", ["03", "\u0663", "\u00b2"])
def test_slot_of_cmd_accepts_only_the_canonical_key(digits):
    assert Keys().slot_of_cmd(f"quietswarm/slot/{digits}/cmd") is None


@pytest.mark.parametrize("prefix", ["quietswarm", "lab/run7"])
def test_zid_of_robot_alive_parses_only_liveliness_keys(prefix):
    k = Keys(prefix)
    assert k.zid_of_robot_alive(k.robot_alive("5f2a")) == "5f2a"
    for key in (f"{prefix}/robot/alive/", f"{prefix}/robot/alive/a/b", f"{prefix}/robot/alive",
                k.world_alive, k.cmd(1), k.scan(1), "other/robot/alive/z",
                f"{prefix}x/robot/alive/z"):
        assert k.zid_of_robot_alive(key) is None, key


@given(st.builds(BusTable, slots=st.integers(1, 5000), tenancies=st.integers(1, 16),
                 secret=st.binary(min_size=16, max_size=64), newcomer_password=text, observer_password=text,
                 host_newcomers=st.dictionaries(text, text, max_size=3).map(
                     lambda d: tuple(Credential(u, p) for u, p in d.items()))))
def test_bus_table_round_trip(table):
    assert decode_bus_table(encode_bus_table(table)) == table


def test_bus_table_checks_its_fields():
    good = dict(slots=8, tenancies=4, secret=b"s" * 32, newcomer_password="n", observer_password="o")
    assert decode_bus_table(msg("bus_table", **good)).slots == 8
    for change in ({"secret": "s" * 32}, {"secret": b"short"}, {"slots": 0}, {"tenancies": -1},
                   {"newcomer_password": None}, {"host_newcomers": ["n"]}, {"host_newcomers": {"u": 1}}):
        expect("field", decode_bus_table, msg("bus_table", **{**good, **change}))
