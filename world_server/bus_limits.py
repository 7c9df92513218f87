"""What a locked bus's router accepts before anything is decoded: how large a message may be, how
long a TLS and a Zenoh handshake may wait, how many may wait at once. Pure: keys and endpoints
in, Zenoh configuration out (docs/security.md has the measurements behind each figure).

Zenoh 1.10's TLS listener sleeps 100 ms after every handshake that fails (zenoh-link-tls,
TLS_ACCEPT_THROTTLE_TIME, fixed at build time), and an idle connection that times out fails. So
the handshake may wait long: a connection that never says hello then costs nothing until it
ends, where its default of 10 s turned 200 idle sockets into a stalled listener.
"""

from __future__ import annotations

import json

from swarm_contract.keys import Keys
from swarm_contract.wire_fields import MAX_MESSAGE_BYTES

# A TLS handshake may wait this long for its client (Zenoh's default: 10 s).
TLS_HANDSHAKE_TIMEOUT_MS = 120_000
# Sessions past TLS but not yet open, at once, and how long each may take (defaults: 100, 10 s):
# 200 connections that finish TLS and say nothing more filled the 100 and every newcomer was
# refused; with room for 2,000 all 10 of 10 opened in 0.01 s.
ACCEPT_PENDING = 2000
ACCEPT_TIMEOUT_MS = 10_000
# Largest message a router reassembles (Zenoh's default: 1 GiB): the wire's own limit and room
# for Zenoh's framing; a join is ~100 B, so a query on the join key above 4 KiB goes no further.
MAX_MESSAGE_SIZE = MAX_MESSAGE_BYTES + 64 * 1024
JOIN_SIZE_LIMIT = 4096


def tls_endpoint(endpoint: str) -> str:
    """A listen endpoint with the TLS handshake's timeout (a tls/ endpoint only)."""
    if not endpoint.startswith("tls/"):
        return endpoint
    option = f"tls_handshake_timeout_ms={TLS_HANDSHAKE_TIMEOUT_MS}"
    return f"{endpoint};{option}" if "#" in endpoint else f"{endpoint}#{option}"


def router_limits(keys: Keys, listen: tuple[str, ...],
                  join_keys: tuple[str, ...] = ()) -> tuple[tuple[str, str], ...]:
    """The limits as Zenoh configuration (json5 key, JSON value) for a router listening on `listen`;
    `join_keys`: the robot hosts' own join keys (--hosts), limited as the shared one is."""
    join_filter = {"id": "join-size", "flows": ["ingress"], "messages": ["query", "put"],
                   "key_exprs": [keys.join, *join_keys], "size_limit": JOIN_SIZE_LIMIT}
    settings = [("transport/unicast/accept_pending", str(ACCEPT_PENDING)),
                ("transport/unicast/accept_timeout", str(ACCEPT_TIMEOUT_MS)),
                ("transport/link/rx/max_message_size", str(MAX_MESSAGE_SIZE)),
                ("low_pass_filter", json.dumps([join_filter]))]
    if listen:
        settings.append(("listen/endpoints", json.dumps([tls_endpoint(e) for e in listen])))
    return tuple(settings)
