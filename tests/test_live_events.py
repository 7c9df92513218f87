"""Joins, leaves and faults reach the live state: a run with a robot crashed mid-run, watched by
`swarm view` from the start, streams each as an event to the page (real processes, real Zenoh
over loopback); the state key's `events` message decodes back and a malformed one is refused."""

from __future__ import annotations

import json
import time
import urllib.request

import pytest

from quietswarm.processes.ports import free_tcp_port
from swarm_contract.state import Event, Events, decode_observation, encode_events
from swarm_contract.wire import WireError
from tests.helpers import wait_until
from tests.test_view import OPEN_FIELD, start_view


def test_events_round_trip_and_malformed_ones_are_refused():
    m = Events("run-1", 7, (Event("join", "", 3, 0.5, "pid 12 on h"), Event("fault", "crash", 2, 1.0, "x")))
    assert decode_observation(encode_events(m)) == m
    import msgpack
    bad = msgpack.packb({"v": 1, "type": "events", "run": "r", "step": 1,
                         "events": [{"type": "party", "kind": "", "slot": 1, "t_s": 0.0, "detail": ""}]})
    with pytest.raises(WireError) as err:
        decode_observation(bad)
    assert err.value.kind == "field"


def stream_events(url: str, until, timeout_s: float) -> list[dict]:
    """The page's 'events' events until `until(list)` holds."""
    out: list[dict] = []
    deadline = time.monotonic() + timeout_s
    with urllib.request.urlopen(f"{url}/events", timeout=timeout_s) as stream:
        name = None
        while time.monotonic() < deadline and not until(out):
            line = stream.readline().decode().rstrip("\n")
            if line.startswith("event: "):
                name = line[7:]
            elif line.startswith("data: ") and name == "events":
                out += json.loads(line[6:])
    return out


def test_a_crash_reaches_the_live_view(procs, tmp_path):
    port = free_tcp_port()
    prefix, endpoint = f"events{port}", f"tcp/127.0.0.1:{port}"
    _, _err, url = start_view(procs, "--connect", endpoint, "--prefix", prefix)
    procs.start(["run", OPEN_FIELD, "--steps", "600", "--listen", endpoint, "--prefix", prefix,
                 "--crash", "2@60", "--record", str(tmp_path / "run.qsrec"), "--quiet"])
    wait_until(lambda: json.loads(urllib.request.urlopen(f"{url}/status.json", timeout=5).read())["periods"] > 0,
               60, "periods streamed")
    seen = stream_events(url, lambda evs: any(e["type"] == "leave" for e in evs), 60)
    types = [e["type"] for e in seen]
    assert types.count("join") == 6, seen
    crash = [e for e in seen if e["type"] == "fault"]
    assert crash and crash[0]["kind"] == "crash" and crash[0]["slot"] == 2
    assert "SIGKILL sent to pid" in crash[0]["text"]
    assert any(e["type"] == "leave" and e["slot"] == 2 and "slot 2 left" in e["text"] for e in seen)
