"""Making the locked bus's material with the `cryptography` package: a CA, the world's
certificate for the names and addresses it listens on, two random credentials and the client
configurations that carry them (swarm_contract/secure_dir.py lists the files).

Keys are ECDSA P-256. The CA signs the world's certificate only (TLS here authenticates the
world to the robots; robots authenticate with their user and password, over that TLS).
"""

from __future__ import annotations

import base64
import datetime
import ipaddress
import json
import os
import secrets
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from swarm_contract import secure_dir as sd

DEFAULT_HOSTS = ("localhost", "127.0.0.1")
DEFAULT_DAYS = 365
DEFAULT_PORT = 7447


def _key() -> ec.EllipticCurvePrivateKey:
    return ec.generate_private_key(ec.SECP256R1())


def _name(common_name: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "quietswarm"),
                      x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _alt_name(host: str) -> x509.GeneralName:
    try:
        return x509.IPAddress(ipaddress.ip_address(host))
    except ValueError:
        return x509.DNSName(host)


def _certificate(subject: x509.Name, key, issuer: x509.Name, signer, days: int,
                 extensions: list[tuple[x509.ExtensionType, bool]]) -> x509.Certificate:
    now = datetime.datetime.now(datetime.UTC)
    builder = (x509.CertificateBuilder().subject_name(subject).issuer_name(issuer)
               .public_key(key.public_key()).serial_number(x509.random_serial_number())
               .not_valid_before(now - datetime.timedelta(minutes=5))
               .not_valid_after(now + datetime.timedelta(days=days)))
    for extension, critical in extensions:
        builder = builder.add_extension(extension, critical=critical)
    return builder.sign(signer, hashes.SHA256())


def make_ca(days: int) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    key = _key()
    name = _name("quietswarm CA")
    cert = _certificate(name, key, name, key, days, [
        (x509.BasicConstraints(ca=True, path_length=0), True),
        (x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                       content_commitment=False, key_encipherment=False, data_encipherment=False,
                       key_agreement=False, encipher_only=False, decipher_only=False), True)])
    return cert, key


def make_world_certificate(ca: x509.Certificate, ca_key, hosts: list[str], days: int):
    key = _key()
    cert = _certificate(_name(sd.WORLD_NAME), key, ca.subject, ca_key, days, [
        (x509.SubjectAlternativeName([_alt_name(h) for h in hosts]), False),
        (x509.BasicConstraints(ca=False, path_length=None), True),
        (x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH]), False)])
    return cert, key


def _pem(cert: x509.Certificate) -> bytes:
    return cert.public_bytes(serialization.Encoding.PEM)


def _key_pem(key) -> bytes:
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())


def client_configuration(ca_pem: bytes, user: str, password: str, endpoint: str) -> dict:
    """The whole Zenoh client configuration of a robot replica (or an observer)."""
    return {
        "mode": "client",
        "connect": {"endpoints": [endpoint]},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {
            "shared_memory": {"enabled": False},
            "auth": {"usrpwd": {"user": user, "password": password}},
            "link": {"tls": {"root_ca_certificate_base64": base64.b64encode(ca_pem).decode()}},
        },
    }


def _write(path: Path, data: bytes, secret: bool) -> None:
    """Written whole, and a secret is never readable by others, not even for a moment."""
    tmp = path.with_name(path.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600 if secret else 0o644)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


def parse_robot_hosts(text: str, renew: bool = False) -> dict[str, int | None]:
    """`--hosts h1:20,h2:20` as host -> quota of slots. With --renew a host may come bare (`h1`:
    renew its credential, keep its quota)."""
    quotas: dict[str, int | None] = {}
    for item in text.split(","):
        host, colon, quota = item.strip().partition(":")
        sd.host_user(host)      # a name fit for a key and a user
        if host in quotas:
            raise sd.SecureError(f"--hosts {text}: {host} named twice")
        if not colon and not renew:
            raise sd.SecureError(f"--hosts {text}: {host} has no quota (HOST:SLOTS, e.g. {host}:20)")
        try:
            quotas[host] = int(quota) if colon else None
        except ValueError:
            raise sd.SecureError(f"--hosts {text}: {host}'s quota {quota!r} is not a whole number") from None
        if quotas[host] is not None and quotas[host] < 1:  # type: ignore[operator]
            raise sd.SecureError(f"--hosts {text}: {host}'s quota {quota} must be 1 slot at least")
    return quotas


