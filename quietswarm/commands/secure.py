"""`swarm secure init DIR`: the locked bus's material (docs/security.md)."""

from __future__ import annotations

from pathlib import Path

from quietswarm.security.material import DEFAULT_DAYS, DEFAULT_HOSTS, DEFAULT_PORT
from swarm_contract.errors import BadInput


def add(sub) -> None:
    secure = sub.add_parser("secure", help="material for the locked bus (TLS, credentials)")
    actions = secure.add_subparsers(dest="action", required=True)
    init = actions.add_parser("init", help="write a CA, the world's certificate, the newcomer and "
                                           "observer credentials and the robots' configuration")
    init.add_argument("folder", type=Path, metavar="DIR")
    init.add_argument("--host", action="append", default=[], metavar="NAME_OR_IP",
                      help="a name or address the world listens on (repeatable; default: "
                           f"{', '.join(DEFAULT_HOSTS)}); the first is the robots' default endpoint")
    init.add_argument("--port", type=int, default=DEFAULT_PORT, help="the robots' default port")
    init.add_argument("--days", type=int, default=DEFAULT_DAYS, help="how long the material is valid")
    init.add_argument("--renew", action="store_true",
                      help="keep DIR's CA; issue a new world certificate and new credentials")
    init.add_argument("--hosts", metavar="H:SLOTS,...",
                      help="each robot host its own newcomer credential (DIR/hosts/H/robot.json5), "
                           "allowed at most SLOTS slots at once; with --renew, renew only these hosts' "
                           "credentials (H alone keeps its quota)")
    init.set_defaults(run=cmd_init)


def cmd_init(args) -> int:
    from quietswarm.security.material import parse_robot_hosts, write_material
    if args.days < 1:
        raise BadInput(f"--days {args.days}: the material must be valid for a day at least")
    hosts = args.host or list(DEFAULT_HOSTS)
    robot_hosts = None if args.hosts is None else parse_robot_hosts(args.hosts, args.renew)
    for path in write_material(args.folder, hosts, args.days, args.port, args.renew, robot_hosts):
        print(path)
    robots = (f"swarm robot --secure {args.folder}/hosts/H (robot host H needs only "
              f"{args.folder}/hosts/H/robot.json5)" if robot_hosts or (args.folder / "hosts.json").exists() else
              f"swarm robot --secure {args.folder} (each robot host needs only {args.folder}/robot.json5)")
    print(f"robots: {robots}; the world: swarm world SCENARIO --secure {args.folder} "
          f"--listen tls/{hosts[0]}:{args.port}")
    return 0
