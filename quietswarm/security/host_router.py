"""A robot host's router on the locked bus (`swarm router --secure DIR`): it asks the world for
the run's table of users (with the router credential of DIR/router.json5, over TLS; nobody else
may ask), then opens its own router with the same access-control list for the robots behind it,
and its link to the world let through (world_server/access.py `world_subject`). So the lock holds
wherever a robot first touches the bus.

The table is the run's: a router must be started (or restarted) after its world.
"""

from __future__ import annotations

import dataclasses
import shutil
import time
from pathlib import Path

from swarm_contract import secure_dir as sd
from swarm_contract.errors import BadInput
from swarm_contract.keys import Keys
from swarm_contract.wire import BusTable, Credential, WireError, decode_bus_table
from swarm_runtime.zenoh_session import SessionRefused, ZenohArgs, close_session, open_session
from world_server.access import world_subject
from world_server.bus_limits import router_limits
from world_server.locked_bus import UserTable


def fetch_table(zenoh: ZenohArgs, keys: Keys, deadline: float, log) -> BusTable:
    """The run's table, asked of the world until the deadline (the world may not be up yet)."""
    said = False
    while True:
        try:
            session = open_session(dataclasses.replace(zenoh, mode="client", listen=()))
        except SessionRefused:
            raise
        except ConnectionError as exc:
            session, why = None, str(exc)
        if session is not None:
            try:
                for reply in session.get(keys.bus_table, timeout=5.0):
                    if reply.ok is not None:
                        return decode_bus_table(reply.ok.payload.to_bytes())
                why = f"no world answered on {keys.bus_table}"
            except WireError as exc:
                raise BadInput(f"{keys.bus_table}: the world's table is malformed ({exc})") from None
            finally:
                close_session(session, 2.0)
        if time.monotonic() > deadline:
            raise ConnectionError(f"{why}; giving up")
        if not said:
            log(f"router: waiting for the world's table of users ({why})")
            said = True
        time.sleep(1.0)


def locked_router(zenoh: ZenohArgs, material: Path, keys: Keys, deadline: float, log):
    """The router's session on the locked bus: the world's table fetched, the same list set up.
    `zenoh`: the router's own flags (--listen for its robots, --connect to the world)."""
    config = sd.material_file(material, sd.ROUTER_CONFIG)
    router = dataclasses.replace(zenoh, config_file=str(config), credential=sd.credential_of(config))
    table = fetch_table(router, keys, deadline, log)
    # with --hosts, each robot host's own newcomer in place of the shared one, as at the world
    newcomers = table.host_newcomers or (Credential(sd.NEWCOMER_USER, table.newcomer_password),)
    fixed = (*newcomers, Credential(sd.OBSERVER_USER, table.observer_password))
    host_users = tuple(c.user for c in table.host_newcomers)
    users = UserTable(keys, table.slots, table.tenancies, table.secret, fixed, host_users)
    password_file = users.write()
    try:
        return open_session(dataclasses.replace(
            router, settings=router.settings + users.settings(password_file, world_subject())
            + router_limits(keys, zenoh.listen, tuple(keys.join_as(u) for u in host_users))))
    finally:
        shutil.rmtree(password_file.parent, ignore_errors=True)     # read by now: no copy stays
