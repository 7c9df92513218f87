"""The world's side of the locked bus for one run (`--secure DIR`): its material checked, one
credential per tenancy of each slot, the router's password file, and the router's TLS and access
control (world_server/access.py).

Credentials are made as the world starts, from a random secret held in memory only; the router
reads them from a file private to the world (a 0700 folder, a 0600 file) as its session opens,
and the file is removed at once (`router_open`): not even a world killed outright leaves it.
A robot host's router (`swarm router --secure`) asks the world for the run's table (the secret,
by the router credential, over TLS) and enforces the same list for the robots behind it. Each slot
may be given out `tenancies` times in a
run: each time under a user of its own, allowed on that tenancy's keys only, so a slot's old
credential reaches nothing of
the slot's next tenant.
"""

from __future__ import annotations

import base64
import datetime
import hashlib
import hmac
import ipaddress
import json
import os
import secrets
import shutil
import tempfile
import threading
from pathlib import Path

from swarm_contract import secure_dir as sd
from swarm_contract.keys import Keys
from swarm_contract.wire import BusTable, Credential
from world_server.access import access_control, routers_subject
from world_server.bus_limits import router_limits

DEFAULT_TENANCIES = 4
WILDCARD_HOSTS = {"0.0.0.0", "::", "[::]"}


def endpoint_host(endpoint: str) -> tuple[str, str]:
    """(protocol, host) of a Zenoh endpoint such as tls/127.0.0.1:7447 or tls/[::1]:7447."""
    protocol, _, address = endpoint.partition("/")
    address = address.split("#")[0].split("?")[0]
    host = address.rsplit(":", 1)[0] if ":" in address else address
    return protocol, host.strip("[]") if host.startswith("[") else host


def _names_of(cert) -> list[str]:
    from cryptography import x509
    try:
        alt = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    except x509.ExtensionNotFound:
        return []
    return [str(n.value) for n in alt]


def check_material(folder: Path, listen: tuple[str, ...]) -> tuple[Path, Path]:
    """The world's certificate and key, once the folder holds what a world needs: readable, in
    date, signed by the folder's CA, valid for every host the world listens on."""
    from cryptography import x509
    paths = {name: sd.material_file(folder, name)
             for name in (sd.CA, sd.WORLD_CERT, sd.WORLD_KEY, sd.ROBOT_CONFIG, sd.OBSERVER_CONFIG)}
    certs = {}
    for name in (sd.CA, sd.WORLD_CERT):
        try:
            certs[name] = x509.load_pem_x509_certificate(paths[name].read_bytes())
        except ValueError:
            raise sd.SecureError(f"{paths[name]}: not a PEM certificate") from None
    now = datetime.datetime.now(datetime.UTC)
    for name, cert in certs.items():
        if not cert.not_valid_before_utc <= now <= cert.not_valid_after_utc:
            raise sd.SecureError(f"{paths[name]}: valid from {cert.not_valid_before_utc:%Y-%m-%d} to "
                                 f"{cert.not_valid_after_utc:%Y-%m-%d}, not now (renew: swarm secure init "
                                 f"{folder} --renew)")
    try:
        certs[sd.WORLD_CERT].verify_directly_issued_by(certs[sd.CA])
    except (ValueError, TypeError, Exception) as exc:
        raise sd.SecureError(f"{paths[sd.WORLD_CERT]}: not signed by {paths[sd.CA]} (a foreign CA: "
                             f"{type(exc).__name__})") from None
    ca_b64 = base64.b64encode(paths[sd.CA].read_bytes()).decode()
    robot_ca = sd.client_config(paths[sd.ROBOT_CONFIG])["transport"]["link"]["tls"]["root_ca_certificate_base64"]
    if robot_ca != ca_b64:
        raise sd.SecureError(f"{paths[sd.ROBOT_CONFIG]}: its robots would trust another CA than {paths[sd.CA]}")
    names = _names_of(certs[sd.WORLD_CERT])
    for endpoint in listen:
        protocol, host = endpoint_host(endpoint)
        if protocol != "tls":
            raise sd.SecureError(f"--listen {endpoint}: the locked bus listens on tls/HOST:PORT only")
        if host not in WILDCARD_HOSTS and not _covers(names, host):
            raise sd.SecureError(f"--listen {endpoint}: {paths[sd.WORLD_CERT]} is valid for {', '.join(names)}, "
                                 f"not {host} (make the material with --host {host})")
    return paths[sd.WORLD_CERT], paths[sd.WORLD_KEY]


def _covers(names: list[str], host: str) -> bool:
    try:
        return ipaddress.ip_address(host) in {ipaddress.ip_address(n) for n in names if _is_ip(n)}
    except ValueError:
        return host.lower() in {n.lower() for n in names if not _is_ip(n)}


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
        return True
    except ValueError:
        return False


class TenancyPool:
    """The next tenancy of each slot: 0, 1, ... up to `per_slot` - 1, then none. A tenancy is
    offered (`offer`) to every reservation of the slot until one of them declares its token
    (`count`): a reservation that lapses costs nothing, so a flood of joins cannot use a slot up."""

    def __init__(self, n_slots: int, per_slot: int):
        self.per_slot = per_slot
        self._next = [0] * n_slots
        self._lock = threading.Lock()

    def offer(self, slot: int) -> int | None:
        """The tenancy a reservation of `slot` gets now, or None if the slot is used up."""
        with self._lock:
            tenancy = self._next[slot]
            return tenancy if tenancy < self.per_slot else None

    def count(self, slot: int, tenancy: int) -> None:
        """The tenancy's token showed: it is spent, the slot's next one is offered from now."""
        with self._lock:
            self._next[slot] = max(self._next[slot], tenancy + 1)

    def left(self, slot: int) -> bool:
        with self._lock:
            return self._next[slot] < self.per_slot


