"""Zenoh connection flags, as in Zenoh's own examples, turned into a ``zenoh.Config`` in one place.

``--mode``, ``--connect``, ``--listen`` and ``--config FILE.json5``; flags given on the command
line win over the file. Multicast scouting is off unless the config file turns it on: the world
is a router that robots connect to, a star, not a peer mesh (that is what scales to hundreds of
robot processes on one host, and what crosses machines and containers predictably).
"""

from __future__ import annotations

import argparse
import json
import socket
import threading
import time
from dataclasses import dataclass

import zenoh

from swarm_contract.errors import BadInput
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
            raise BadInput(f"--config {args.config_file}: not a usable Zenoh config ({exc})") from None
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


# A session that failed after this long was not refused: a refusal (a wrong credential, an
# untrusted certificate) comes in milliseconds, and Zenoh gives up on a handshake after its
# open_timeout (10 s).
UNANSWERED_S = 5.0


class NoHandshake(ConnectionError):
    """Something listens at the endpoint, yet no handshake answered in time: the world is busy,
    or its TLS listener is stalled by connections that say nothing. Trying again may help."""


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
    said no (Zenoh's own error is the same in both cases, and names no reason); NoHandshake
    where the port is open but the handshake went unanswered (a refusal comes at once)."""
    started = time.monotonic()
    try:
        return zenoh.open(make_config(args))
    except zenoh.ZError as exc:
        where = ", ".join(args.listen or args.connect) or "default endpoints"
        user = f" as user {args.credential.user!r}" if args.credential else ""
        if args.mode == "client" and args.connect and all(reachable(e) for e in args.connect):
            # Up now, but maybe not when our attempt failed (a world that began to listen in
            # between): only a second refusal, with the port known open, is an answer.
            if time.monotonic() - started < UNANSWERED_S:
                started = time.monotonic()
                try:
                    return zenoh.open(make_config(args))
                except zenoh.ZError:
                    pass
            if time.monotonic() - started >= UNANSWERED_S:
                raise NoHandshake(f"{where} accepts connections but did not answer the handshake{user} "
                                  f"within {time.monotonic() - started:.0f} s (a world too busy, or "
                                  "flooded with connections)") from None
            raise SessionRefused(f"{where} refused a session{user}: a router already full (its "
                                 "transport/unicast/max_sessions), a wrong or old credential, a "
                                 "TLS certificate this side's CA does not trust, or tcp/ to a tls/ listener") from None
        raise ConnectionError(f"cannot open a Zenoh {args.mode} session{user} on {where}: {exc}") from None
