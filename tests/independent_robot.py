"""A robot written from docs/wire.md alone: plain zenoh and msgpack, hand-built maps.

It imports nothing of ours (tests/test_wire_conformance.py checks that), so a run it passes
shows that the page, not our Python, is the contract. Section numbers below are the page's.

    python tests/independent_robot.py ENDPOINT PREFIX [JOIN_TIMEOUT_S]

It steps toward its neighbours, keeping the spacing of its current cost (with spacing 0 that
is a step to their centroid), or, given a leader path, walks its waypoints; either step is
clamped by the paper's constraints (1) and (2). Range-finder readings (section 4.2), where the
world sends them, are checked and left unused. It answers only the newest scan it holds, so a
burst of queued scans after a stall costs one answer (section 5, step 8), and it tells its own
link lapsing (the world's token DELETE, then PUT) from a world that went (section 9). Exit
status: 0 after the stop, 3 when the world is full, 4 when no world answered before the deadline.
"""

from __future__ import annotations

import math
import os
import signal
import socket
import sys
import threading
import time
from collections import Counter

import msgpack
import zenoh

VERSION = 4
PARAMS = {"dim", "dt_s", "dm", "gamma", "costs", "plan", "leader_path", "free_clock"}
OPTIONAL_PARAMS = {"walls", "autonomous", "robust_clamp"}    # section 3: only where the scenario has them
EXIT_OK, EXIT_NO_SLOT, EXIT_NO_WORLD = 0, 3, 4
LOST = "lost"           # the world's token went without a stop: start again (section 9)
LINK_BACK_S = 5.0       # section 9: how long a DELETE of the world's token waits for its PUT
LIMITS = dict(max_array_len=10_000, max_map_len=64, max_str_len=4096, max_bin_len=4096,
              max_ext_len=0)


def log(message: str) -> None:
    sys.stderr.write(f"independent robot {os.getpid()}: {message}\n")
    sys.stderr.flush()


# ---------------------------------------------------------------- messages (sections 3, 4)

def pack(kind: str, **fields) -> bytes:
    return msgpack.packb({"v": VERSION, "type": kind, **fields}, use_bin_type=True)


def unpack(payload: bytes, kind: str, fields: set[str]) -> dict | None:
    """The map of a well-formed `kind` message with exactly `fields`, else None."""
    if len(payload) > 1 << 20:
        return None
    try:
        obj = msgpack.unpackb(payload, raw=False, **LIMITS)
    except Exception:       # msgpack raises several kinds; all mean "not a message"
        return None
    if not isinstance(obj, dict) or type(obj.get("v")) is not int or obj["v"] != VERSION:
        return None
    if obj.get("type") != kind or set(obj) != {"v", "type", *fields}:
        return None
    return obj


def is_int(x) -> bool:
    return type(x) is int and 0 <= x < 1 << 63     # bool is not int here, on purpose


def is_num(x) -> bool:
    return type(x) in (int, float) and math.isfinite(x)


def is_vec(x, dim: int) -> bool:
    return type(x) is list and len(x) == dim and all(is_num(c) for c in x)


def need(ok: bool, what: str) -> None:
    if not ok:
        raise ValueError(what)


