"""The end of a run: the record holds the events that came before the world's stop, and none of
those its stop causes. A real world in this process, on its own Zenoh router."""

from __future__ import annotations

from pathlib import Path

from quietswarm.processes.ports import free_tcp_port
from swarm_contract.keys import Keys
from swarm_contract.record import read_record
from swarm_contract.scenario import load_scenario
from swarm_runtime.zenoh_session import ZenohArgs
from swarm_runtime.zenoh_threads import on_network_thread
from world_server.world import WorldOptions, WorldServer

OPEN_FIELD = Path(__file__).resolve().parents[1] / "scenarios" / "open_field.toml"


def leave(slot: int) -> dict:
    return {"type": "leave", "slot": slot, "pid": 100 + slot, "host": "h", "t": 1.0,
            "reason": "liveliness lost"}


def test_robots_leaving_on_the_stop_are_not_events_of_the_run(tmp_path):
    path = tmp_path / "end.qsrec"
    zenoh = ZenohArgs("router", listen=(f"tcp/127.0.0.1:{free_tcp_port()}",))
    world = WorldServer(load_scenario(OPEN_FIELD, steps=1), WorldOptions(path, zenoh, Keys("qs-finish")))
    world.open()
    try:
        world.events.put(leave(1))          # a robot that went during the run
        # A robot that goes as soon as it hears the stop, at its fastest: a subscriber in the
        # world's own session, run on the network thread, which Zenoh calls from inside the
        # stop's put (on the world's own thread, so before put returns, every time).
        heard = []
        gone_on_stop = world.session.declare_subscriber(world.keys.stop, on_network_thread(
            lambda _sample: (heard.append(1), world.events.put(leave(2)))))
        summary = world.finish("completed")
        gone_on_stop.undeclare()
    finally:
        world.close()
    assert heard, "the stop never reached the subscriber"
    assert summary["reason"] == "completed"
    assert read_record(path).events["leave"] == [leave(1)]
