"""`swarm ros2` beside real runs (real processes, real Zenoh over loopback): a plain Zenoh
subscriber on rmw_zenoh's data keys hears poses and markers that decode as PoseArray and
MarkerArray, each with rmw_zenoh's attachment; the graph's liveliness tokens answer a query on
@ros2_lv; the corridor run's record exports to a bag with one PoseArray a step at its positions.
On the locked bus it reads with the observer credential and publishes on a bus of its own."""

from __future__ import annotations

import signal
import threading
import time

import numpy as np

from quietswarm.analysis.export import export_record
from quietswarm.analysis.run_data import load_record
from quietswarm.processes.ports import free_tcp_port
from quietswarm.ros2.graph import read_attachment, topic_key
from quietswarm.ros2.messages import MARKERS, POSES, TOPICS
from quietswarm.ros2.type_hash import rihs01, type_store
from quietswarm.web.live import RETRY_S
from swarm_runtime.zenoh_session import ZenohArgs, close_session, open_session
from tests.helpers import ROOT, run_swarm, wait_until
from tests.test_view import Lines

CORRIDOR = str(ROOT / "scenarios" / "paper_corridor.toml")
OPEN_FIELD = str(ROOT / "scenarios" / "open_field.toml")
STORE = type_store("jazzy")


class Heard:
    """A plain Zenoh client on the exact data keys of /swarm/poses and /swarm/markers."""

    def __init__(self, endpoint: str, domain: int = 0):
        self.session = wait_until(lambda: _session(endpoint), 60, f"a Zenoh session on {endpoint}")
        self.samples: dict[str, list[tuple[bytes, bytes | None]]] = {POSES: [], MARKERS: []}
        self.lock = threading.Lock()
        self.subscribers = [self.session.declare_subscriber(
            topic_key(domain, topic, TOPICS[topic], rihs01(STORE, TOPICS[topic])),
            lambda sample, topic=topic: self._on(topic, sample)) for topic in self.samples]

    def _on(self, topic: str, sample) -> None:
        extra = sample.attachment.to_bytes() if sample.attachment is not None else None
        with self.lock:
            self.samples[topic].append((sample.payload.to_bytes(), extra))

    def count(self) -> int:
        with self.lock:
            return min(len(v) for v in self.samples.values())

    def tokens(self, domain: int = 0) -> list[str]:
        return [str(reply.ok.key_expr) for reply in self.session.liveliness().get(f"@ros2_lv/{domain}/**",
                                                                                  timeout=5.0) if reply.ok]

    def close(self) -> None:
        close_session(self.session, 3.0)


def _session(endpoint: str):
    try:
        return open_session(ZenohArgs("client", connect=(endpoint,)))
    except ConnectionError:
        return None         # not listening yet


def check_heard(heard: Heard, n: int, node: str = "quietswarm") -> None:
    with heard.lock:
        poses, markers = list(heard.samples[POSES]), list(heard.samples[MARKERS])
    sequences = []
    for payload, extra in poses:
        msg = STORE.deserialize_cdr(payload, TOPICS[POSES])
        assert len(msg.poses) == n and msg.header.frame_id == "world"
        assert all(np.isfinite([p.position.x, p.position.y]).all() for p in msg.poses)
        assert extra is not None
        sequences.append(read_attachment(extra)[0])
    assert sequences == sorted(sequences) and len(set(sequences)) == len(sequences)
    namespaces = {m.ns for payload, _ in markers for m in STORE.deserialize_cdr(payload, TOPICS[MARKERS]).markers}
    assert {"leader", "links"} <= namespaces and any(ns.startswith("mode/") for ns in namespaces)
    tokens = heard.tokens()
    assert sum(t.endswith(f"/NN/%/%/{node}") for t in tokens) == 1, tokens
    published = {t.split("/")[9] for t in tokens if "/MP/" in t}      # the topic, mangled
    assert published == {"%swarm%poses", "%swarm%markers", "%tf", "%clock"}, tokens


def test_a_corridor_run_is_heard_on_rmw_zenohs_keys_and_its_bag_reads_back(procs, tmp_path):
    port = free_tcp_port()
    endpoint, prefix, record = f"tcp/127.0.0.1:{port}", f"ros2test{port}", tmp_path / "corridor.qsrec"
    world = procs.start(["run", CORRIDOR, "--steps", "150", "--listen", endpoint, "--prefix", prefix,
                         "--record", str(record), "--quiet"])
    bridge = procs.start(["ros2", "--connect", endpoint, "--prefix", prefix])
    heard = Heard(endpoint)
    try:
        wait_until(lambda: heard.count() >= 10, 90, "poses and markers on rmw_zenoh's keys")
        check_heard(heard, n=10)
    finally:
        heard.close()
    assert world.wait(timeout=120) == 0
    bridge.send_signal(signal.SIGINT)
    assert bridge.wait(timeout=20) == 0

    (bag,) = export_record(record, tmp_path / "bag", "ros2bag")
    run = load_record(record)
    from rosbags.rosbag2 import Reader
    with Reader(bag) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == {t: len(run.step) for t in TOPICS}
        poses = [STORE.deserialize_cdr(raw, TOPICS[POSES]) for c, _, raw in reader.messages() if c.topic == POSES]
    assert len(poses) == len(run.step) == 151
    for k, msg in enumerate(poses):
        got = np.array([[p.position.x, p.position.y] for p in msg.poses])
        assert np.array_equal(got, run.positions[k]), k        # the record's float64, exactly


def test_on_the_locked_bus_it_reads_with_the_observer_credential(procs, tmp_path):
    material = tmp_path / "material"
    assert run_swarm(["secure", "init", str(material)]).returncode == 0
    locked, ros = f"tls/127.0.0.1:{free_tcp_port()}", f"tcp/127.0.0.1:{free_tcp_port()}"
    refused = run_swarm(["ros2", "--secure", str(material), "--connect", locked], timeout=30)
    assert refused.returncode == 2 and "--ros-listen" in refused.stderr
    world = procs.start(["run", OPEN_FIELD, "--steps", "400", "--listen", locked, "--secure", str(material),
                         "--record", str(tmp_path / "run.qsrec"), "--quiet"])
    procs.start(["ros2", "--secure", str(material), "--connect", locked, "--ros-listen", ros, "--domain", "7"])
    heard = Heard(ros, domain=7)
    try:
        wait_until(lambda: heard.count() >= 5, 90, "poses and markers on the ROS 2 side's bus")
        with heard.lock:
            payload, _ = heard.samples[POSES][-1]
        assert len(STORE.deserialize_cdr(payload, TOPICS[POSES]).poses) == 6
        assert any("/NN/" in t for t in heard.tokens(domain=7))
    finally:
        heard.close()
    world.send_signal(signal.SIGINT)
    world.wait(timeout=30)


def test_an_unreachable_world_is_one_line_and_it_keeps_trying(procs):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    proc = procs.start(["ros2", "--connect", endpoint])
    err = Lines(proc.stderr)
    wait_until(lambda: err.matching("cannot reach"), 30, "the one-line failure")
    time.sleep(2 * RETRY_S + 0.5)       # two more attempts: still one line, still up
    said = err.matching("cannot reach")
    assert len(said) == 1 and said[0].startswith("swarm ros2: cannot reach") and endpoint in said[0], err.lines
    assert proc.poll() is None
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=15) == 0
