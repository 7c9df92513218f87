"""When a robot's silence counts: from the last scan, and before the first only past a grace
(hand-computed, on explicit clock readings)."""

from __future__ import annotations

import math

from robot_agent.world_silence import Silence


def test_after_a_scan_the_silence_counts_from_it():
    silence = Silence(first_scan_grace_s=60.0, now=100.0)
    silence.heard(at=101.0)
    assert silence.length(now=101.0) == 0.0
    assert silence.length(now=103.5) == 2.5


def test_before_the_first_scan_only_the_quiet_past_the_grace_counts():
    silence = Silence(first_scan_grace_s=10.0, now=100.0)
    assert silence.length(now=105.0) == 0.0          # a world may still be waiting for robots
    assert silence.length(now=110.0) == 0.0
    assert silence.length(now=112.0) == 2.0


def test_without_a_grace_the_wait_for_a_first_scan_never_counts():
    silence = Silence(now=0.0)
    assert silence.first_scan_grace_s == math.inf
    assert silence.length(now=1e9) == 0.0


def test_an_ask_restarts_the_count_and_a_first_scan_still_owed_gets_its_grace_again():
    silence = Silence(first_scan_grace_s=10.0, now=100.0)
    silence.restart(at=112.0)
    assert silence.length(now=115.0) == 0.0
    assert silence.length(now=123.0) == 1.0
    silence.heard(at=130.0)
    silence.restart(at=140.0)
    assert silence.length(now=141.0) == 1.0          # heard once: no grace any more
