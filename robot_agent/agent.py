"""The robot process: a sensor client and its steering, nothing else.

It starts with no identity, declares a liveliness token (its presence, as the world sees it),
asks the world for a slot, then answers each scan of its slot with one command. It keeps no
history of others and talks to no other robot. It stops when the world says the run is over,
or on SIGINT / SIGTERM. If the world's liveliness token goes without a stop (its link to the
world broke, say it was paused past Zenoh's lease, or the world died) it starts again as a
robot that has just arrived: a new session, a new join, until the join deadline.
"""

from __future__ import annotations

import os
import signal
import socket
import sys
import threading
import time
from dataclasses import dataclass

from robot_agent.answer import LatestScan, Responder, answer_on_own_clock, rehearse
from robot_agent.brain import Brain
from swarm_contract.drops import DropCounter
from swarm_contract.hostclock import boot_id
from swarm_contract.keys import Keys
from swarm_contract.parent_death import die_with_parent
from swarm_contract.wire import JoinRequest, Refusal, Welcome, WireError, decode_reply, encode_join_request
from swarm_contract.zenoh_config import (ZenohArgs, close_session, on_network_thread, open_session,
                                         undeclare_all, use_one_runtime_thread)

EXIT_OK, EXIT_NO_SLOT, EXIT_NO_WORLD = 0, 3, 4
LOST_WORLD = -1     # _serve's outcome when the world's token went before its stop message
# A robot that hears no scan for this long (and at least this many periods) asks the world
# whether it still holds its slot.
SILENCE_MIN_S, SILENCE_PERIODS = 2.0, 20


@dataclass(frozen=True)
class RobotOptions:
    zenoh: ZenohArgs
    keys: Keys = Keys()
    join_timeout_s: float = 60.0
    parent_pid: int | None = None     # set by `swarm run`: die with the supervisor


def _die_with_parent(parent_pid: int) -> None:
    """Ask Linux to SIGKILL us if our parent (the spawner) dies, so a killed `swarm run` leaves
    no orphans. SIGKILL, not SIGTERM: a robot stopped by a pause fault would hold a SIGTERM
    until continued, and with its parent gone nobody would continue it. An orderly end comes
    as the spawner's forwarded SIGTERM (with a SIGCONT), or the world's stop message."""
    if not die_with_parent(parent_pid, signal.SIGKILL):
        raise SystemExit(EXIT_NO_WORLD)


def _sigterm_as_interrupt(*_args) -> None:
    raise KeyboardInterrupt


def join_world(session, keys: Keys, zid: str, deadline: float, log, quiet: bool = False) -> Welcome | int:
    """Ask the world for a slot until the deadline: a welcome, EXIT_NO_SLOT or EXIT_NO_WORLD.
    `quiet`: say nothing of waiting (the caller says it once for a series of asks)."""
    request = encode_join_request(JoinRequest(pid=os.getpid(), host=socket.gethostname(), zid=zid,
                                              boot_id=boot_id()))
    delay = 0.05
    said_waiting = False
    while time.monotonic() < deadline:
        reply = None
        for answer in session.get(keys.join, payload=request,
                                  timeout=max(0.05, min(2.0, deadline - time.monotonic()))):
            if answer.ok is not None:
                try:
                    reply = decode_reply(answer.ok.payload.to_bytes())
                except WireError as exc:
                    log(f"unusable join reply ({exc}); asking again")
                break
        if isinstance(reply, Welcome):
            return reply
        if isinstance(reply, Refusal) and "slots are held" in reply.reason:
            log(f"the world refused: {reply.reason}")
            return EXIT_NO_SLOT
        if reply is None and not said_waiting and not quiet:
            log(f"waiting for a world on {keys.join} ...")
            said_waiting = True
        time.sleep(delay)
        delay = min(delay * 2, 1.0)
    if not quiet:
        log("no world answered before the join deadline")
    return EXIT_NO_WORLD


def connect(options: RobotOptions, deadline: float, log):
    """A client session, retried until the deadline: robots may well start before the world."""
    delay, said = 0.1, False
    while True:
        try:
            return open_session(options.zenoh)
        except ValueError as exc:       # a bad --config: retrying will not help
            log(str(exc))
            return None
        except ConnectionError as exc:
            if time.monotonic() + delay > deadline:
                log(f"{exc}; giving up")
                return None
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

    use_one_runtime_thread()
    while True:
        deadline = time.monotonic() + options.join_timeout_s
        session = connect(options, deadline, log)
        if session is None:
            return EXIT_NO_WORLD
        outcome = _serve(session, options.keys, deadline, log, prefix, options.join_timeout_s)
        if outcome != LOST_WORLD:
            return outcome
        # Our link to the world broke (say we were paused past Zenoh's lease) or the world went
        # without saying the run is over: start again, as a robot that has just arrived.
        log("lost the world without a stop; joining again until the join deadline")
        prefix[0] = f"robot pid {os.getpid()}"


