"""A robot's answering loop on its own clock, the newest-scan holder it reads, and the rehearsal
before its first scan (no bus)."""

from __future__ import annotations

import dataclasses
import threading
import time

import pytest

from robot_agent.responder import LatestScan, Responder, answer_on_own_clock, rehearse
from robot_agent.controller import Controller
from swarm_runtime.drop_counter import DropCounter
from swarm_contract.scenario import load_scenario
from swarm_contract.specs import FreeClockSpec
from swarm_contract.wire import pack_scan

CLOCK = FreeClockSpec(period_s=0.05, phase_s=0.0, jitter_s=0.0, seed=1)


def _responder() -> Responder:
    # No publisher: these loops never get a scan to answer.
    params = load_scenario("scenarios/scale.toml").robot_params(0)
    return Responder(Controller(params), publisher=None, slot=0, lease=1, dim=2, drops=DropCounter("test"))


def test_latest_scan_keeps_only_the_newest():
    latest = LatestScan()
    assert latest.take(timeout_s=0) is None
    latest.put(b"first")
    latest.put(b"second")
    payload, _arrived = latest.take(timeout_s=0)
    assert payload == b"second" and latest.overwritten == 1
    assert latest.take(timeout_s=0) is None      # taken once only


def test_own_clock_returns_once_the_world_has_gone_silent():
    responder = _responder()
    responder.heard_now()                       # a scan came once, then nothing
    started = time.monotonic()
    answer_on_own_clock(responder, LatestScan(), threading.Event(), CLOCK, silence_s=0.3)
    assert 0.25 <= time.monotonic() - started < 5.0


def test_own_clock_waits_through_silence_before_the_first_scan_until_stopped():
    # Before any scan the world may still be waiting for robots: that silence is not a reason
    # to ask again, so only the stop ends the loop.
    stop = threading.Event()
    threading.Timer(0.5, stop.set).start()
    started = time.monotonic()
    answer_on_own_clock(_responder(), LatestScan(), stop, CLOCK, silence_s=0.1)
    assert time.monotonic() - started >= 0.45


class _Kept:
    """A publisher that keeps what it is given."""

    def __init__(self):
        self.payloads: list[bytes] = []

    def put(self, payload: bytes) -> None:
        self.payloads.append(payload)


@pytest.mark.parametrize("scenario, slot", [("scenarios/paper_v.toml", 0), ("scenarios/paper_v.toml", -1),
                                            ("scenarios/scale.toml", 3)])
def test_rehearsal_publishes_nothing_and_leaves_the_robot_as_it_was(scenario, slot):
    spec = load_scenario(scenario)
    slot = slot % spec.robots.count
    params = spec.robot_params(slot)
    publisher = _Kept()
    responder = Responder(Controller(params), publisher, slot, 7, params.dim, DropCounter("test"))
    before = (responder.last_seq, responder.controller.next_switch, responder.controller.waypoint,
              responder.controller.cost_name)
    rehearse(params, slot, 7)
    assert publisher.payloads == []
    assert (responder.last_seq, responder.controller.next_switch, responder.controller.waypoint,
            responder.controller.cost_name) == before
    # ... and the robot still answers its first real scan, scan 0.
    assert responder.check(pack_scan(slot, 0, 0.0, [[3.0, 0.0]], [0.0, 0.0])) is not None


def test_rehearsal_runs_every_robot_of_the_shipped_scenarios_and_3d():
    for scenario in ("scenarios/paper_corridor.toml", "scenarios/paper_v.toml", "scenarios/open_field.toml"):
        spec = load_scenario(scenario)
        for slot in range(spec.robots.count):
            rehearse(spec.robot_params(slot), slot, 1, passes=1)     # raises if any path breaks
    follower = load_scenario("scenarios/scale.toml").robot_params(0)   # spacing cost, no switches
    rehearse(dataclasses.replace(follower, dim=3), 0, 1, passes=1)
