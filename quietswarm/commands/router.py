"""`swarm router`: a Zenoh router for a robot host, and nothing of ours.

The host's robots connect to it (`swarm robot --connect tcp/127.0.0.1:7447`) and it connects
to the world, so the world holds one connection per host instead of one per robot. Routing is
Zenoh's own: no key, message or state of quietswarm passes through code of ours here. It
runs until SIGINT or SIGTERM; while the world is away (not up yet, restarted, its link cut) it
keeps trying to reach it, as Zenoh's routers do.

On the locked bus (`--secure DIR`, DIR/router.json5) it first asks the world for the run's table
of users, then enforces the world's own access-control list for the robots behind it
(quietswarm/security/host_router.py): the lock holds wherever a robot first touches the bus.
Start it after its world; a new run wants the router started again.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from pathlib import Path

from swarm_contract.errors import BadInput
from swarm_contract.keys import DEFAULT_PREFIX, Keys
from swarm_runtime.zenoh_session import ZenohArgs, add_zenoh_args, close_session, open_session, zenoh_args_from

DEFAULT_LISTEN = "tcp/0.0.0.0:7447"


def add(sub) -> None:
    router = sub.add_parser("router", help="a Zenoh router for a robot host: its robots connect "
                                           "to it, it connects to the world")
    add_zenoh_args(router, default_mode="router")
    s = router.add_argument_group("the locked bus (docs/security.md)")
    s.add_argument("--secure", metavar="DIR", type=Path,
                   help="enforce the world's access control for this host's robots: DIR/router.json5 "
                        "(swarm secure init) to fetch the run's users from the world")
    s.add_argument("--prefix", default=DEFAULT_PREFIX, help="key prefix of the run (with --secure)")
    s.add_argument("--wait", type=float, default=60.0, metavar="S",
                   help="with --secure: how long to wait for the world's table (default 60 s)")
    router.set_defaults(run=cmd_router)


def describe(args: ZenohArgs) -> str:
    """The one line a router says at start: where it listens, what it connects to."""
    listen = ", ".join(args.listen) or "its config file's endpoints"
    connect = ", ".join(args.connect) or "nothing (others connect to it)"
    return f"router: listening on {listen}; connecting to {connect}"


def cmd_router(ns) -> int:
    zargs = zenoh_args_from(ns)
    if zargs.mode != "router":
        raise BadInput(f"--mode {zargs.mode}: a router's session is in router mode")
    if not zargs.listen and not zargs.config_file:
        zargs = ZenohArgs(zargs.mode, zargs.connect, (DEFAULT_LISTEN,), zargs.config_file)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    if ns.secure is not None:
        from quietswarm.security.host_router import locked_router
        if zargs.config_file:
            raise BadInput("--secure DIR and --config: DIR/router.json5 is the configuration")
        if not zargs.connect:
            raise BadInput("--secure: give the world's endpoint (--connect tls/WORLD:PORT)")
        say = lambda line: print(line, file=sys.stderr, flush=True)
        session = locked_router(zargs, ns.secure, Keys(ns.prefix), time.monotonic() + ns.wait, say)
    else:
        session = open_session(zargs)
    print(describe(zargs) + ("; the locked bus" if ns.secure is not None else ""), file=sys.stderr, flush=True)
    try:
        while not stop.wait(1.0):      # wakes now and then: a signal is handled promptly
            pass
    finally:
        close_session(session, timeout_s=2.0)
    return 0
