"""Zenoh connection flags, as in Zenoh's own examples, turned into a ``zenoh.Config`` in one place.

``--mode``, ``--connect``, ``--listen`` and ``--config FILE.json5``; flags given on the command
line win over the file. Multicast scouting is off unless the config file turns it on: the world
is a router that robots connect to, a star, not a peer mesh (that is what scales to hundreds of
robot processes on one host, and what crosses machines and containers predictably).
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import socket
import threading
from dataclasses import dataclass

import zenoh

from swarm_contract.wire import Credential

# What the default config changes from Zenoh's own defaults (a config file replaces all of it).
STAR_DEFAULTS = {
    # A star: the world is a router that robots connect to, no multicast discovery.
    "scouting/multicast/enabled": "false",
    # Shared memory is never used here (every message is a few hundred bytes), yet with it on
    # an idle Zenoh 1.10 client wakes ~30 times a second (strace: 152 wake-ups in 5 s, 11
    # with it off) and 100 idle clients take 0.10 core instead of 0.02 (docs/performance.md).
    "transport/shared_memory/enabled": "false",
}


@dataclass(frozen=True)
class ZenohArgs:
    mode: str
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    config_file: str | None = None
    credential: Credential | None = None        # usrpwd: who this session authenticates as
    # (json5 key, JSON value) pairs inserted last: what the world's router adds on the locked bus
    settings: tuple[tuple[str, str], ...] = ()


def add_zenoh_args(parser: argparse.ArgumentParser, default_mode: str) -> None:
    group = parser.add_argument_group("zenoh")
    group.add_argument("--mode", "-m", choices=("router", "peer", "client"), default=default_mode,
                       help=f"the Zenoh session mode (default: {default_mode})")
    group.add_argument("--connect", "-e", action="append", default=[], metavar="ENDPOINT",
                       help="endpoint to connect to, e.g. tcp/192.168.1.5:7447 (repeatable)")
    group.add_argument("--listen", "-l", action="append", default=[], metavar="ENDPOINT",
                       help="endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable)")
    group.add_argument("--config", "-c", dest="zenoh_config", metavar="FILE.json5",
                       help="a Zenoh configuration file (access control, TLS, ...)")


def zenoh_args_from(ns: argparse.Namespace) -> ZenohArgs:
    return ZenohArgs(ns.mode, tuple(ns.connect), tuple(ns.listen), ns.zenoh_config)


def make_config(args: ZenohArgs) -> zenoh.Config:
    if args.config_file:
        try:
            config = zenoh.Config.from_file(args.config_file)
        except Exception as exc:   # zenoh raises its own ZError with a long message
            raise ValueError(f"--config {args.config_file}: not a usable Zenoh config ({exc})") from None
    else:
        config = zenoh.Config()
        for key, value in STAR_DEFAULTS.items():
            config.insert_json5(key, value)
    config.insert_json5("mode", json.dumps(args.mode))
    if args.connect:
        config.insert_json5("connect/endpoints", json.dumps(list(args.connect)))
    if args.listen:
        config.insert_json5("listen/endpoints", json.dumps(list(args.listen)))
    if args.credential is not None:
        config.insert_json5("transport/auth/usrpwd/user", json.dumps(args.credential.user))
        config.insert_json5("transport/auth/usrpwd/password", json.dumps(args.credential.password))
    for key, value in args.settings:
        config.insert_json5(key, value)
    return config


# Zenoh's runtimes (app, rx, tx, net, acc) all handed over to one worker thread (RON syntax of
# zenoh-runtime's ZENOH_RUNTIME variable). See use_one_runtime_thread.
ONE_RUNTIME_THREAD = ("(app: (worker_threads: 1), rx: (handover: app), tx: (handover: app), "
                      "net: (handover: app), acc: (handover: app))")


def use_one_runtime_thread() -> None:
    """Run this process's Zenoh on one worker thread, unless ZENOH_RUNTIME says otherwise.

    For a robot: one session, one scan in and one command out a period. With the default
    runtimes a scan crosses several threads (rx, then the tx task, plus idle workers that
    wake to steal work); on one thread it does not. Measured on 2 cores with 250 robots at
    100 ms: 70-76 % of commands in their period instead of 29-40 % (docs/performance.md).
    Must run before the first session opens: Zenoh reads the variable once, then.
    """
    os.environ.setdefault("ZENOH_RUNTIME", ONE_RUNTIME_THREAD)


def on_network_thread(callback):
    """A handler (subscriber, queryable) that runs ``callback`` on Zenoh's receiving thread.

    By default zenoh-python hands every sample to a Python thread of its own (``indirect``),
    one thread wake-up per message; run directly, a robot's answer saves that hop, and
    messages from one peer are handled in the order they came. Only for
    short callbacks in processes that have nothing else for that thread to do: while the
    callback holds the GIL, that Zenoh thread receives nothing else.
    """
    def run(sample):
        if threading.get_ident() not in _threads_with_state:
            _keep_thread_state()
        callback(sample)
    return zenoh.handlers.Callback(run, indirect=False)


# Idents of Zenoh threads whose state is kept. A thread that reuses the ident of one that ended
# only misses the saving (CPython then makes it a state per call, as before).
_threads_with_state: set[int] = set()


def _keep_thread_state() -> None:
    """Keep the calling Zenoh thread's Python thread state for good.

    Zenoh's threads are not Python's: each time one calls back into Python, CPython makes it
    a thread state and frees it afterwards, 16 KB of frame stack mapped and unmapped per
    message (strace: an mmap and a munmap per scan). One PyGILState_Ensure never released
    keeps the state, so later calls reuse it: 101-106 instead of 121-134 µs of CPU per echoed
    message in a one-client test. Safe because no callback runs once the session is closed
    (the world and the robots undeclare every entity, then close their session), and a robot
    process ends with os._exit (robot_agent.main.exit_process): Python never finalizes while
    a session whose close timed out might still call back. A Zenoh thread that ends leaves
    its state behind (a few KB); Zenoh's threads live as long as the process.
    """
    ctypes.pythonapi.PyGILState_Ensure()
    _threads_with_state.add(threading.get_ident())


def undeclare_all(entities) -> None:
    """Undeclare Zenoh entities, newest first, before their session closes: a subscriber or
    queryable with a callback lives on in the background until undeclared, and its callback
    must not run into a closed session."""
    for entity in reversed(list(entities)):
        try:
            entity.undeclare()
        except Exception:   # already gone with a broken session: nothing left to undo
            pass


def close_session(session: zenoh.Session, timeout_s: float) -> bool:
    """Close a session, waiting at most ``timeout_s``: a session whose link broke can block in
    close(). Returns whether it closed in time."""
    closer = threading.Thread(target=session.close, daemon=True)
    closer.start()
    closer.join(timeout=timeout_s)
    return not closer.is_alive()


class SessionRefused(ConnectionError):
    """Something listens at the endpoint, yet the session was refused: a wrong or old
    credential, or a TLS certificate this side does not trust. Trying again will not help."""


def reachable(endpoint: str, timeout_s: float = 1.0) -> bool:
    """Whether something accepts TCP connections at a tcp/ or tls/ endpoint."""
    protocol, _, address = endpoint.partition("/")
    host, _, port = address.split("#")[0].rpartition(":")
    if protocol not in ("tcp", "tls") or not port.isdigit():
        return False
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
        return True
    except OSError:
        return False


def open_session(args: ZenohArgs) -> zenoh.Session:
    """A session, or ConnectionError in one line; SessionRefused where the other side is up and
    said no (Zenoh's own error is the same in both cases, and names no reason)."""
    try:
        return zenoh.open(make_config(args))
    except zenoh.ZError as exc:
        where = ", ".join(args.listen or args.connect) or "default endpoints"
        user = f" as user {args.credential.user!r}" if args.credential else ""
        if args.mode == "client" and args.connect and all(reachable(e) for e in args.connect):
            # Up now, but maybe not when our attempt failed (a world that began to listen in
            # between): only a second refusal, with the port known open, is an answer.
            try:
                return zenoh.open(make_config(args))
            except zenoh.ZError:
                pass
            raise SessionRefused(f"{where} refused a session{user}: a router already full (its "
                                 "transport/unicast/max_sessions), a wrong or old credential, a "
                                 "TLS certificate this side's CA does not trust, or tcp/ to a tls/ listener") from None
        raise ConnectionError(f"cannot open a Zenoh {args.mode} session{user} on {where}: {exc}") from None
