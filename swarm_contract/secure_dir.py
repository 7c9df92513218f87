"""The locked bus's material, as a folder (`swarm secure init DIR`): what is in it, and how the
world and a robot read it. docs/security.md says who needs which file.

    ca.pem          the certificate authority (public): robots trust the world it signed
    ca.key          its private key (0600): only for issuing new world certificates
    world.pem       the world's certificate, valid for the names and addresses it listens on
    world.key       its private key (0600)
    robot.json5     the whole Zenoh client configuration of a robot replica (0600): the CA
                    inline, the newcomer credential, scouting off; --connect overrides its endpoint
    observer.json5  the same for a read-only observer (a live view): the observer credential
    router.json5    the same for a robot host's router (`swarm router --secure`): the router
                    credential, with which it fetches the run's table of users from the world
    hosts.json      with --hosts only: each robot host's newcomer user and its quota of slots
    hosts/H/robot.json5  with --hosts only: host H's own newcomer credential (`--secure DIR/hosts/H`);
                    the shared robot.json5 then opens no session at the world

The .json5 files are written as plain JSON (which is JSON5), so both Zenoh and Python read them.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

from swarm_contract.wire import Credential
from swarm_contract.errors import BadInput

CA, CA_KEY, WORLD_CERT, WORLD_KEY = "ca.pem", "ca.key", "world.pem", "world.key"
ROBOT_CONFIG, OBSERVER_CONFIG, ROUTER_CONFIG = "robot.json5", "observer.json5", "router.json5"
NEWCOMER_USER, OBSERVER_USER, ROUTER_USER = "newcomer", "observer", "router"
HOSTS_FILE, HOSTS_DIR = "hosts.json", "hosts"
SECRET_FILES = (CA_KEY, WORLD_KEY, ROBOT_CONFIG, OBSERVER_CONFIG, ROUTER_CONFIG)     # 0600
# The world's certificate's common name: a robot host's router lets everything through on the
# one link whose server presents it, signed by the CA (its link to the world).
WORLD_NAME = "quietswarm world"


class SecureError(BadInput):
    """One line naming the file (or the endpoint) and what is wrong with it."""


# A robot host's name is one chunk of a Zenoh key (its join key) and of a user name.
_HOST_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,62}")


def host_user(host: str) -> str:
    """The newcomer user of one robot host (`swarm secure init --hosts`)."""
    if not _HOST_NAME.fullmatch(host):
        raise SecureError(f"--hosts {host!r}: a host name is letters, digits, '.', '_' or '-' (at most 63)")
    return f"{NEWCOMER_USER}.{host}"


def host_quotas(folder: str | Path) -> dict[str, tuple[str, int]]:
    """host -> (its newcomer user, its quota of slots), from DIR/hosts.json; {} without --hosts."""
    path = Path(folder) / HOSTS_FILE
    if not path.exists():
        return {}
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
        quotas = {str(h): (str(v["user"]), int(v["quota"])) for h, v in raw.items()}
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise SecureError(f"{path}: not a table of hosts written by `swarm secure init --hosts` "
                          f"({type(exc).__name__}: {exc})") from None
    for host, (user, quota) in quotas.items():
        if user != host_user(host) or quota < 1:
            raise SecureError(f"{path}: host {host}: user {user!r}, quota {quota} (remake with --hosts)")
    return quotas


def material_file(folder: str | Path, name: str) -> Path:
    """A file of the material folder that must exist and be readable."""
    folder = Path(folder)
    if not folder.is_dir():
        raise SecureError(f"--secure {folder}: no such folder (make one with `swarm secure init {folder}`)")
    path = folder / name
    if not path.is_file():
        raise SecureError(f"{path}: missing from the secure folder (`swarm secure init` writes it)")
    if not os.access(path, os.R_OK):
        raise SecureError(f"{path}: cannot be read by this user")
    return path


def client_config(path: Path) -> dict:
    """A robot's or observer's client configuration, as written by `swarm secure init`."""
    try:
        config = json.loads(path.read_text(encoding="utf-8"))
        auth = config["transport"]["auth"]["usrpwd"]
        Credential(str(auth["user"]), str(auth["password"]))
        config["transport"]["link"]["tls"]["root_ca_certificate_base64"]
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
        raise SecureError(f"{path}: not a client configuration written by `swarm secure init` "
                          f"({type(exc).__name__}: {exc})") from None
    return config


def credential_of(path: Path) -> Credential:
    auth = client_config(path)["transport"]["auth"]["usrpwd"]
    return Credential(auth["user"], auth["password"])


def check_client_ca(path: Path) -> None:
    """The CA a client configuration trusts is in date (an expired one refuses every world)."""
    import base64
    import datetime
    from cryptography import x509     # only on the locked bus: robots on the open bus skip it
    pem = base64.b64decode(client_config(path)["transport"]["link"]["tls"]["root_ca_certificate_base64"])
    try:
        ca = x509.load_pem_x509_certificate(pem)
    except ValueError:
        raise SecureError(f"{path}: its CA is not a PEM certificate") from None
    now = datetime.datetime.now(datetime.UTC)
    if not ca.not_valid_before_utc <= now <= ca.not_valid_after_utc:
        raise SecureError(f"{path}: its CA is valid from {ca.not_valid_before_utc:%Y-%m-%d} to "
                          f"{ca.not_valid_after_utc:%Y-%m-%d}, not now (new material: swarm secure init)")
