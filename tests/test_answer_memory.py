"""A robot's answers leave nothing behind: after a warm-up, answering thousands more scans of
every size keeps pymalloc's count of blocks in use flat (no bus, no timing).

Why: in the hour-long soak the robots' memory grew by megabytes in pymalloc's pools, one small
block per scan kept (docs/performance.md, "Robots' memory over an hour"). Blocks in CPython's
free lists count as in use, so this sees them as well as live objects.
"""

from __future__ import annotations

import gc
import math
import sys

from robot_agent.responder import Responder, _Discard, rehearse
from robot_agent.controller import Controller
from swarm_runtime.drop_counter import DropCounter
from swarm_contract.scenario import load_scenario
from swarm_contract.wire import pack_scan

# CPython 3.11 puts a freed 20-tuple on its free list but never takes one from it (it pops only
# below 20): that list fills to 2,000 (400 kB) whatever builds the tuples, so 20-point scans
# would measure the interpreter, not us.
SIZES = [k for k in range(0, 41) if k != 20]


def _scans(slot: int, count: int, first_seq: int) -> list[bytes]:
    out = []
    for i in range(count):
        k = SIZES[i % len(SIZES)]
        points = [[(2 + (j * 7 + i) % 28) * math.cos(j + i), (2 + (j * 7 + i) % 28) * math.sin(j + i)]
                  for j in range(k)]
        out.append(pack_scan(slot, first_seq + i, 0.1 * (first_seq + i), points, [0.5 * i, -0.25 * i]))
    return out


def test_answers_to_scans_of_every_size_keep_no_blocks():
    params = load_scenario("scenarios/scale.toml", robots=50).robot_params(3)
    rehearse(params, 3, 1)
    responder = Responder(Controller(params), _Discard(), 3, 1, params.dim, DropCounter("test"))
    warm, measured = _scans(3, 2 * len(SIZES), 0), _scans(3, 100 * len(SIZES), 2 * len(SIZES))
    # No collection while measuring: a full one empties the free lists, and hides what they
    # keep; what lives in cycles would show as growth too.
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        for payload in warm:
            responder.answer(responder.check(payload), 0.0, 0.0)
        before = sys.getallocatedblocks()
        for payload in measured:
            responder.answer(responder.check(payload), 0.0, 0.0)
        kept = sys.getallocatedblocks() - before
    finally:
        if was_enabled:
            gc.enable()
    assert responder.last_seq == 102 * len(SIZES) - 1     # every scan was answered
    # Before the fix (the scan's tuple of points built from a generator) these 4,000 answers
    # kept 1,702 blocks; now 2.
    assert kept < 50, f"{len(measured)} answers kept {kept} pymalloc blocks"
