"""How a robot answers its scans: on the world's clock (one command per scan, the default) or on
its own clock (free-running timing studies: it acts every period on the newest scan it holds).

Either way a command carries the sequence number of the scan it was computed from, so the world
can tell how old the information behind every step was.
"""

from __future__ import annotations

import math
import random
import threading
import time

from robot_agent.controller import Controller
from robot_agent.fast_answer import FastAnswer
from robot_agent.world_silence import Silence
from swarm_runtime.drop_counter import DropCounter
from swarm_contract.specs import FreeClockSpec
from swarm_contract.wire import (RobotParams, Scan, WireError, decode_scan, pack_command, pack_scan,
                                 quantize_ranges)

# Passes of the rehearsal: CPython specializes a function's bytecode only after it has run a
# few times, so one pass would leave the first real answers on the slow, generic path.
REHEARSALS = 10


def rehearse(params: RobotParams, slot: int, lease: int, passes: int = REHEARSALS) -> None:
    """Answer made-up scans before the first real one, through the same path (decode, check,
    decide, encode) and throw the commands away: a responder of its own, with a controller of its
    own, so the robot's switch plan, waypoint and last scan stay where they were.

    Why: a robot's first answer costs several times a later one (forked from the spawner):
    bytecode not yet specialized, pages still shared with the spawner until written. With
    hundreds of robots all answering scan 0 at once, that is a period's worth of CPU in period
    1 alone. The figures, rehearsed and not: docs/architecture.md ("rehearse") and
    docs/performance.md.
    """
    dim = params.dim
    rehearsal = Responder(Controller(params), _Discard(), slot, lease, dim, DropCounter("rehearsal"))
    # Eight neighbours on a ring at half the constraint radius: every cost has a gradient and
    # the clamp has links to keep.
    ring = [(0.5 * params.dm * math.cos(i * math.pi / 4), 0.5 * params.dm * math.sin(i * math.pi / 4))
            for i in range(8)]
    points = [[x, y] + [0.0] * (dim - 2) for x, y in ring]
    walls = params.walls        # a range finder: beams that meet nothing, as in the open
    ranges = None if walls is None else quantize_ranges([walls.range] * walls.beams, walls.range)
    for seq in range(passes):
        rehearsal.respond(pack_scan(slot, seq, 0.0, points, [0.0] * dim, ranges), time.monotonic())


class _Discard:
    """A publisher that publishes nothing: the rehearsal's commands go nowhere."""

    def put(self, _payload: bytes) -> None:
        pass


class LatestScan:
    """The newest scan payload only: an older one could only produce a command the world refuses."""

    def __init__(self) -> None:
        self._payload: bytes | None = None
        self._arrived = 0.0                 # time.monotonic() when it came
        self._ready = threading.Event()
        self._lock = threading.Lock()
        self.overwritten = 0

    def put(self, payload: bytes) -> None:
        with self._lock:
            if self._payload is not None:
                self.overwritten += 1
            self._payload = payload
            self._arrived = time.monotonic()
            self._ready.set()

    def take(self, timeout_s: float) -> tuple[bytes, float] | None:
        """(payload, arrival time.monotonic()) of the newest scan not yet taken, or None."""
        if timeout_s > 0 and not self._ready.wait(timeout_s):
            return None
        with self._lock:
            if self._payload is None:
                return None
            payload, self._payload = self._payload, None
            self._ready.clear()
            return payload, self._arrived