def read_welcome(payload: bytes) -> dict | None:
    """The welcome's map if it holds what this robot uses, in the types it needs."""
    w = unpack(payload, "welcome", {"slot", "lease", "params", "tenancy", "credential"})
    if w is None:
        return None
    try:
        need(is_int(w["slot"]) and is_int(w["lease"]), "slot, lease")
        p = w["params"]
        need(type(p) is dict and PARAMS <= set(p) <= PARAMS | OPTIONAL_PARAMS, "params keys")
        walls = p.get("walls")      # section 4.2: then every scan carries `ranges`
        need(walls is None or (type(walls) is dict and is_int(walls.get("beams"))
                               and walls["beams"] >= 4 and walls["beams"] % 2 == 0
                               and is_num(walls.get("range")) and walls["range"] > 0), "walls")
        need(type(p["dim"]) is int and 1 <= p["dim"] <= 3, "dim")
        dim = p["dim"]
        need(all(is_num(p[k]) and p[k] > 0 for k in ("dt_s", "dm", "gamma")), "dt_s, dm, gamma")
        need(type(p["costs"]) is dict and all(type(c) is dict for c in p["costs"].values()), "costs")
        plan = p["plan"]
        need(type(plan) is dict and plan.get("initial") in p["costs"], "plan.initial")
        need(type(plan.get("switches", [])) is list, "plan.switches")
        for s in plan.get("switches", []):
            need(type(s) is dict and s.get("cost") in p["costs"] and type(s.get("at")) is dict, "switch")
        path = p["leader_path"]
        if path is not None:
            need(type(path) is dict and type(path.get("waypoints")) is list and path["waypoints"]
                 and all(is_vec(q, dim) for q in path["waypoints"]), "waypoints")
            need(all(is_num(path.get(k)) and path[k] > 0 for k in ("step_length", "tolerance")),
                 "path lengths")
    except ValueError as exc:
        log(f"unusable welcome ({exc})")
        return None
    return w


# ---------------------------------------------------------------- steering (sections 4.1, 8)

def dot(a, b) -> float:
    return sum(x * y for x, y in zip(a, b))


def norm(a) -> float:
    return math.sqrt(dot(a, a))


def clamp(step: list[float], points: list[list[float]], dm: float) -> list[float]:
    """Shorten (never stretch) to s_max(u) = min((dm - max_p |x_p|)/2, min_q u.x_q): (1), (2)."""
    length = norm(step)
    if length == 0.0:
        return [0.0] * len(step)
    u = [c / length for c in step]
    behind = max((norm(p) for p in points if dot(u, p) <= 0.0), default=0.0)
    ahead = min((dot(u, p) for p in points if dot(u, p) > 0.0), default=math.inf)
    allowed = max(0.0, min((dm - behind) / 2.0, ahead))
    return [c * min(length, allowed) for c in u]


def fires(trigger: dict, fix: list[float]) -> bool:
    """Section 4.1's triggers, tested on the world-frame fix; anything else never fires."""
    rel = lambda key: [f - c for f, c in zip(fix, trigger[key])]
    try:
        if trigger["kind"] == "halfplane":
            return dot(rel("point"), trigger["normal"]) >= 0.0
        if trigger["kind"] == "disk":
            return norm(rel("center")) <= trigger["radius"]
    except (KeyError, TypeError):
        pass
    return False


class Steering:
    """One slot's motion: its switch plan's progress and (for the leader) its next waypoint."""

    def __init__(self, params: dict):
        self.p = params
        self.switched = 0
        self.waypoint = 0

    def spacing(self, fix: list[float]) -> float:
        plan = self.p["plan"]
        switches = plan.get("switches", [])
        if self.switched < len(switches) and fires(switches[self.switched]["at"], fix):
            self.switched += 1          # at most one switch per scan, in order
        name = plan["initial"] if self.switched == 0 else switches[self.switched - 1]["cost"]
        cost = self.p["costs"][name]
        d = cost.get("d0", cost.get("d1", 0.0))
        return float(d) if is_num(d) else 0.0

    def step(self, points: list[list[float]], fix: list[float]) -> list[float]:
        dim, dm = self.p["dim"], self.p["dm"]
        path = self.p["leader_path"]
        if path is not None:
            want = self._toward_waypoint(path, fix)
        else:
            d = self.spacing(fix)
            want = [0.0] * dim
            for x in points:    # mean of (|x_k| - d) u(x_k): to the centroid when d = 0
                r = norm(x)
                if r > 0.0:
                    for i in range(dim):
                        want[i] += self.p["gamma"] * (r - d) * x[i] / r / len(points)
        return clamp(want, points, dm)

    def _toward_waypoint(self, path: dict, fix: list[float]) -> list[float]:
        points = path["waypoints"]
        to = lambda i: [w - f for w, f in zip(points[i], fix)]     # world axes = robot axes
        while self.waypoint < len(points) and norm(to(self.waypoint)) <= path["tolerance"]:
            self.waypoint += 1          # passed (several at once if they are close)
        if self.waypoint == len(points):
            return [0.0] * len(fix)     # past the last waypoint: stand still
        ahead = to(self.waypoint)
        r = norm(ahead)                 # > tolerance > 0
        return [c * min(path["step_length"], r) / r for c in ahead]


