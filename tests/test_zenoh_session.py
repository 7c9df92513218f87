"""The Zenoh settings every quietswarm process shares, checked on real sessions over loopback."""

from __future__ import annotations

import json
import threading

import pytest

from quietswarm.processes.ports import free_tcp_port
from swarm_runtime.zenoh_session import ZenohArgs, close_session, make_config, open_session
from swarm_runtime.zenoh_threads import on_network_thread


def _setting(config, key: str):
    return json.loads(config.get_json(key))


def test_the_default_config_is_a_star_without_shared_memory():
    config = make_config(ZenohArgs("client", ("tcp/127.0.0.1:7447",)))
    assert _setting(config, "mode") == "client"
    assert _setting(config, "connect/endpoints") == ["tcp/127.0.0.1:7447"]
    assert _setting(config, "scouting/multicast/enabled") is False
    assert _setting(config, "transport/shared_memory/enabled") is False


def test_a_config_file_is_taken_as_written(tmp_path):
    path = tmp_path / "zenoh.json5"
    path.write_text('{ transport: { shared_memory: { enabled: true } } }')
    config = make_config(ZenohArgs("peer", config_file=str(path)))
    assert _setting(config, "transport/shared_memory/enabled") is True
    assert _setting(config, "mode") == "peer"      # the flag still wins over the file


def test_an_unusable_config_file_is_one_clear_error(tmp_path):
    path = tmp_path / "broken.json5"
    path.write_text("{ mode: ")
    with pytest.raises(ValueError, match="broken.json5: not a usable Zenoh config"):
        make_config(ZenohArgs("client", config_file=str(path)))


def test_network_thread_callbacks_keep_their_python_thread_state():
    # threading.local lives in the thread state: it survives from one callback to the next
    # only if the Zenoh thread keeps its state instead of getting a new one per message.
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = open_session(ZenohArgs("router", listen=(endpoint,)))
    client = open_session(ZenohArgs("client", connect=(endpoint,)))
    local = threading.local()
    seen: list[tuple[int, int]] = []
    done = threading.Event()

    def on_sample(_sample) -> None:
        local.count = getattr(local, "count", 0) + 1
        seen.append((threading.get_ident(), local.count))
        if len(seen) == 20:
            done.set()
    held = []
    try:
        held.append(client.declare_subscriber("zc/test", on_network_thread(on_sample)))
        publisher = router.declare_publisher("zc/test")
        held.append(publisher)
        for _ in range(200):            # until the subscription has reached the router
            publisher.put(b"x")
            if done.wait(0.05):
                break
        assert done.wait(10), f"only {len(seen)} samples arrived"
    finally:
        for entity in reversed(held):
            entity.undeclare()
        close_session(client, timeout_s=5.0)
        close_session(router, timeout_s=5.0)
    assert all(ident != threading.get_ident() for ident, _ in seen)   # not the test's thread
    by_thread: dict[int, list[int]] = {}
    for ident, count in seen:
        by_thread.setdefault(ident, []).append(count)
    for counts in by_thread.values():
        assert counts == list(range(1, len(counts) + 1))