class UserTable:
    """Every user of one run on the locked bus and their passwords: the newcomer, the observer,
    the robot hosts' routers, and each tenancy of each slot, whose password is derived from the
    run's secret (so a robot host's router given the secret knows them all, and nobody keeps
    thousands of them). Written for Zenoh as a 0600 file in a 0700 folder of its own."""

    def __init__(self, keys: Keys, n_slots: int, tenancies: int, secret: bytes,
                 fixed: tuple[Credential, ...], host_users: tuple[str, ...] = ()):
        self.keys, self.n_slots, self.tenancies = keys, n_slots, tenancies
        self.secret = secret
        self.fixed = fixed          # the newcomer (or each robot host's), the observer, the routers
        self.host_users = host_users

    def credential(self, slot: int, tenancy: int) -> Credential:
        user = self.keys.tenancy_user(slot, tenancy)
        digest = hmac.new(self.secret, user.encode(), hashlib.sha256).digest()
        return Credential(user, base64.urlsafe_b64encode(digest[:24]).decode())

    def write(self) -> Path:
        """The password file Zenoh's router reads as it opens (remove its folder after)."""
        folder = Path(tempfile.mkdtemp(prefix="quietswarm-bus-"))     # 0700
        lines = [f"{c.user}:{c.password}" for c in self.fixed]
        lines += [f"{c.user}:{c.password}" for c in (self.credential(s, t) for s in range(self.n_slots)
                                                     for t in range(self.tenancies))]
        path = folder / "passwords"
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write("\n".join(lines) + "\n")
        return path

    def settings(self, password_file: Path, trusted: dict) -> tuple[tuple[str, str], ...]:
        """The password file and the access-control list, as Zenoh configuration (json5 key,
        JSON value)."""
        acl = access_control(self.keys, self.n_slots, self.tenancies, trusted, self.host_users)
        return (("transport/auth/usrpwd/dictionary_file", json.dumps(str(password_file))),
                ("access_control", json.dumps(acl)))


class HostQuotas:
    """The robot hosts' own newcomers (`swarm secure init --hosts`): their credentials, join
    keys and quotas of slots; empty without --hosts."""

    def __init__(self, folder: Path, keys: Keys):
        self.quotas: dict[str, int] = {}
        self.users: dict[str, str] = {}     # user -> its join key
        self.credentials: tuple[Credential, ...] = ()
        self._host_of: dict[str, str] = {}  # join key -> host
        for host, (user, quota) in sd.host_quotas(folder).items():
            config = sd.material_file(folder / sd.HOSTS_DIR / host, sd.ROBOT_CONFIG)
            credential = sd.credential_of(config)
            if credential.user != user:
                raise sd.SecureError(f"{config}: user {credential.user}, not {user} (remake with --hosts)")
            self.quotas[host], self.users[user] = quota, keys.join_as(user)
            self._host_of[keys.join_as(user)] = host
            self.credentials += (credential,)

    def host_of(self, join_key: str) -> str | None:
        """The host whose own join key this is; None for the shared one."""
        return self._host_of.get(join_key)


class LockedBus:
    def __init__(self, folder: str | Path, keys: Keys, n_slots: int, listen: tuple[str, ...],
                 tenancies: int = DEFAULT_TENANCIES):
        if tenancies < 1:
            raise sd.SecureError(f"--tenancies {tenancies}: a slot must be given out at least once")
        self.folder = Path(folder)
        self.keys = keys
        self.n_slots = n_slots
        self.tenancies = TenancyPool(n_slots, tenancies)
        self._cert, self._key = check_material(self.folder, listen)
        self.listen = listen
        self.newcomer = sd.credential_of(self.folder / sd.ROBOT_CONFIG)
        self.observer = sd.credential_of(self.folder / sd.OBSERVER_CONFIG)
        self.router = sd.credential_of(sd.material_file(self.folder, sd.ROUTER_CONFIG))
        self.hosts = HostQuotas(self.folder, keys)
        # with --hosts the shared robot.json5 opens no session: each host's own newcomer instead
        newcomers = self.hosts.credentials if self.hosts.quotas else (self.newcomer,)
        # this run's secret: no credential outlives the run
        self.users = UserTable(keys, n_slots, tenancies, secrets.token_bytes(32),
                               (*newcomers, self.observer, self.router), tuple(self.hosts.users))
        self.password_file = self.users.write()

    def credential(self, slot: int, tenancy: int) -> Credential:
        return self.users.credential(slot, tenancy)

    def table(self) -> BusTable:
        """What a robot host's router needs to enforce this run's list for its robots."""
        return BusTable(self.n_slots, self.tenancies.per_slot, self.users.secret,
                        self.newcomer.password, self.observer.password, self.hosts.credentials)

    def router_settings(self) -> tuple[tuple[str, str], ...]:
        """What the world's router adds to its Zenoh configuration (json5 key, JSON value)."""
        return (("transport/link/tls/listen_certificate", json.dumps(str(self._cert.resolve()))),
                ("transport/link/tls/listen_private_key", json.dumps(str(self._key.resolve()))),
                *self.users.settings(self.password_file, routers_subject()),
                *router_limits(self.keys, self.listen, tuple(self.hosts.users.values())))

    def router_open(self) -> None:
        """The router has read its password file: no copy stays on disk."""
        shutil.rmtree(self.password_file.parent, ignore_errors=True)

    close = router_open
