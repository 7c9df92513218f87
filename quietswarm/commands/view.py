"""`swarm view --connect ENDPOINT`: a running world, live, in the browser.

It reads the world's public state only (`{prefix}/state`, the one key an observer may read on
a locked bus) and serves the page on --bind:--port (loopback by default; --bind 0.0.0.0 to
open it to other machines)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from swarm_contract.errors import BadInput
from swarm_contract.keys import DEFAULT_PREFIX, Keys
from swarm_contract.secure_dir import OBSERVER_CONFIG, credential_of, material_file
from swarm_runtime.zenoh_session import ZenohArgs, add_zenoh_args, zenoh_args_from

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"     # swarm world's default
DEFAULT_PORT = 8470
DEFAULT_FOXGLOVE_PORT = 8765      # Foxglove's own default


def add(sub) -> None:
    p = sub.add_parser("view", help="watch a running world live in the browser (reads its public state only)")
    add_zenoh_args(p, default_mode="client")
    p.add_argument("--prefix", default=DEFAULT_PREFIX, help="key prefix of the run")
    p.add_argument("--bind", default="127.0.0.1", metavar="ADDRESS",
                   help="address the page is served on (default 127.0.0.1; 0.0.0.0: every interface)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT,
                   help=f"port the page is served on (default {DEFAULT_PORT}; 0: any free port)")
    p.add_argument("--foxglove", nargs="?", const=DEFAULT_FOXGLOVE_PORT, type=int, metavar="PORT",
                   help=f"also serve Foxglove's WebSocket protocol on --bind:PORT (default {DEFAULT_FOXGLOVE_PORT}): "
                        "the run live in Foxglove, the MCAP export's channels")
    p.add_argument("--secure", metavar="DIR", type=Path,
                   help="the locked bus: DIR/observer.json5 (from `swarm secure init`) is the view's "
                        "whole Zenoh configuration, the observer credential, which reads the state only")
    p.set_defaults(run=cmd_view)


def cmd_view(args) -> int:
    from quietswarm.web.live import say_stderr, serve
    zargs = observer_zargs(args)
    for flag, value in (("--port", args.port), ("--foxglove", args.foxglove)):
        if value is not None and not 0 <= value <= 65535:
            raise BadInput(f"{flag} {value}: must be in 0..65535")
    return serve(zargs, Keys(args.prefix), args.bind, args.port, say=say_stderr, foxglove_port=args.foxglove)


def observer_zargs(args) -> ZenohArgs:
    """The session of a read-only observer: --secure DIR's observer credential, or the flags
    (default: swarm world's endpoint). `swarm ros2` reads the state the same way."""
    zargs = zenoh_args_from(args)
    if args.secure is not None:
        if zargs.config_file:
            raise BadInput("--secure DIR and --config: DIR/observer.json5 is the configuration")
        config = material_file(args.secure, OBSERVER_CONFIG)
        return dataclasses.replace(zargs, config_file=str(config), credential=credential_of(config))
    if not zargs.connect and not zargs.config_file:
        return ZenohArgs(zargs.mode, (DEFAULT_ENDPOINT,), zargs.listen, zargs.config_file)
    return zargs
