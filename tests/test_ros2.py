"""The swarm as ROS 2 messages with no ROS 2 install: rmw_zenoh's keys, tokens and attachments
as its design documents them, RIHS01 hashes against published ones, every message decoding with
rosbags' CDR deserializer against the standard definitions, and the bag export read back.
A live run heard on rmw_zenoh's keys: tests/test_ros2_live.py."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from quietswarm.analysis.export import export_record
from quietswarm.analysis.frames import run_frames
from quietswarm.analysis.run_data import load_record
from quietswarm.ros2.graph import (ATTACHMENT_SIZE, TRANSIENT_LOCAL, Node, Qos, Ros2NameError, attachment,
                                   check_domain, check_name, dds_type_name, gid_of, read_attachment, topic_key)
from quietswarm.ros2.messages import CLOCK, MARKERS, POSES, TF, TOPICS, Arena, Period, Ros2Messages
from quietswarm.ros2.type_hash import rihs01, type_description, type_store
from tests.helpers import run_swarm
from tests.records import synthetic_record

rosbags = pytest.importorskip("rosbags")

# Published RIHS01 hashes (Jazzy's definitions), as ROS 2 tools print them (`ros2 topic info -v`).
PUBLISHED = {
    "geometry_msgs/msg/PoseArray": "RIHS01_af0cc36d190e104d546d168d6b39df04fa4b4ccecf59cb4c9ed328d3d5004aa0",
    "visualization_msgs/msg/MarkerArray": "RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf",
    "visualization_msgs/msg/Marker": "RIHS01_45b13ccf791f225962bf74e746f9644518855d783a6f42ba0cc14fde2b4f3ce0",
    "tf2_msgs/msg/TFMessage": "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
    "rosgraph_msgs/msg/Clock": "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564",
    "std_msgs/msg/String": "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    "geometry_msgs/msg/PoseStamped": "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
    # a .msg `char` is an IDL uint8: rosbags 0.11's own hash_rihs01 gets this one wrong
    "std_msgs/msg/Char": "RIHS01_3ad2d04dd29ba19d04b16659afa3ccaedd691914b02a64e82e252f2fa6a586a9",
}
STRING_HASH = PUBLISHED["std_msgs/msg/String"]


@pytest.fixture(scope="module")
def store():
    return type_store("jazzy")


def test_type_hashes_are_the_published_ones(store):
    for ros_type, published in PUBLISHED.items():
        assert rihs01(store, ros_type) == published, ros_type


def test_type_hashes_agree_with_rosbags_where_no_char_is_involved(store):
    checked = 0
    for ros_type in store.fielddefs:
        description = type_description(store, ros_type)
        names = [ros_type] + [d["type_name"] for d in description["referenced_type_descriptions"]]
        if any("'char'" in repr(store.fielddefs[name]) for name in names):
            continue
        assert rihs01(store, ros_type) == store.hash_rihs01(ros_type), ros_type
        checked += 1
    assert checked > 100


def test_keys_and_tokens_are_rmw_zenohs():
    """The design document's own example, rebuilt: a talker's publisher on /chatter."""
    zid = "8b20917502ee955ac4476e0266340d5c"
    talker = Node(domain=0, zid=zid, name="talker")
    assert talker.token() == f"@ros2_lv/0/{zid}/0/0/NN/%/%/talker"
    assert talker.publisher_token(10, "/chatter", "std_msgs/msg/String", STRING_HASH, Qos(depth=7)) == (
        f"@ros2_lv/0/{zid}/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,")
    assert topic_key(0, "/chatter", "std_msgs/msg/String", STRING_HASH) == (
        f"0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}")
    assert topic_key(2, "/robot1/chatter", "std_msgs/msg/String", STRING_HASH).startswith("2/robot1/chatter/")
    assert dds_type_name("geometry_msgs/msg/PoseArray") == "geometry_msgs::msg::dds_::PoseArray_"
    # a namespace and a tf_static-like QoS (transient local, depth 1)
    ns = Node(domain=87, zid=zid, name="bridge", namespace="/swarm/a", node_id=3)
    assert ns.token() == f"@ros2_lv/87/{zid}/3/3/NN/%/%swarm%a/bridge"
    assert Qos(depth=1, durability=TRANSIENT_LOCAL).keyexpr() == ":1:,1:,:,:,,"
    assert Qos(depth=100).keyexpr() == "::,100:,:,:,,"


def test_attachment_layout():
    gid = gid_of("@ros2_lv/0/x/0/1/MP/%/%/n/%t/a::msg::dds_::B_/h/::,10:,:,:,,")
    raw = attachment(7, 1_700_000_000_123_456_789, gid)
    assert len(raw) == ATTACHMENT_SIZE == 33
    assert raw[:8] == (7).to_bytes(8, "little") and raw[16] == 16 and raw[17:] == gid
    assert read_attachment(raw) == (7, 1_700_000_000_123_456_789, gid)
    assert gid != gid_of("another token")
    with pytest.raises(ValueError):
        read_attachment(raw[:-1])


def test_bad_names_domains_and_flags_are_refused():
    for bad in ("swarm", "/swarm/", "/9lives", "/a b", "/a//b"):
        with pytest.raises(Ros2NameError):
            check_name(bad, "--namespace")
    assert check_name("/", "--namespace") == "/" and check_name("/swarm/_a1", "--namespace")
    with pytest.raises(Ros2NameError):
        check_domain(233)
    for args, word in ((["--domain", "-1"], "ROS_DOMAIN_ID"), (["--namespace", "swarm"], "--namespace"),
                       (["--node", "a/b"], "--node"), (["--secure", "/nonexistent"], "--secure")):
        done = run_swarm(["ros2", *args], timeout=30)
        assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
        assert word in done.stderr


def _messages(store, n=7, dim=2) -> tuple[Ros2Messages, Period]:
    rng = np.random.default_rng(3)
    arena = Arena(n=n, leader=n - 1, dt_s=0.04, robot_diameter=1.5,
                  walls=np.array([[[0, 0], [10, 0]], [[10, 0], [10, 5]]], float),
                  waypoints=rng.uniform(0, 10, (3, dim)), costs=("amorphous", "line_east"))
    modes = np.array([0, 0, 1, 1, 255, 0, 1][:n], dtype=np.uint8)
    period = Period(step=25, positions=rng.uniform(-5, 5, (n, dim)).astype(np.float32),
                    links=np.array([[0, 1], [1, 2], [2, 6]], np.uint16), modes=modes)
    return Ros2Messages(arena, store), period


def test_every_message_decodes_against_the_standard_definitions(store):
    messages, period = _messages(store)
    stamp = 25 * 40_000_000
    payloads = messages.all(period, stamp)
    assert set(payloads) == set(TOPICS)
    for topic, payload in payloads.items():
        assert payload[:4] == b"\x00\x01\x00\x00", topic        # CDR little-endian, options 0
        store.deserialize_cdr(payload, TOPICS[topic])
    poses = store.deserialize_cdr(payloads[POSES], TOPICS[POSES])
    assert poses.header.frame_id == "world" and (poses.header.stamp.sec, poses.header.stamp.nanosec) == (1, 0)
    got = np.array([[p.position.x, p.position.y, p.position.z] for p in poses.poses])
    assert np.array_equal(got[:, :2], period.positions.astype(float)) and not got[:, 2].any()
    assert all(p.orientation.w == 1.0 for p in poses.poses)
    tf = store.deserialize_cdr(payloads[TF], TOPICS[TF])
    assert [t.child_frame_id for t in tf.transforms] == [f"slot_{k}" for k in range(7)]
    assert all(t.header.frame_id == "world" for t in tf.transforms)
    assert tf.transforms[3].transform.translation.x == float(period.positions[3, 0])
    clock = store.deserialize_cdr(payloads[CLOCK], TOPICS[CLOCK])
    assert (clock.clock.sec, clock.clock.nanosec) == (1, 0)
    markers = store.deserialize_cdr(payloads[MARKERS], TOPICS[MARKERS]).markers
    by_ns = {m.ns: m for m in markers}
    assert markers[0].action == 3                                   # DELETEALL first
    assert set(by_ns) == {"", "mode/amorphous", "mode/line_east", "mode/no plan", "leader", "links",
                          "walls", "leader path"}
    assert len(by_ns["mode/amorphous"].points) == 3 and len(by_ns["mode/line_east"].points) == 2
    assert by_ns["leader"].pose.position.x == float(period.positions[6, 0])
    assert len(by_ns["links"].points) == 6 and len(by_ns["walls"].points) == 4
    assert by_ns["leader path"].type == 4 and len(by_ns["leader path"].points) == 3


def test_pose_array_bytes_by_hand(store):
    """Read without rosbags: the CDR layout itself (alignment counted after the 4-byte header)."""
    messages, period = _messages(store, n=2, dim=3)
    raw = messages.pose_array(period, 1_500_000_007)
    body = raw[4:]
    sec, nanosec, length = struct.unpack_from("<iII", body, 0)
    assert (sec, nanosec) == (1, 500_000_007) and body[12:12 + length] == b"world\x00"
    at = (12 + length + 3) // 4 * 4
    (count,) = struct.unpack_from("<I", body, at)
    at = (at + 4 + 7) // 8 * 8
    values = np.frombuffer(body, "<f8", count * 7, at).reshape(count, 7)
    assert count == 2 and len(body) == at + 2 * 7 * 8
    assert np.array_equal(values[:, :3], period.positions.astype(float))
    assert np.array_equal(values[:, 3:], [[0, 0, 0, 1]] * 2)


def test_bag_reads_back_one_pose_array_a_step(tmp_path):
    from rosbags.rosbag2 import Reader
    record = synthetic_record(tmp_path / "drift.qsrec", n=6, steps=40)
    (bag,) = export_record(record, tmp_path / "out", "ros2bag")
    assert (bag / "metadata.yaml").is_file() and len(list(bag.glob("*.mcap"))) == 1
    frames = run_frames(load_record(record))
    store = type_store("jazzy")
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == {topic: len(frames) for topic in TOPICS} and len(frames) == 41
        assert {c.topic: c.msgtype for c in reader.connections} == TOPICS
        assert {c.digest for c in reader.connections if c.topic == POSES} == {PUBLISHED[TOPICS[POSES]]}
        poses = [store.deserialize_cdr(raw, TOPICS[POSES])
                 for c, _, raw in reader.messages() if c.topic == POSES]
    for k, msg in enumerate(poses):
        got = np.array([[p.position.x, p.position.y] for p in msg.poses])
        assert np.array_equal(got, frames.positions[k].astype(float)), k
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == round(frames.step[k] * 0.05e9)
    mcap_reader = pytest.importorskip("mcap.reader")
    with open(next(bag.glob("*.mcap")), "rb") as f:
        summary = mcap_reader.make_reader(f).get_summary()
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}


def test_foxglove_decodes_the_bag_from_its_own_schemas(tmp_path):
    """Foxglove's ROS 2 support for Python (mcap-ros2-support) parses the ros2msg schema text
    the bag carries and decodes every message with it: what Foxglove's app does on open."""
    decoders = pytest.importorskip("mcap_ros2.decoder")
    from mcap.reader import make_reader
    record = synthetic_record(tmp_path / "drift.qsrec", n=6, steps=20)
    (bag,) = export_record(record, tmp_path / "out", "ros2bag")
    frames = run_frames(load_record(record))
    counts: dict[str, int] = {}
    with open(next(bag.glob("*.mcap")), "rb") as f:
        for _, channel, _, decoded in make_reader(f, decoder_factories=[decoders.DecoderFactory()]) \
                .iter_decoded_messages():
            k = counts.get(channel.topic, 0)
            counts[channel.topic] = k + 1
            if channel.topic == POSES:
                got = [[p.position.x, p.position.y] for p in decoded.poses]
                assert np.array_equal(got, frames.positions[k]), k
            elif channel.topic == TF:
                assert decoded.transforms[-1].child_frame_id == "slot_5"
            elif channel.topic == MARKERS:
                assert {m.ns for m in decoded.markers} >= {"leader", "walls"}
    assert counts == {topic: 21 for topic in TOPICS}


def test_the_shipped_rviz_config_shows_our_topics_in_the_world_frame():
    from pathlib import Path

    from ruamel.yaml import YAML                # rosbags' own YAML reader
    done = run_swarm(["ros2", "--rviz-config"], timeout=30)
    assert done.returncode == 0
    config = YAML(typ="safe").load(Path(done.stdout.strip()))
    manager = config["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == "world"
    topics = {d["Class"]: d.get("Topic", {}).get("Value") for d in manager["Displays"]}
    assert topics["rviz_default_plugins/MarkerArray"] == MARKERS
    assert topics["rviz_default_plugins/PoseArray"] == POSES and "rviz_default_plugins/TF" in topics
