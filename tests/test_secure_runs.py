"""The locked bus end to end: `swarm secure init`, then real worlds and real robot processes over
TLS on loopback, a stranger trying to listen in while they run, faults under --secure, and the
one-line refusals of bad material."""

from __future__ import annotations

import base64
import datetime
import json
import shutil
import subprocess
import time

import pytest

from quietswarm.processes.ports import free_tcp_port
from swarm_contract import secure_dir as sd
from swarm_contract.record import read_record
from swarm_runtime.zenoh_session import SessionRefused, ZenohArgs, close_session, open_session, reachable
from tests.helpers import ROOT, SWARM, recorded_steps, run_swarm, wait_until

OPEN_FIELD = str(ROOT / "scenarios" / "open_field.toml")
N_OPEN_FIELD = 6


@pytest.fixture(scope="module")
def material(tmp_path_factory):
    folder = tmp_path_factory.mktemp("secure") / "m"
    done = run_swarm(["secure", "init", str(folder)])
    assert done.returncode == 0, done.stderr
    return folder


def _checked(record) -> None:
    done = run_swarm(["check", str(record)])
    assert done.returncode == 0, done.stdout + done.stderr


def test_init_writes_private_material(material):
    modes = {p.name: p.stat().st_mode & 0o777 for p in material.iterdir()}
    assert modes == {sd.CA: 0o644, sd.WORLD_CERT: 0o644, **{name: 0o600 for name in sd.SECRET_FILES}}
    assert material.stat().st_mode & 0o777 == 0o700
    robot = json.loads((material / sd.ROBOT_CONFIG).read_text())
    assert robot["transport"]["auth"]["usrpwd"]["user"] == sd.NEWCOMER_USER
    assert robot["scouting"]["multicast"]["enabled"] is False
    again = run_swarm(["secure", "init", str(material)])
    assert again.returncode == 2 and again.stderr.count("\n") == 1 and "not empty" in again.stderr


def test_swarm_run_secure_with_material_and_without(material, tmp_path):
    for args in (["--secure", str(material)], ["--secure"]):
        record = tmp_path / "run.qsrec"
        done = run_swarm(["run", OPEN_FIELD, "--lockstep", "--steps", "40", "--record", str(record), *args])
        assert done.returncode == 0, done.stderr[-3000:]
        _checked(record)
        joins = read_record(record).joins
        assert sorted(j["slot"] for j in joins) == list(range(N_OPEN_FIELD))
        assert all(j["zid"].startswith("slot-") for j in joins)      # tenancies' users
    assert not [p for p in tmp_path.parent.glob("quietswarm-material-*")]


def _listen_in(endpoint: str, config: str | None, keys: list[str]) -> dict[str, int]:
    """A stranger's client: what it hears on these keys in two seconds."""
    session = open_session(ZenohArgs("client", (endpoint,), (), config))
    heard = {key: 0 for key in keys}
    subs = [session.declare_subscriber(key, lambda s, key=key: heard.__setitem__(key, heard[key] + 1))
            for key in keys]
    time.sleep(2.0)
    for sub in subs:
        sub.undeclare()
    close_session(session, 2.0)
    return heard


def test_a_world_and_hand_started_robots_keep_their_scans_to_themselves(material, tmp_path, procs):
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    record = tmp_path / "world.qsrec"
    world = procs.start(["world", OPEN_FIELD, "--secure", str(material), "--listen", endpoint,
                         "--record", str(record), "--steps", "150", "--dt", "0.05", "--quiet"])
    robots = [procs.start(["robot", "--secure", str(material), "--connect", endpoint])
              for _ in range(N_OPEN_FIELD)]
    wait_until(lambda: recorded_steps(record) > 5, 60, "the run under way")
    keys = ["quietswarm/slot/**", "quietswarm/**", "quietswarm/slot/0/scan", "quietswarm/slot/0/0/scan",
            *[f"quietswarm/slot/{k}/0/scan" for k in range(N_OPEN_FIELD)]]
    heard = _listen_in(endpoint, str(material / sd.ROBOT_CONFIG), keys)
    assert heard == {key: 0 for key in keys}
    with pytest.raises(SessionRefused):      # no credential: no session at all
        open_session(ZenohArgs("client", (endpoint,), (), None, settings=(
            ("transport/link/tls/root_ca_certificate", json.dumps(str(material / sd.CA))),)))
    assert world.wait(timeout=60) == 0, world.stderr.read().decode()[-2000:]
    assert [r.wait(timeout=30) for r in robots] == [0] * N_OPEN_FIELD
    _checked(record)


