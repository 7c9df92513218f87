"""A robot's answering loop on its own clock, and the newest-scan holder it reads (no bus)."""

from __future__ import annotations

import threading
import time

from quietswarm.drops import DropCounter
from quietswarm.specs import FreeClockSpec
from robot_agent.answer import LatestScan, Responder, answer_on_own_clock

CLOCK = FreeClockSpec(period_s=0.05, phase_s=0.0, jitter_s=0.0, seed=1)


def _responder() -> Responder:
    # No brain and no publisher: these loops never get a scan to answer.
    return Responder(brain=None, publisher=None, slot=0, lease=1, dim=2, drops=DropCounter("test"))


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