def _host_files(folder: Path, ca_pem: bytes, endpoint: str, robot_hosts: dict[str, int | None],
                renew: bool) -> dict[str, tuple[bytes, bool]]:
    """Each named host's own newcomer credential and the table of quotas (hosts.json), merged
    into the folder's table when renewing: hosts not named keep their credential."""
    table = {h: {"user": u, "quota": q} for h, (u, q) in sd.host_quotas(folder).items()} if renew else {}
    for host, quota in robot_hosts.items():
        if quota is None and host not in table:
            raise sd.SecureError(f"--hosts {host}: not a host of {folder} (give it a quota: {host}:SLOTS)")
        table[host] = {"user": sd.host_user(host), "quota": quota if quota is not None else table[host]["quota"]}
    files = {sd.HOSTS_FILE: (json.dumps(table, indent=2).encode() + b"\n", False)}
    for host in robot_hosts:
        config = client_configuration(ca_pem, sd.host_user(host), secrets.token_urlsafe(24), endpoint)
        files[f"{sd.HOSTS_DIR}/{host}/{sd.ROBOT_CONFIG}"] = (json.dumps(config, indent=2).encode() + b"\n", True)
    return files


def write_material(folder: str | Path, hosts: list[str] | None = None, days: int = DEFAULT_DAYS,
                   port: int = DEFAULT_PORT, renew: bool = False,
                   robot_hosts: dict[str, int | None] | None = None) -> list[Path]:
    """Write the material into `folder` (made 0700 if new). `renew`: keep the folder's CA and
    issue a new world certificate and new credentials (robots keep trusting the same CA, but
    need the new robot.json5). `robot_hosts` (host -> quota): each host its own newcomer
    credential (hosts/H/robot.json5); with `renew`, only those hosts' credentials are renewed
    and nothing else changes. Returns the files written."""
    folder = Path(folder)
    if renew and robot_hosts:
        ca_pem = sd.material_file(folder, sd.CA).read_bytes()
        endpoint = sd.client_config(sd.material_file(folder, sd.ROBOT_CONFIG))["connect"]["endpoints"][0]
        return _write_all(folder, _host_files(folder, ca_pem, endpoint, robot_hosts, renew=True))
    hosts = list(dict.fromkeys(hosts or DEFAULT_HOSTS))
    if renew:
        ca = x509.load_pem_x509_certificate(sd.material_file(folder, sd.CA).read_bytes())
        ca_key = serialization.load_pem_private_key(sd.material_file(folder, sd.CA_KEY).read_bytes(), None)
    else:
        if folder.exists() and any(folder.iterdir()):
            raise sd.SecureError(f"{folder}: not empty; choose a new folder, or --renew to keep its CA")
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        ca, ca_key = make_ca(days)
    world, world_key = make_world_certificate(ca, ca_key, hosts, days)
    endpoint = f"tls/{hosts[0] if ':' not in hosts[0] else '[' + hosts[0] + ']'}:{port}"
    files = {sd.CA: (_pem(ca), False), sd.CA_KEY: (_key_pem(ca_key), True),
             sd.WORLD_CERT: (_pem(world), False), sd.WORLD_KEY: (_key_pem(world_key), True)}
    for name, user in ((sd.ROBOT_CONFIG, sd.NEWCOMER_USER), (sd.OBSERVER_CONFIG, sd.OBSERVER_USER),
                       (sd.ROUTER_CONFIG, sd.ROUTER_USER)):
        config = client_configuration(_pem(ca), user, secrets.token_urlsafe(24), endpoint)
        files[name] = (json.dumps(config, indent=2).encode() + b"\n", True)
    if robot_hosts:
        files.update(_host_files(folder, _pem(ca), endpoint, robot_hosts, renew=False))
    elif renew and sd.host_quotas(folder):      # every host's credential renewed too
        files.update(_host_files(folder, _pem(ca), endpoint, dict.fromkeys(sd.host_quotas(folder)), renew=True))
    if renew:
        del files[sd.CA], files[sd.CA_KEY]
    return _write_all(folder, files)


def _write_all(folder: Path, files: dict[str, tuple[bytes, bool]]) -> list[Path]:
    written = []
    for name, (data, secret) in files.items():
        (folder / name).parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        _write(folder / name, data, secret)
        written.append(folder / name)
    return written