class Responder:
    def __init__(self, controller: Controller, publisher, slot: int, lease: int, dim: int, drops: DropCounter,
                 first_scan_grace_s: float = math.inf):
        self.controller, self.publisher = controller, publisher
        self.slot, self.lease, self.dim = slot, lease, dim
        self.drops = drops
        self.last_seq = -1
        self.silence = Silence(first_scan_grace_s)
        self.fast = FastAnswer.of(controller)      # None: every scan the Python way

    def silent_for(self) -> float:
        """Seconds of silence from the world that count (robot_agent/world_silence.py)."""
        return self.silence.length()

    def heard_now(self) -> None:
        self.silence.heard()

    def check(self, payload: bytes) -> Scan | None:
        """The scan, if it is well formed, ours, and newer than the last one acted on."""
        try:
            scan = decode_scan(payload, self.dim, self.controller.params.walls)
        except WireError as exc:
            self.drops.drop(exc.kind, str(exc))
            return None
        if scan.slot != self.slot:
            self.drops.drop("wrong_slot", f"scan for slot {scan.slot} on my key")
            return None
        if scan.seq <= self.last_seq:
            self.drops.drop("old_scan", f"scan {scan.seq} after scan {self.last_seq}")
            return None
        return scan

    def on_sample(self, sample) -> None:
        """World clock: one command per scan, as soon as it arrives (on Zenoh's thread)."""
        heard = time.monotonic()
        self.silence.heard(heard)
        self.respond(sample.payload.to_bytes(), heard)

    def respond(self, payload: bytes, heard: float) -> None:
        """One command for this scan, if it is ours and new: in C where it is plain (fast_answer),
        else decoded, checked and steered in Python."""
        fast = None if self.fast is None else self.fast.answer(payload, self.slot, self.last_seq)
        if fast is not None:
            self.last_seq = fast[0]
            self._send(fast[0], fast[1], heard, heard)
            return
        scan = self.check(payload)
        if scan is not None:
            self.answer(scan, heard, heard)

    def answer(self, scan: Scan, since: float, heard_at: float) -> None:
        """Decide and publish. All times are time.monotonic(): `since` starts the reported
        compute time (the scan's arrival, or a free-running robot's tick), `heard_at` is when
        the scan arrived. With the send time, the world can tell (on one machine) how long
        the scan took to come and the command to go back."""
        self.last_seq = scan.seq
        self._send(scan.seq, self.controller.decide(scan), since, heard_at)

    def _send(self, seq: int, step, since: float, heard_at: float) -> None:
        sent_at = time.monotonic()
        try:
            self.publisher.put(pack_command(self.slot, self.lease, seq, step, sent_at - since, heard_at, sent_at))
        except Exception as exc:    # zenoh.ZError once the session is closing: say so, once
            self.drops.drop("unsent", f"command for scan {seq} not sent ({exc})")


def answer_on_own_clock(responder: Responder, latest: LatestScan, stop: threading.Event,
                        clock: FreeClockSpec, silence_s: float = float("inf")) -> None:
    """Free running: act every `period_s` (from the first scan, plus the phase, plus jitter) on
    the newest scan held; a tick with nothing newer than the last one acted on does nothing.
    Returns once `stop` is set, or once no scan has arrived for `silence_s` (the caller asks
    the world whether the slot is still ours). Called again, the clock starts anew: a new
    phase from the next scan, and the jitter drawn again from the start of the seed's stream."""
    rng = random.Random(clock.seed)
    held: tuple[Scan, float] | None = None
    while held is None and not stop.is_set():
        if responder.silent_for() >= silence_s:
            return
        taken = latest.take(timeout_s=0.2)
        if taken is not None and (scan := responder.check(taken[0])) is not None:
            held = (scan, taken[1])
    t0 = time.monotonic() + clock.phase_s
    k = 0
    while not stop.is_set() and responder.silent_for() < silence_s:
        due = t0 + k * clock.period_s + rng.uniform(-clock.jitter_s, clock.jitter_s)
        k += 1
        wait = due - time.monotonic()
        if wait > 0 and stop.wait(wait):
            return
        taken = latest.take(timeout_s=0)
        if taken is not None and (scan := responder.check(taken[0])) is not None:
            held = (scan, taken[1])
        if held is not None and held[0].seq > responder.last_seq:
            responder.answer(held[0], time.monotonic(), held[1])