def test_faults_under_the_locked_bus(tmp_path):
    """A crashed robot's slot goes to a fresh process under the slot's next tenancy; dropped
    scans and a pause keep every invariant."""
    record = tmp_path / "faults.qsrec"
    done = run_swarm(["run", OPEN_FIELD, "--secure", "--steps", "150", "--dt", "0.04", "--record", str(record),
                      "--crash", "2@30", "--restart", "35", "--drop-scan", "0.1", "--pause", "4@60-75"])
    assert done.returncode == 0, done.stderr[-3000:]
    _checked(record)
    rec = read_record(record)
    users = [j["zid"] for j in rec.joins if j["slot"] == 2]
    assert users[:2] == ["slot-2-0", "slot-2-1"], users


def test_a_secure_fault_campaign_keeps_every_invariant(tmp_path):
    done = run_swarm(["faults", OPEN_FIELD, "--secure", "--runs", "2", "--seed", "4242",
                      "--out", str(tmp_path)], timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert "0 failed runs" in done.stdout


# ---------------------------------------------------------------- bad material: one line each

def _one_line(done: subprocess.CompletedProcess, status: int, *words: str) -> None:
    assert done.returncode == status, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and all(w in lines[0] for w in words), done.stderr


def test_missing_material_is_one_line(tmp_path):
    nowhere = tmp_path / "nowhere"
    _one_line(run_swarm(["world", OPEN_FIELD, "--secure", str(nowhere), "--listen", "tls/127.0.0.1:1"]),
              2, str(nowhere), "no such folder")
    _one_line(run_swarm(["robot", "--secure", str(nowhere)]), 2, str(nowhere), "no such folder")
    _one_line(run_swarm(["world", OPEN_FIELD, "--secure"]), 2, "needs DIR")


def test_a_certificate_for_another_host_is_one_line(tmp_path):
    folder = tmp_path / "m"
    assert run_swarm(["secure", "init", str(folder), "--host", "world.example"]).returncode == 0
    _one_line(run_swarm(["world", OPEN_FIELD, "--secure", str(folder), "--listen", "tls/127.0.0.1:7447"]),
              2, "tls/127.0.0.1:7447", "world.example", "--host 127.0.0.1")
    _one_line(run_swarm(["world", OPEN_FIELD, "--secure", str(folder), "--listen", "tcp/127.0.0.1:7447"]),
              2, "tcp/127.0.0.1:7447", "tls/")


def test_an_expired_or_foreign_ca_is_one_line(material, tmp_path):
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec

    expired = tmp_path / "expired"
    shutil.copytree(material, expired)
    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(x509.NameOID.COMMON_NAME, "old CA")])
    past = datetime.datetime(2020, 1, 1, tzinfo=datetime.UTC)
    old = (x509.CertificateBuilder().subject_name(name).issuer_name(name).public_key(key.public_key())
           .serial_number(1).not_valid_before(past).not_valid_after(past + datetime.timedelta(days=1))
           .sign(key, hashes.SHA256()))
    pem = old.public_bytes(serialization.Encoding.PEM)
    (expired / sd.CA).write_bytes(pem)
    _one_line(run_swarm(["world", OPEN_FIELD, "--secure", str(expired), "--listen", "tls/127.0.0.1:7447"]),
              2, str(expired / sd.CA), "not now")
    config = json.loads((expired / sd.ROBOT_CONFIG).read_text())
    config["transport"]["link"]["tls"]["root_ca_certificate_base64"] = base64.b64encode(pem).decode()
    (expired / sd.ROBOT_CONFIG).write_text(json.dumps(config))
    _one_line(run_swarm(["robot", "--secure", str(expired)]), 2, str(expired / sd.ROBOT_CONFIG), "its CA")

    # A robot whose material comes from another CA: the world is up, and refuses it.
    foreign = tmp_path / "foreign"
    assert run_swarm(["secure", "init", str(foreign)]).returncode == 0
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    with subprocess.Popen([*SWARM, "world", OPEN_FIELD, "--secure", str(material), "--listen", endpoint,
                           "--record", str(tmp_path / "w.qsrec"), "--quiet"], cwd=ROOT,
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) as world:
        try:
            wait_until(lambda: reachable(endpoint), 30, "the world listening")
            done = run_swarm(["robot", "--secure", str(foreign), "--connect", endpoint, "--join-timeout", "20"])
            assert done.returncode == 5, done.stderr
            assert done.stderr.strip().count("\n") == 0 and endpoint in done.stderr and "refused" in done.stderr
        finally:
            world.kill()


