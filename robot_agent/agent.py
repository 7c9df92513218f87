"""The robot process: a sensor client and its steering, nothing else.

It starts with no identity, declares a liveliness token (its presence, as the world sees it),
asks the world for a slot, then answers each scan of its slot with one command. It keeps no
history of others and talks to no other robot. It stops when the world says the run is over,
when the world's own liveliness token goes, or on SIGINT / SIGTERM.
"""

from __future__ import annotations

import os
import signal
import socket
import sys
import threading
import time
from dataclasses import dataclass

from quietswarm.drops import DropCounter
from quietswarm.keys import Keys
from quietswarm.wire import JoinRequest, Refusal, Welcome, WireError, decode_reply, encode_join_request
from quietswarm.zenoh_config import ZenohArgs, on_network_thread, open_session, use_one_runtime_thread
from robot_agent.answer import LatestScan, Responder, answer_on_own_clock
from robot_agent.brain import Brain

EXIT_OK, EXIT_NO_SLOT, EXIT_NO_WORLD = 0, 3, 4


@dataclass(frozen=True)
class RobotOptions:
    zenoh: ZenohArgs
    keys: Keys = Keys()
    join_timeout_s: float = 60.0
    parent_pid: int | None = None     # set by `swarm run`: die with the supervisor


def _die_with_parent(parent_pid: int) -> None:
    """Ask Linux to SIGTERM us if the supervisor dies, so a killed `swarm run` leaves no orphans."""
    try:
        import ctypes
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except OSError:
        pass
    if os.getppid() != parent_pid:      # the parent died before prctl took effect
        raise SystemExit(EXIT_NO_WORLD)


def _sigterm_as_interrupt(*_args) -> None:
    raise KeyboardInterrupt


def join_world(session, keys: Keys, zid: str, deadline: float, log) -> Welcome | int:
    request = encode_join_request(JoinRequest(pid=os.getpid(), host=socket.gethostname(), zid=zid))
    delay = 0.05
    said_waiting = False
    while time.monotonic() < deadline:
        reply = None
        for answer in session.get(keys.join, payload=request, timeout=2.0):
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
        if reply is None and not said_waiting:
            log(f"waiting for a world on {keys.join} ...")
            said_waiting = True
        time.sleep(delay)
        delay = min(delay * 2, 1.0)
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

    keys = options.keys
    deadline = time.monotonic() + options.join_timeout_s
    use_one_runtime_thread()
    session = connect(options, deadline, log)
    if session is None:
        return EXIT_NO_WORLD
    held = []    # every declared entity: dropping one would undeclare it
    try:
        zid = str(session.info.zid())
        held.append(session.liveliness().declare_token(keys.robot_alive(zid)))
        stop = threading.Event()
        held.append(session.declare_subscriber(keys.stop, lambda _s: stop.set()))
        held.append(session.liveliness().declare_subscriber(
            keys.world_alive, lambda s: stop.set() if str(s.kind).endswith("DELETE") else None))
        welcome = join_world(session, keys, zid, deadline, log)
        if isinstance(welcome, int):
            return welcome
        slot, lease = welcome.slot, welcome.lease
        brain = Brain(welcome.params)
        prefix[0] = f"robot slot {slot} (pid {os.getpid()})"
        log("joined" + (" as the leader" if brain.is_leader else ""))
        # Command route first, then the scan subscription: the world starts a run once every
        # scan publisher matches a subscriber, and by then our first command must not be lost
        # to a publisher that has not yet learnt of the world's subscription.
        publisher = session.declare_publisher(keys.cmd(slot))
        held.append(publisher)
        matched_by = time.monotonic() + 5.0
        while not publisher.matching_status.matching and time.monotonic() < matched_by and not stop.is_set():
            time.sleep(0.01)
        responder = Responder(brain, publisher, slot, lease, welcome.params.dim, DropCounter(prefix[0]))
        clock = welcome.params.free_clock
        if clock is None:
            # On the world's clock the answer is computed on Zenoh's receiving thread: no hand-off
            # to another thread, so no wake-up latency between a scan and its command.
            held.append(session.declare_subscriber(keys.scan(slot), on_network_thread(responder.on_sample)))
            while not stop.wait(0.5):   # wakes now and then so signals are handled promptly
                pass
        else:
            latest = LatestScan()
            held.append(session.declare_subscriber(keys.scan(slot),
                                                   lambda s: latest.put(s.payload.to_bytes())))
            answer_on_own_clock(responder, latest, stop, clock)
        log("the run is over")
        return EXIT_OK
    except KeyboardInterrupt:
        log("interrupted")
        return EXIT_OK
    finally:
        # Undeclare before closing, newest first: a subscriber with a callback lives on in the
        # background until undeclared, and its callback must not run into a closed session.
        for entity in reversed(held):
            try:
                entity.undeclare()
            except Exception:   # already gone with a broken session: nothing left to undo
                pass
        held.clear()
        session.close()