# ---------------------------------------------------------------- a slot (section 5, steps 6-8)

class Seat:
    def __init__(self, session, prefix: str, welcome: dict, ended: threading.Event, grace_s: float):
        self.slot, self.lease, self.params = welcome["slot"], welcome["lease"], welcome["params"]
        self.steering = Steering(self.params)
        self.last_seq = -1
        self.dropped: Counter[str] = Counter()
        self.since, self.heard_any, self.grace_s = time.monotonic(), False, grace_s
        self.publisher = session.declare_publisher(f"{prefix}/slot/{self.slot}/cmd")
        # Matched before subscribing, or our first command may go to nobody (step 6).
        until = time.monotonic() + 5.0
        while not self.publisher.matching_status.matching and time.monotonic() < until \
                and not ended.is_set():
            time.sleep(0.01)
        # Section 5 step 8: the callback only keeps the newest payload; a thread of our own
        # answers what it holds, so a burst of queued scans after a stall costs one answer.
        self.newest: bytes | None = None
        self.arrived = 0.0
        self.newest_lock, self.wake, self.closed = threading.Lock(), threading.Event(), False
        self.overwritten = 0
        self.answerer = threading.Thread(target=self.answer_newest, daemon=True)
        self.answerer.start()
        self.scans = session.declare_subscriber(f"{prefix}/slot/{self.slot}/scan", self.on_scan)

    def silent_for(self) -> float:
        """Seconds without a good scan; before the first, only what lies past the grace."""
        quiet = time.monotonic() - self.since
        return quiet if self.heard_any else max(0.0, quiet - self.grace_s)

    def on_scan(self, sample) -> None:
        """Checked here, so garbage never pushes a real scan out of the one-place holder."""
        heard = time.monotonic()
        scan = self.checked(sample.payload.to_bytes())
        if scan is None:
            return
        with self.newest_lock:
            if self.newest is not None:
                self.overwritten += 1           # never answered: a newer scan came first
            self.newest, self.arrived = scan, heard
            self.since, self.heard_any = heard, True
        self.wake.set()

    def answer_newest(self) -> None:
        while True:
            self.wake.wait()
            with self.newest_lock:
                scan, heard, self.newest = self.newest, self.arrived, None
                self.wake.clear()
            if self.closed:
                return
            if scan is not None:
                self.answer(scan, heard)

    def checked(self, payload: bytes) -> dict | None:
        """The scan if it is well formed, ours and newer than any we hold or answered (section 5)."""
        walls = self.params.get("walls")
        fields = {"slot", "seq", "t_s", "points", "fix"} | ({"ranges"} if walls else set())
        scan = unpack(payload, "scan", fields)
        dim = self.params["dim"]
        if scan is None or not (is_int(scan["slot"]) and is_int(scan["seq"]) and is_num(scan["t_s"])
                                and type(scan["points"]) is list and len(scan["points"]) <= 10_000
                                and all(is_vec(x, dim) for x in scan["points"])
                                and is_vec(scan["fix"], dim)
                                and (not walls or (type(scan["ranges"]) is bytes
                                                   and len(scan["ranges"]) == 2 * walls["beams"]))):
            self.dropped["malformed"] += 1      # counted and ignored, never acted on
            return None
        held = self.newest
        if scan["slot"] != self.slot or scan["seq"] <= max(self.last_seq, held["seq"] if held else -1):
            self.dropped["not ours or old"] += 1
            return None
        return scan

    def answer(self, scan: dict, heard: float) -> None:
        if scan["seq"] <= self.last_seq:
            return
        self.last_seq = scan["seq"]
        step = self.steering.step(scan["points"], scan["fix"])
        sent = time.monotonic()
        try:
            self.publisher.put(pack("cmd", slot=self.slot, lease=self.lease, seq=scan["seq"],
                                    step=step, compute_s=sent - heard, heard_at=heard, sent_at=sent))
        except Exception as exc:       # the session is closing under us
            self.dropped[f"unsent ({type(exc).__name__})"] += 1

    def leave(self) -> None:
        for entity in (self.scans, self.publisher):
            entity.undeclare()
        self.stop_answering()

    def stop_answering(self) -> None:
        self.closed = True
        self.wake.set()
        if self.overwritten:
            self.dropped["backlog (not answered: a newer scan came)"] += self.overwritten
            self.overwritten = 0


