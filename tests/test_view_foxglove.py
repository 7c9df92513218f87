"""`swarm view --foxglove`: a real run (world and robot processes over Zenoh) served live over
Foxglove's WebSocket protocol, read by a plain WebSocket client that speaks the protocol
(subscribe, binary message frames) and decodes each message with the schema the server
advertised, as Foxglove does; a robot killed mid-run reaches it as an event."""

from __future__ import annotations

import base64
import json
import re
import signal
import struct
import time

import pytest

from quietswarm.processes.ports import free_tcp_port
from tests.helpers import ROOT, wait_until
from tests.test_view import start_view

websockets = pytest.importorskip("websockets.sync.client")
pytest.importorskip("google.protobuf")
pytest.importorskip("foxglove")

MESSAGE_DATA = 0x01         # Foxglove WebSocket: server -> client binary opcode


def test_foxglove_live_server_carries_the_mcaps_channels_and_the_runs_events(procs, tmp_path):
    from tests.foxglove_decode import Decoder
    port = free_tcp_port()
    prefix, endpoint = f"fox{port}", f"tcp/127.0.0.1:{port}"
    view, err, _url = start_view(procs, "--connect", endpoint, "--prefix", prefix, "--foxglove", "0")
    line = wait_until(lambda: err.matching(r"ws://127\.0\.0\.1:\d+"), 20, "the Foxglove address")[0]
    ws_url = re.search(r"(ws://127\.0\.0\.1:\d+)", line).group(1)
    robots: list = []

    def start_run():        # once the client has subscribed: Foxglove connected before the run
        procs.start(["world", str(ROOT / "scenarios" / "open_field.toml"), "--steps", "3000", "--listen",
                     endpoint, "--prefix", prefix, "--record", str(tmp_path / "w.qsrec"), "--quiet"])
        robots.extend(procs.start(["robot", "--connect", endpoint, "--prefix", prefix]) for _ in range(6))
    want = {"/tf", "/swarm/poses", "/swarm/robots", "/swarm/links", "/swarm/events", "/swarm/figures"}
    decoder, channels, got = Decoder(), {}, {}
    with websockets.connect(ws_url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                            open_timeout=10) as ws:
        subscribed, killed, deadline = set(), False, time.monotonic() + 120
        while time.monotonic() < deadline:
            try:
                frame = ws.recv(timeout=2)
            except TimeoutError:
                continue
            if isinstance(frame, str):
                op = json.loads(frame)
                if op.get("op") == "advertise":
                    for c in op["channels"]:
                        channels[c["id"]] = c
                    fresh = [c for c in op["channels"] if c["topic"] in want and c["id"] not in subscribed]
                    if fresh:
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                            {"id": c["id"], "channelId": c["id"]} for c in fresh]}))
                        subscribed |= {c["id"] for c in fresh}
                    if not robots and len(subscribed) == len(want):
                        start_run()
                continue
            assert frame[0] == MESSAGE_DATA
            sub, log_time = struct.unpack_from("<IQ", frame, 1)
            c = channels[sub]
            schema = base64.b64decode(c["schema"]) if c.get("schemaEncoding") == "protobuf" else b""
            message = decoder.decode(c["schemaName"], c["encoding"], schema, frame[13:])
            got.setdefault(c["topic"], []).append((log_time, message))
            texts = [m.message for _, m in got.get("/swarm/events", [])]
            if not killed and len(got.get("/tf", [])) > 20:
                robots[2].send_signal(signal.SIGKILL)       # its token goes: a leave
                killed = True
            if killed and any("left" in t for t in texts) and len(got.get("/swarm/figures", [])) > 30:
                break
    tf = got["/tf"][-1][1]
    assert sorted(t.child_frame_id for t in tf.transforms) == [f"slot_{i}" for i in range(6)]
    assert len(got["/swarm/poses"][-1][1].poses) == 6
    labels = {e.texts[0].text for e in got["/swarm/robots"][-1][1].entities}
    assert any(label.endswith("leader") for label in labels)
    figures = got["/swarm/figures"][-1][1]
    assert figures["sim_t_s"] == pytest.approx(figures["step"] * 0.05)      # one time base (dt 0.05)
    assert got["/swarm/figures"][-1][0] == round(figures["sim_t_s"] * 1e9)
    texts = [m.message for _, m in got["/swarm/events"]]
    assert sum("joined" in t for t in texts) == 6, texts
    assert any(" left (pid " in t and ": liveliness lost)" in t for t in texts), texts
    assert figures["joins"] == 6 and figures["leaves"] >= 1 and figures["held"] <= 5
    view.send_signal(signal.SIGINT)
    assert view.wait(timeout=15) == 0
