"""The robot process: a sensor client and its steering, nothing else.

It starts with no identity, declares a liveliness token (its presence, as the world sees it),
asks the world for a slot, then answers each scan of its slot with one command. It keeps no
history of others and talks to no other robot. It stops when the world says the run is over,
or on SIGINT / SIGTERM. If the world's liveliness token goes without a stop (its link to the
world broke, say it was paused past Zenoh's lease, or the world died) it starts again as a
robot that has just arrived: a new session, a new join, until the join deadline.

On the locked bus (`--secure`) it starts as a newcomer that may only ask to join; the welcome
names its tenancy and that tenancy's credential, and it lives in a session of its own opened as
that user, declaring the token and keys the credential allows and nothing else.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import socket
import sys
import threading
import time
from dataclasses import dataclass

from robot_agent.responder import LatestScan, Responder, answer_on_own_clock, rehearse
from robot_agent.controller import Controller
from robot_agent.memtrace import trace_on_request
from swarm_runtime.drop_counter import DropCounter
from swarm_contract.clock_domain import boot_id
from swarm_contract.keys import Keys
from swarm_runtime.batch_policy import run_as_batch
from swarm_runtime.parent_death import die_with_parent
from swarm_runtime.process_title import robot_title, set_title
from swarm_contract.wire import (Claim, JoinRequest, Refusal, Welcome, WireError, decode_reply,
                                 encode_join_request)
from swarm_runtime.zenoh_session import SessionRefused, ZenohArgs, close_session, open_session, undeclare_all
from swarm_runtime.zenoh_threads import on_network_thread, use_one_runtime_thread

# 3: every slot is held; 4: no world answered within the join timeout; 5: the world refused
# this robot's session (a wrong or old credential, an untrusted certificate) or is not the bus
# the robot was told (docs/security.md)
EXIT_OK, EXIT_NO_SLOT, EXIT_NO_WORLD, EXIT_REFUSED = 0, 3, 4, 5
LOST_WORLD = -1     # _serve's outcome when the world's token went before its stop message
# A robot that hears no scan for this long (and at least this many periods) asks the world
# whether it still holds its slot.
SILENCE_MIN_S, SILENCE_PERIODS = 2.0, 20
SIGNAL_WAKE_S = 1.0     # the main thread's longest wait: a signal taken by another thread waits this long


@dataclass(frozen=True)
class RobotOptions:
    zenoh: ZenohArgs
    keys: Keys = Keys()
    join_timeout_s: float = 60.0
    parent_pid: int | None = None     # set by `swarm run`: die with the supervisor
    locked: bool = False    # the locked bus (--secure): join as a newcomer, live as the slot's user


def _die_with_parent(parent_pid: int) -> None:
    """Ask Linux to SIGKILL us if our parent (the spawner) dies, so a killed `swarm run` leaves
    no orphans. SIGKILL, not SIGTERM: a robot stopped by a pause fault would hold a SIGTERM
    until continued, and with its parent gone nobody would continue it. An orderly end comes
    as the spawner's forwarded SIGTERM (with a SIGCONT), or the world's stop message."""
    if not die_with_parent(parent_pid, signal.SIGKILL):
        raise SystemExit(EXIT_NO_WORLD)


def _sigterm_as_interrupt(*_args) -> None:
    raise KeyboardInterrupt


def join_world(session, keys: Keys, zid: str, deadline: float, log, quiet: bool = False,
               claim: Claim | None = None, key: str | None = None) -> Welcome | int:
    """Ask the world for a slot until the deadline: a welcome, EXIT_NO_SLOT or EXIT_NO_WORLD.
    `quiet`: say nothing of waiting (the caller says it once for a series of asks); `claim`:
    the slot we hold, proved by its lease (the locked bus); `key`: where to ask (a robot host's
    own newcomer asks at its own key, keys.join_as)."""
    key = key or keys.join
    request = encode_join_request(JoinRequest(pid=os.getpid(), host=socket.gethostname(), zid=zid,
                                              boot_id=boot_id(), claim=claim))
    delay = 0.05
    said_waiting = False
    while time.monotonic() < deadline:
        reply = None
        for answer in session.get(key, payload=request,
                                  timeout=max(0.05, min(2.0, deadline - time.monotonic()))):
            if answer.ok is not None:
                try:
                    reply = decode_reply(answer.ok.payload.to_bytes())
                except WireError as exc:
                    log(f"unusable join reply ({exc}); asking again")
                break
        if isinstance(reply, Welcome):
            return reply
        if isinstance(reply, Refusal) and reply.retry and not said_waiting and not quiet:
            log(f"the world said: {reply.reason}; asking again until the join deadline")
            said_waiting = True
        elif isinstance(reply, Refusal) and "slots are held" in reply.reason:
            log(f"the world refused: {reply.reason}")
            return EXIT_NO_SLOT
        if reply is None and not said_waiting and not quiet:
            log(f"waiting for a world on {key} ...")
            said_waiting = True
        time.sleep(delay)
        delay = min(delay * 2, 1.0)
    if not quiet:
        log("no world answered before the join deadline")
    return EXIT_NO_WORLD


def connect(zenoh: ZenohArgs, deadline: float, log):
    """A client session, retried until the deadline (robots may well start before the world);
    or an exit status: EXIT_NO_WORLD, EXIT_REFUSED (the world is up and said no)."""
    delay, said = 0.1, False
    while True:
        try:
            return open_session(zenoh)
        except ValueError as exc:       # a bad --config: retrying will not help
            log(str(exc))
            return EXIT_NO_WORLD
        except SessionRefused as exc:   # the same credential will be refused again
            log(f"refused: {exc}")
            return EXIT_REFUSED
        except ConnectionError as exc:
            if time.monotonic() + delay > deadline:
                log(f"{exc}; giving up")
                return EXIT_NO_WORLD
            if not said:
                log(f"{exc}; retrying until the join deadline")
                said = True
        time.sleep(delay)
        delay = min(delay * 2, 1.0)


def run_robot(options: RobotOptions) -> int:
    if options.parent_pid is not None:
        _die_with_parent(options.parent_pid)
    signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    # Supervised, lines start with our pid and the supervisor puts our slot there; alone, we
    # say who we are.
    supervised = options.parent_pid is not None
    prefix = [f"robot pid {os.getpid()}"]

    def log(message: str) -> None:
        # One write per line: robots share one pipe, and print() writes the newline apart.
        line = f"[{os.getpid()}] {message}" if supervised else f"{prefix[0]}: {message}"
        sys.stderr.write(line + "\n")
        sys.stderr.flush()

    set_title(robot_title(options.keys.prefix))     # ps: which run; its slot once it has one
    use_one_runtime_thread()
    run_as_batch()          # its scan does not preempt the world publishing the others'
    trace_on_request()      # QUIETSWARM_TRACEMALLOC=DIR only (robot_agent/memtrace.py)
    while True:
        deadline = time.monotonic() + options.join_timeout_s
        session = connect(options.zenoh, deadline, log)
        if isinstance(session, int):
            return session
        serve = _serve_locked if options.locked else _serve
        outcome = serve(session, options, deadline, log, prefix)
        if outcome != LOST_WORLD:
            return outcome
        # Our link to the world broke (say we were paused past Zenoh's lease) or the world went
        # without saying the run is over: start again, as a robot that has just arrived.
        log("lost the world without a stop; joining again until the join deadline")
        prefix[0] = f"robot pid {os.getpid()}"


def _seat(session, keys: Keys, welcome: Welcome, log, prefix: list[str], ended: threading.Event,
          first_scan_grace_s: float):
    """Take the slot a welcome gives: a controller, the command publisher (matched before the scan
    subscription, so the first command is not lost), a responder (rehearsed), the scan
    subscription. A first scan not come within `first_scan_grace_s` is a silence to ask about.
    Returns (responder, the newest-scan holder when free running or None, entities)."""
    controller = Controller(welcome.params)
    prefix[0] = f"robot slot {welcome.slot} (pid {os.getpid()})"
    set_title(robot_title(keys.prefix, welcome.slot, welcome.tenancy))
    log("joined" + (" as the leader" if controller.is_leader else ""))
    # Command route first, then the scan subscription: the world starts a run
    # once every scan publisher matches a subscriber, and by then our first command must not be
    # lost to a publisher that has not yet learnt of the world's subscription.
    publisher = session.declare_publisher(keys.cmd(welcome.slot, welcome.tenancy))
    matched_by = time.monotonic() + 5.0
    while not publisher.matching_status.matching and time.monotonic() < matched_by and not ended.is_set():
        time.sleep(0.01)
    responder = Responder(controller, publisher, welcome.slot, welcome.lease, welcome.params.dim,
                          DropCounter(prefix[0]), first_scan_grace_s)
    rehearse(welcome.params, welcome.slot, welcome.lease)    # the first real answer as fast as later ones
    latest = None
    if welcome.params.free_clock is None:
        # On the world's clock the answer is computed on Zenoh's receiving thread: no hand-off
        # to another thread, so no wake-up latency between a scan and its command.
        scans = session.declare_subscriber(keys.scan(welcome.slot, welcome.tenancy),
                                           on_network_thread(responder.on_sample))
    else:
        latest = LatestScan()

        def keep(sample) -> None:
            responder.heard_now()
            latest.put(sample.payload.to_bytes())
        scans = session.declare_subscriber(keys.scan(welcome.slot, welcome.tenancy), keep)
    return responder, latest, [publisher, scans]


class WorldWatch:
    """The robot's presence and its ear for the world's end: its liveliness token, the stop, and
    the world's token. Both subscribers run on Zenoh's receiving thread, so they are seen in the
    order the world sent them: at the end of a run its stop comes before its token goes."""

    def __init__(self) -> None:
        self.why: list[str] = []    # the first of "stop" (the run is over) and "lost" (the world went)
        self.ended = threading.Event()

    def end(self, reason: str) -> None:
        self.why.append(reason)
        self.ended.set()

    def declare(self, session, keys: Keys, identity: str) -> list:
        return [session.liveliness().declare_token(keys.robot_alive(identity)),
                session.declare_subscriber(keys.stop, on_network_thread(lambda _s: self.end("stop"))),
                session.liveliness().declare_subscriber(keys.world_alive, on_network_thread(
                    lambda s: self.end("lost") if str(s.kind).endswith("DELETE") else None))]

    def outcome(self, log) -> int:
        if self.why[0] == "lost":
            return LOST_WORLD
        log("the run is over")
        return EXIT_OK


def _serve(session, options: RobotOptions, deadline: float, log, prefix: list[str],
           welcome: Welcome | None = None):
    """One session's life: its token, a slot, answers to its scans until the run ends. An exit
    status or LOST_WORLD; on the locked bus (`welcome` given: this is the session of its
    tenancy) also the welcome to another slot, if the world gave ours away while we heard
    nothing (a new slot is a new session there)."""
    keys, watch, held = options.keys, WorldWatch(), []
    locked = welcome is not None
    try:
        zid = str(session.info.zid())
        if welcome is None:
            held += watch.declare(session, keys, zid)
            joined = join_world(session, keys, zid, deadline, log)
            if isinstance(joined, int):
                return joined
            welcome = joined
        else:
            assert welcome.credential is not None   # a locked bus's welcome names its tenancy
            held += watch.declare(session, keys, welcome.credential.user)
        ask = lambda claim, until: join_world(session, keys, zid, until, log, quiet=True, claim=claim)
        return _answer(session, keys, welcome, watch, held, ask, log, prefix, options.join_timeout_s,
                       reseat=not locked)
    except KeyboardInterrupt:
        log("interrupted")
        return EXIT_OK
    finally:
        undeclare_all(held)
        held.clear()
        close_session(session, timeout_s=2.0)


def _serve_locked(newcomer, options: RobotOptions, deadline: float, log, prefix: list[str]) -> int:
    """The locked bus: ask as a newcomer (which may do nothing else), then live in the slot's
    own session, opened as the tenancy's user from the welcome; a slot given away while we
    heard nothing means a new welcome, and a new session as its user."""
    try:
        user = options.zenoh.credential.user if options.zenoh.credential is not None else ""
        welcome = join_world(newcomer, options.keys, str(newcomer.info.zid()), deadline, log,
                             key=options.keys.join_as(user))
    except KeyboardInterrupt:
        log("interrupted")
        return EXIT_OK
    finally:
        close_session(newcomer, timeout_s=2.0)
    while isinstance(welcome, Welcome):
        if welcome.credential is None:
            log("the world answered without a credential: it is not on the locked bus (drop --secure)")
            return EXIT_REFUSED
        session = connect(dataclasses.replace(options.zenoh, credential=welcome.credential),
                          time.monotonic() + options.join_timeout_s, log)
        if isinstance(session, int):
            return session
        welcome = _serve(session, options, deadline, log, prefix, welcome)
    return welcome


def _answer(session, keys: Keys, welcome: Welcome, watch: WorldWatch, held: list, ask, log,
            prefix: list[str], join_timeout_s: float, reseat: bool = True):
    """Take the slot and answer its scans until the run ends: an exit status or LOST_WORLD; or,
    with `reseat` off, the welcome to another slot. A world that is gone without a word
    (killed: Zenoh tells no robot that came after its token of that token's end) leaves only
    silence, so a silence that no world answers for `join_timeout_s` ends the robot too; before
    the first scan, a silence counts only once it has lasted that long (robot_agent/world_silence.py)."""
    ended = watch.ended
    clock = welcome.params.free_clock
    responder, latest, entities = _seat(session, keys, welcome, log, prefix, ended, join_timeout_s)
    held.extend(entities)
    # Scans come at the world's period whichever clock the robot acts on.
    silence_s = max(SILENCE_MIN_S, SILENCE_PERIODS * welcome.params.dt_s)
    unanswered_since: float | None = None     # the start of a silence no world has answered
    while True:
        if clock is None:
            # Wakes when a silence could have reached silence_s, and at least once a second: Linux
            # may hand a SIGTERM to a Zenoh thread (a paused robot's, on SIGCONT), and then only
            # the next wake runs Python's handler here; the supervisor escalates after 3 s.
            while not ended.wait(min(SIGNAL_WAKE_S, max(0.0, silence_s - responder.silent_for()))):
                if responder.silent_for() >= silence_s:
                    break
        else:
            answer_on_own_clock(responder, latest, ended, clock, silence_s)
        if ended.is_set():
            return watch.outcome(log)
        # No scan for a while: has the world given our slot away (we were paused past
        # Zenoh's lease and it saw us leave)? Asking is harmless: while we hold the slot,
        # a join gives the same slot and lease back.
        asked_at = time.monotonic()
        # An ask lasts up to 5 s, but never past the end of the join timeout counted from the
        # first unanswered ask: a robot gives up on time, not one ask later.
        give_up_at = (unanswered_since or asked_at) + join_timeout_s
        again = ask(Claim(responder.slot, responder.lease), min(asked_at + 5.0, give_up_at))
        if ended.is_set():
            return watch.outcome(log)       # the stop, or the world's end, came while we asked
        # (A refusal other than a full table, as for a token the world has not seen, is
        # counted as no answer: no slot comes of it.)
        if again == EXIT_NO_WORLD:
            if unanswered_since is None:
                unanswered_since = asked_at
                log(f"no scan and no world answering; asking for {join_timeout_s:g} s")
            if time.monotonic() - unanswered_since >= join_timeout_s:
                log(f"no world has answered for {join_timeout_s:g} s; giving up")
                return EXIT_NO_WORLD
        else:
            unanswered_since = None
        if isinstance(again, int) or (again.slot, again.lease) == (responder.slot, responder.lease):
            responder.silence.restart()
            continue
        log(f"slot {responder.slot} was vacated while we heard nothing; now slot {again.slot}")
        if not reseat:
            return again
        for entity in entities:
            entity.undeclare()
            held.remove(entity)
        responder, latest, entities = _seat(session, keys, again, log, prefix, ended, join_timeout_s)
        held.extend(entities)