# ---------------------------------------------------------------- a robot's life (sections 5, 9)

def boot_id() -> str:
    try:
        with open("/proc/sys/kernel/random/boot_id") as f:
            return f.read().strip()
    except OSError:
        return ""


class Robot:
    def __init__(self, endpoint: str, prefix: str, join_timeout_s: float):
        self.endpoint, self.prefix, self.join_timeout_s = endpoint, prefix, join_timeout_s
        self.dropped: Counter[str] = Counter()

    def run(self) -> int:
        while True:
            deadline = time.monotonic() + self.join_timeout_s
            session = self.open(deadline)
            if session is None:
                return EXIT_NO_WORLD
            held: list = []
            try:
                outcome = self.life(session, deadline, held)
            finally:
                for entity in reversed(held):   # undeclared before the session closes
                    try:
                        entity.undeclare()
                    except Exception:
                        pass
                closer = threading.Thread(target=session.close, daemon=True)
                closer.start()
                closer.join(3.0)                # a broken link can block close()
            if outcome != LOST:
                if self.dropped:
                    log(f"dropped scans: {dict(self.dropped)}")
                return outcome
            log("the world went without a stop; joining again")

    def open(self, deadline: float):
        config = zenoh.Config()
        for key, value in (("mode", '"client"'), ("connect/endpoints", f'["{self.endpoint}"]'),
                           ("scouting/multicast/enabled", "false"),
                           ("transport/shared_memory/enabled", "false")):
            config.insert_json5(key, value)
        delay = 0.1
        while True:
            try:
                return zenoh.open(config)
            except zenoh.ZError as exc:
                if time.monotonic() + delay > deadline:
                    log(f"cannot connect to {self.endpoint}: {exc}")
                    return None
            time.sleep(delay)
            delay = min(2 * delay, 1.0)

    def life(self, session, deadline: float, held: list):
        P = self.prefix
        zid = str(session.info.zid())
        ended, world_gone, world_back = threading.Event(), threading.Event(), threading.Event()
        gone_at = [0.0]

        def on_stop(sample) -> None:
            stop = unpack(sample.payload.to_bytes(), "stop", {"reason"})
            if stop is not None and isinstance(stop["reason"], str):
                ended.set()

        def on_world(sample) -> None:
            if sample.kind == zenoh.SampleKind.DELETE:
                gone_at[0] = time.monotonic()
                world_back.clear()
                world_gone.set()
            elif world_gone.is_set():       # a PUT after a DELETE: our link is back (section 9)
                world_back.set()

        held.append(session.liveliness().declare_token(f"{P}/robot/alive/{zid}"))
        held.append(session.declare_subscriber(f"{P}/ctl/stop", on_stop))
        held.append(session.liveliness().declare_subscriber(f"{P}/world/alive", on_world, history=True))
        welcome = self.join(session, zid, deadline, ended)
        if ended.is_set():
            return EXIT_OK
        if isinstance(welcome, int):
            return welcome
        seat = Seat(session, P, welcome, ended, self.join_timeout_s)
        log(f"joined slot {seat.slot}" + (" as the leader" if seat.params["leader_path"] else ""))
        silence_s = max(2.0, 20 * seat.params["dt_s"])
        unanswered_since = None
        try:
            while True:
                if ended.wait(0.1):
                    return EXIT_OK
                if world_gone.is_set():
                    # The stop is sent before the token goes, but on another subscription it
                    # may come second: give it a moment.
                    if ended.wait(1.0):
                        return EXIT_OK
                    # Section 9: a PUT soon after means our own link lapsed and came back (same
                    # session): ask, do not start over. No PUT: the world went.
                    if not world_back.wait(LINK_BACK_S):
                        return LOST
                    world_gone.clear()
                    world_back.clear()
                    log(f"the world's token went and came back ({time.monotonic() - gone_at[0]:.2f} s after): "
                        "our link lapsed; asking for our slot")
                elif seat.silent_for() < silence_s:
                    continue
                asked_at = time.monotonic()
                again = self.join(session, zid, asked_at + 5.0, ended)
                if ended.is_set():
                    return EXIT_OK      # a stop heard while asking wins
                if again == EXIT_NO_WORLD:
                    unanswered_since = unanswered_since or asked_at
                    if time.monotonic() - unanswered_since >= self.join_timeout_s:
                        log("no world has answered; giving up")
                        return EXIT_NO_WORLD
                else:
                    unanswered_since = None
                if isinstance(again, dict) and (again["slot"], again["lease"]) != (seat.slot, seat.lease):
                    log(f"slot {seat.slot} was vacated while we heard nothing; now slot {again['slot']}")
                    seat.leave()
                    self.dropped.update(seat.dropped)
                    seat = Seat(session, P, again, ended, self.join_timeout_s)
                seat.since = time.monotonic()   # count the silence again from this ask
        finally:
            seat.stop_answering()
            self.dropped.update(seat.dropped)
            held.extend([seat.publisher, seat.scans])

    def join(self, session, zid: str, deadline: float, ended: threading.Event):
        """A welcome (dict), EXIT_NO_SLOT, or EXIT_NO_WORLD once the deadline passed."""
        request = pack("join", pid=os.getpid(), host=socket.gethostname(), zid=zid, boot_id=boot_id(),
                       claim=None)
        delay = 0.05
        while time.monotonic() < deadline and not ended.is_set():
            payload = None
            for reply in session.get(f"{self.prefix}/join", payload=request, timeout=2.0):
                if reply.ok is not None:
                    payload = reply.ok.payload.to_bytes()
                    break
            if payload is not None:
                refusal = unpack(payload, "refusal", {"reason"})
                if refusal is not None and isinstance(refusal["reason"], str):
                    if "slots are held" in refusal["reason"]:
                        log(f"refused: {refusal['reason']}")
                        return EXIT_NO_SLOT
                    if refusal["reason"].startswith("malformed"):
                        log(f"refused: {refusal['reason']}")    # our bug: say so, keep trying
                else:
                    welcome = read_welcome(payload)
                    if welcome is not None:
                        return welcome
            ended.wait(delay)
            delay = min(2 * delay, 1.0)
        return EXIT_NO_WORLD


def _interrupt(*_args) -> None:
    raise KeyboardInterrupt


def main(argv: list[str]) -> int:
    if len(argv) not in (2, 3):
        print(__doc__, file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, _interrupt)
    robot = Robot(argv[0], argv[1], float(argv[2]) if len(argv) == 3 else 60.0)
    try:
        return robot.run()
    except KeyboardInterrupt:
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