def _seat(session, keys: Keys, welcome: Welcome, log, prefix: list[str], ended: threading.Event,
          first_scan_grace_s: float):
    """Take the slot a welcome gives: a brain, the command publisher (matched before the scan
    subscription, so the first command is not lost), a responder (rehearsed), the scan
    subscription. A first scan not come within `first_scan_grace_s` is a silence to ask about.
    Returns (responder, the newest-scan holder when free running or None, entities)."""
    brain = Brain(welcome.params)
    prefix[0] = f"robot slot {welcome.slot} (pid {os.getpid()})"
    log("joined" + (" as the leader" if brain.is_leader else ""))
    # Command route first, then the scan subscription: the world starts a run
    # once every scan publisher matches a subscriber, and by then our first command must not be
    # lost to a publisher that has not yet learnt of the world's subscription.
    publisher = session.declare_publisher(keys.cmd(welcome.slot))
    matched_by = time.monotonic() + 5.0
    while not publisher.matching_status.matching and time.monotonic() < matched_by and not ended.is_set():
        time.sleep(0.01)
    responder = Responder(brain, publisher, welcome.slot, welcome.lease, welcome.params.dim,
                          DropCounter(prefix[0]), first_scan_grace_s)
    rehearse(welcome.params, welcome.slot, welcome.lease)    # the first real answer as fast as later ones
    latest = None
    if welcome.params.free_clock is None:
        # On the world's clock the answer is computed on Zenoh's receiving thread: no hand-off
        # to another thread, so no wake-up latency between a scan and its command.
        scans = session.declare_subscriber(keys.scan(welcome.slot), on_network_thread(responder.on_sample))
    else:
        latest = LatestScan()

        def keep(sample) -> None:
            responder.heard_now()
            latest.put(sample.payload.to_bytes())
        scans = session.declare_subscriber(keys.scan(welcome.slot), keep)
    return responder, latest, [publisher, scans]


def _serve(session, keys: Keys, deadline: float, log, prefix: list[str], join_timeout_s: float) -> int:
    """One session's life: join, answer scans until the run ends; an exit status or LOST_WORLD.
    A world that is gone without a word (killed: Zenoh tells no robot that came after its token
    of that token's end) leaves only silence, so a silence that no world answers for
    `join_timeout_s` ends the robot too; before the first scan, a silence counts only once it
    has lasted that long (robot_agent/silence.py)."""
    held = []    # every declared entity, undeclared on the way out (callbacks live on until then)
    why: list[str] = []     # the first of "stop" (the run is over) and "lost" (the world went)
    ended = threading.Event()

    def end(reason: str) -> None:
        why.append(reason)
        ended.set()
    try:
        zid = str(session.info.zid())
        held.append(session.liveliness().declare_token(keys.robot_alive(zid)))
        # Both on Zenoh's receiving thread, so they are seen in the order the world sent them:
        # at the end of a run its stop comes before its token goes.
        held.append(session.declare_subscriber(keys.stop, on_network_thread(lambda _s: end("stop"))))
        held.append(session.liveliness().declare_subscriber(keys.world_alive, on_network_thread(
            lambda s: end("lost") if str(s.kind).endswith("DELETE") else None)))
        welcome = join_world(session, keys, zid, deadline, log)
        if isinstance(welcome, int):
            return welcome
        clock = welcome.params.free_clock
        responder, latest, entities = _seat(session, keys, welcome, log, prefix, ended, join_timeout_s)
        held.extend(entities)
        # Scans come at the world's period whichever clock the robot acts on.
        silence_s = max(SILENCE_MIN_S, SILENCE_PERIODS * welcome.params.dt_s)
        unanswered_since: float | None = None     # the start of a silence no world has answered
        while True:
            if clock is None:
                while not ended.wait(0.5) and responder.silent_for() < silence_s:
                    pass     # wakes now and then so signals are handled promptly
            else:
                answer_on_own_clock(responder, latest, ended, clock, silence_s)
            if ended.is_set():
                break
            # No scan for a while: has the world given our slot away (we were paused past
            # Zenoh's lease and it saw us leave)? Asking is harmless: while we hold the slot,
            # a join gives the same slot and lease back.
            asked_at = time.monotonic()
            # An ask lasts up to 5 s, but never past the end of the join timeout counted from
            # the first unanswered ask: a robot gives up on time, not one ask later.
            give_up_at = (unanswered_since or asked_at) + join_timeout_s
            again = join_world(session, keys, zid, min(asked_at + 5.0, give_up_at), log, quiet=True)
            if ended.is_set():
                break               # the stop, or the world's end, came while we asked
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
            for entity in entities:
                entity.undeclare()
                held.remove(entity)
            responder, latest, entities = _seat(session, keys, again, log, prefix, ended, join_timeout_s)
            held.extend(entities)
        if why[0] == "lost":
            return LOST_WORLD
        log("the run is over")
        return EXIT_OK
    except KeyboardInterrupt:
        log("interrupted")
        return EXIT_OK
    finally:
        undeclare_all(held)
        held.clear()
        close_session(session, timeout_s=2.0)
