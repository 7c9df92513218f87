"""rmw_zenoh's layout on a Zenoh bus: data keys, liveliness tokens, QoS strings, attachments.

What a ROS 2 node on rmw_zenoh (Jazzy and later, ros2/rmw_zenoh docs/design.md) puts and
declares, so that our publisher looks like one to `ros2 topic list` and RViz2:

    data key     <domain>/<topic without its leading '/'>/<dds type name>/<type hash>
                 0/swarm/poses/geometry_msgs::msg::dds_::PoseArray_/RIHS01_af0c...
    node token   @ros2_lv/<domain>/<session zid>/<node id>/<node id>/NN/<enclave>/<namespace>/<node>
    publisher    @ros2_lv/<domain>/<zid>/<node id>/<entity id>/MP/<enclave>/<namespace>/<node>/
                 <topic>/<dds type name>/<type hash>/<qos>

Inside a token every '/' of a name becomes '%' (an empty enclave or the root namespace is '%').
The QoS string is `reliability:durability:history,depth:deadline s,ns:lifespan s,ns:liveliness,s,ns`
with the enum values of rmw's QoS policies and an empty field wherever the value is ROS 2's
default (reliable, volatile, keep last; durations infinite; liveliness automatic): `::,10:,:,:,,`.

Every put carries rmw_zenoh's attachment: the publisher's sequence number (int64, from 1), the
source timestamp (int64 ns since the epoch) and its 16-byte gid, serialised as zenoh-ext does
(little-endian integers, the gid as a sequence: a one-byte length, 16, then its bytes).
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass

from swarm_contract.errors import BadInput

ADMIN_SPACE = "@ros2_lv"
GID_SIZE = 16                       # RMW_GID_STORAGE_SIZE since Iron
ATTACHMENT_SIZE = 8 + 8 + 1 + GID_SIZE
MAX_DOMAIN_ID = 232                 # ROS 2's highest usable ROS_DOMAIN_ID

# rmw_qos_*_policy_e values (rmw/types.h) as rmw_zenoh writes them when not the default.
RELIABLE, BEST_EFFORT = 1, 2
TRANSIENT_LOCAL, VOLATILE = 1, 2
KEEP_LAST, KEEP_ALL = 1, 2


class Ros2NameError(BadInput):
    """A ROS 2 name, domain or type that rmw_zenoh could not carry."""


@dataclass(frozen=True)
class Qos:
    depth: int = 10
    reliability: int = RELIABLE
    durability: int = VOLATILE
    history: int = KEEP_LAST

    def keyexpr(self) -> str:
        """The token's QoS field; infinite deadline and lifespan, automatic liveliness."""
        def field(value: int, default: int) -> str:
            return "" if value == default else str(value)
        return (f"{field(self.reliability, RELIABLE)}:{field(self.durability, VOLATILE)}:"
                f"{field(self.history, KEEP_LAST)},{self.depth}:,:,:,,")


def check_domain(domain: int) -> int:
    if not 0 <= domain <= MAX_DOMAIN_ID:
        raise Ros2NameError(f"--domain {domain}: a ROS_DOMAIN_ID is 0..{MAX_DOMAIN_ID}")
    return domain


def check_name(name: str, what: str) -> str:
    """A fully qualified topic name or namespace: '/', then tokens of [A-Za-z0-9_] split by '/'."""
    parts = name.split("/")
    if not name.startswith("/") or (name != "/" and not all(
            p and (p[0].isalpha() or p[0] == "_") and p.replace("_", "a").isalnum() and p.isascii()
            for p in parts[1:])):
        raise Ros2NameError(f"{what} {name!r}: a ROS 2 name is '/' and tokens of letters, digits "
                            "and '_' (not starting with a digit) split by '/'")
    return name


def mangle(name: str) -> str:
    """A name inside a token: '/' -> '%'; nothing (no enclave) is '%' too."""
    return name.replace("/", "%") if name else "%"


def dds_type_name(ros_type: str) -> str:
    """'geometry_msgs/msg/PoseArray' -> 'geometry_msgs::msg::dds_::PoseArray_'."""
    package, kind, name = ros_type.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def topic_key(domain: int, topic: str, ros_type: str, type_hash: str) -> str:
    return f"{domain}/{topic.lstrip('/')}/{dds_type_name(ros_type)}/{type_hash}"


@dataclass(frozen=True)
class Node:
    domain: int
    zid: str                    # the Zenoh session's id, as Zenoh prints it
    name: str
    namespace: str = "/"
    node_id: int = 0
    enclave: str = ""

    def _base(self, entity_id: int, kind: str) -> str:
        return (f"{ADMIN_SPACE}/{self.domain}/{self.zid}/{self.node_id}/{entity_id}/{kind}/"
                f"{mangle(self.enclave)}/{mangle(self.namespace)}/{self.name}")

    def token(self) -> str:
        return self._base(self.node_id, "NN")

    def publisher_token(self, entity_id: int, topic: str, ros_type: str, type_hash: str, qos: Qos) -> str:
        return (f"{self._base(entity_id, 'MP')}/{mangle(topic)}/{dds_type_name(ros_type)}/"
                f"{type_hash}/{qos.keyexpr()}")


def gid_of(token: str) -> bytes:
    """A publisher's 16-byte gid: stable for its token, distinct between publishers."""
    return hashlib.sha256(token.encode()).digest()[:GID_SIZE]


def attachment(sequence: int, source_ns: int, gid: bytes) -> bytes:
    if len(gid) != GID_SIZE:
        raise ValueError(f"a gid is {GID_SIZE} bytes, got {len(gid)}")
    return struct.pack("<qqB", sequence, source_ns, GID_SIZE) + gid


def read_attachment(raw: bytes) -> tuple[int, int, bytes]:
    """(sequence number, source timestamp ns, gid); ValueError if it is not one."""
    if len(raw) != ATTACHMENT_SIZE or raw[16] != GID_SIZE:
        raise ValueError(f"not an rmw_zenoh attachment ({len(raw)} bytes)")
    sequence, source_ns, _ = struct.unpack_from("<qqB", raw)
    return sequence, source_ns, bytes(raw[17:])
