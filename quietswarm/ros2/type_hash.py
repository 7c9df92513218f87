"""RIHS01 type hashes (REP-2011): what rmw_zenoh puts in every data key and token.

The hash is the SHA-256 of the type's description as JSON: the type and, sorted by name, every
type it refers to, each a list of fields with their type id (type_description_interfaces'
FieldType: 1 a nested type, 2.. the primitives; +48 a fixed array, +96 a bounded sequence, +144
an unbounded one), capacity, string capacity and nested type name, with Python's default JSON
separators. Default values and comments are not part of it. The definitions come from
`rosbags`' typestore of a distribution (Jazzy's by default: the one rmw_zenoh became official
in); tests/test_ros2.py checks the hashes against published ones.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from swarm_contract.errors import BadInput

# FieldType ids by the names the typestore's definitions use. A .msg `char` is an IDL uint8.
PRIMITIVE_IDS = {"int8": 2, "uint8": 3, "int16": 4, "uint16": 5, "int32": 6, "uint32": 7,
                 "int64": 8, "uint64": 9, "float32": 10, "float64": 11, "float128": 12, "char": 3,
                 "bool": 15, "byte": 16, "string": 17}
NESTED, BOUNDED_STRING = 1, 21
ARRAY, BOUNDED_SEQUENCE, SEQUENCE = 48, 96, 144
# What an empty message (std_msgs/msg/Empty) is described as: IDL structs need a member.
EMPTY_FIELD = {"name": "structure_needs_at_least_one_member",
               "type": {"type_id": 3, "capacity": 0, "string_capacity": 0, "nested_type_name": ""}}


def type_store(distro: str = "jazzy"):
    """rosbags' standard message definitions of a ROS 2 distribution."""
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise BadInput("ROS 2 messages need rosbags (pip install 'quietswarm[export]')") from None
    return get_typestore(Stores[f"ROS2_{distro.upper()}"])


def _field(name: str, desc: tuple, refer) -> dict[str, Any]:
    kind, rest = desc[0].name, desc[1]
    offset, capacity = 0, 0
    if kind == "ARRAY":
        (kind, rest), offset, capacity = rest[0], ARRAY, rest[1]
        kind = kind.name
    elif kind == "SEQUENCE":
        (kind, rest), capacity = rest[0], rest[1]
        offset = BOUNDED_SEQUENCE if capacity else SEQUENCE
        kind = kind.name
    nested, string_capacity = "", 0
    if kind == "NAME":
        type_id, nested = offset + NESTED, rest
        refer(nested)
    elif rest[0] == "string" and rest[1]:
        type_id, string_capacity = offset + BOUNDED_STRING, rest[1]
    else:
        type_id = offset + PRIMITIVE_IDS[rest[0]]
    return {"name": name, "type": {"type_id": type_id, "capacity": capacity,
                                   "string_capacity": string_capacity, "nested_type_name": nested}}


def type_description(store, ros_type: str) -> dict[str, Any]:
    described: dict[str, dict] = {}

    def describe(name: str) -> None:
        if name in described:
            return
        described[name] = {}                    # a placeholder: a type refers to itself once
        fields = [_field(f, d, describe) for f, d in store.fielddefs[name][1]] or [EMPTY_FIELD]
        described[name] = {"type_name": name, "fields": fields}

    describe(ros_type)
    return {"type_description": described[ros_type],
            "referenced_type_descriptions": [d for n, d in sorted(described.items()) if n != ros_type]}


def rihs01(store, ros_type: str) -> str:
    text = json.dumps(type_description(store, ros_type))
    return "RIHS01_" + hashlib.sha256(text.encode()).hexdigest()
