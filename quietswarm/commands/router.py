"""`swarm router`: a Zenoh router for a robot host, and nothing of ours.

The host's robots connect to it (`swarm robot --connect tcp/127.0.0.1:7447`) and it connects
to the world, so the world holds one connection per host instead of one per robot. Routing is
Zenoh's own: no key, message or state of quietswarm passes through code of ours here. It
runs until SIGINT or SIGTERM; while the world is away (not up yet, restarted, its link cut) it
keeps trying to reach it, as Zenoh's routers do.
"""

from __future__ import annotations

import signal
import sys
import threading

from swarm_contract.zenoh_config import ZenohArgs, add_zenoh_args, close_session, open_session, zenoh_args_from

DEFAULT_LISTEN = "tcp/0.0.0.0:7447"


def add(sub) -> None:
    router = sub.add_parser("router", help="a Zenoh router for a robot host: its robots connect "
                                           "to it, it connects to the world")
    add_zenoh_args(router, default_mode="router")
    router.set_defaults(run=cmd_router)


def describe(args: ZenohArgs) -> str:
    """The one line a router says at start: where it listens, what it connects to."""
    listen = ", ".join(args.listen) or "its config file's endpoints"
    connect = ", ".join(args.connect) or "nothing (others connect to it)"
    return f"router: listening on {listen}; connecting to {connect}"


def cmd_router(ns) -> int:
    zargs = zenoh_args_from(ns)
    if zargs.mode != "router":
        raise ValueError(f"--mode {zargs.mode}: a router's session is in router mode")
    if not zargs.listen and not zargs.config_file:
        zargs = ZenohArgs(zargs.mode, zargs.connect, (DEFAULT_LISTEN,), zargs.config_file)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    session = open_session(zargs)
    print(describe(zargs), file=sys.stderr, flush=True)
    try:
        while not stop.wait(1.0):      # wakes now and then: a signal is handled promptly
            pass
    finally:
        close_session(session, timeout_s=2.0)
    return 0
