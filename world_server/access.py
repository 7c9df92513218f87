"""The locked bus's access-control list for the world's router: deny by default, then exactly
what each class of client may do (docs/security.md has the table). Pure: keys and counts in,
Zenoh's `access_control` configuration out.

Rules name exact keys: under deny by default Zenoh refuses a wildcard subscription outright, and
it filters each message by its own key. Both flows matter: a client's own declarations and puts
come in (ingress); what reaches it goes out (egress). A client's publisher or querier goes silent
unless the world's own declarations may reach it, so each class is also let see the world's
command subscription (declared on a wildcard), its join queryable and, where it may listen, the
world's token and stop.
"""

from __future__ import annotations

from swarm_contract.keys import Keys
from swarm_contract.secure_dir import NEWCOMER_USER, OBSERVER_USER, ROUTER_USER, WORLD_NAME

EVERY_MESSAGE = ["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
                 "liveliness_token", "liveliness_query", "declare_liveliness_subscriber"]


def _rule(rule_id: str, flow: str, messages: list[str], keys: list[str]) -> dict:
    return {"id": rule_id, "messages": messages, "flows": [flow], "permission": "allow",
            "key_exprs": keys}


def tenancy_rules(keys: Keys, slot: int, tenancy: int) -> list[dict]:
    """One tenancy of one slot: its own scan, command and token, nothing else."""
    user = keys.tenancy_user(slot, tenancy)
    scan, cmd = keys.scan(slot, tenancy), keys.cmd(slot, tenancy)
    return [
        _rule(f"{user}/listen", "ingress", ["declare_subscriber"], [scan]),
        _rule(f"{user}/command", "ingress", ["put"], [cmd]),
        _rule(f"{user}/token", "ingress", ["liveliness_token"], [keys.robot_alive(user)]),
        _rule(f"{user}/scans", "egress", ["put"], [scan]),
        # the world's command subscription (a wildcard) reaching the robot's publisher
        _rule(f"{user}/route", "egress", ["declare_subscriber"], [cmd, keys.cmd_all_tenancies]),
    ]


def host_rules(keys: Keys, user: str) -> list[dict]:
    """A robot host's own newcomer (`swarm secure init --hosts`): it asks at its own join key
    only, so the world knows by the key which host's credential asked."""
    key = keys.join_as(user)
    return [_rule(f"{user}/in", "ingress", ["query"], [key]),
            _rule(f"{user}/out", "egress", ["declare_queryable", "reply"], [key])]


def access_control(keys: Keys, n_slots: int, tenancies: int, trusted: dict | None = None,
                   host_users: tuple[str, ...] = ()) -> dict:
    """Zenoh's `access_control` for a run of `n_slots`, each given out at most `tenancies` times.

    `trusted`: the one subject let through on every key of the run, both ways: the robot hosts'
    routers at the world (they carry their robots' traffic and enforce this same list for
    them), the world at a robot host's router (`world_subject`, `routers_subject`). `host_users`:
    the robot hosts' own newcomers (--hosts), each on its own join key."""
    rules = [
        # Anyone known may ask to join and hear the world's answer; only the world answers.
        _rule("join/in", "ingress", ["query"], [keys.join]),
        _rule("join/out", "egress", ["declare_queryable", "reply"], [keys.join]),
        # A robot in its slot watches the world: its token and its stop.
        _rule("world/in", "ingress", ["declare_liveliness_subscriber", "declare_subscriber"],
              [keys.world_alive, keys.stop]),
        _rule("world/out", "egress", ["liveliness_token", "put"], [keys.world_alive, keys.stop]),
        # An observer reads the run's public state and nothing else.
        _rule("state/in", "ingress", ["declare_subscriber"], [keys.state]),
        _rule("state/out", "egress", ["put"], [keys.state]),
    ]
    subjects = [{"id": NEWCOMER_USER, "usernames": [NEWCOMER_USER]},
                {"id": OBSERVER_USER, "usernames": [OBSERVER_USER]}]
    policies = []
    tenants = []
    for slot in range(n_slots):
        for tenancy in range(tenancies):
            user = keys.tenancy_user(slot, tenancy)
            own = tenancy_rules(keys, slot, tenancy)
            rules += own
            subjects.append({"id": user, "usernames": [user]})
            policies.append({"rules": [r["id"] for r in own], "subjects": [user]})
            tenants.append(user)
    for user in host_users:
        own = host_rules(keys, user)
        rules += own
        subjects.append({"id": user, "usernames": [user]})
        policies.append({"rules": [r["id"] for r in own], "subjects": [user]})
    policies += [{"rules": ["join/in", "join/out"], "subjects": [NEWCOMER_USER, *tenants]},
                 {"rules": ["world/in", "world/out"], "subjects": tenants},
                 {"rules": ["state/in", "state/out"], "subjects": [OBSERVER_USER]}]
    if trusted is not None:
        rules.append(_rule("trusted/in", "ingress", EVERY_MESSAGE, [f"{keys.prefix}/**"]))
        rules.append(_rule("trusted/out", "egress", EVERY_MESSAGE, [f"{keys.prefix}/**"]))
        subjects.append(trusted)
        policies.append({"rules": ["trusted/in", "trusted/out"], "subjects": [trusted["id"]]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}


def routers_subject() -> dict:
    """At the world: the robot hosts' routers, by the router credential."""
    return {"id": "routers", "usernames": [ROUTER_USER]}


def world_subject() -> dict:
    """At a robot host's router: its link to the world, by the world's certificate (TLS
    checks it against the CA; no client of the router presents a certificate at all)."""
    return {"id": "world", "cert_common_names": [WORLD_NAME]}
