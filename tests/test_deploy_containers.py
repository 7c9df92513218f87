"""Real containers (podman, root): the demo, and faults of the deployment itself. Each builds on
one image made once (deploy/podman.py); every container and network is removed after."""

from __future__ import annotations

import os
import subprocess

import pytest

from deploy import container_faults as cf
from deploy.podman import ROOT, build_image, missing_tools, podman
from quietswarm.analysis.invariants import check_record, format_report
from swarm_contract.record import read_record

pytestmark = [pytest.mark.deploy,
              pytest.mark.skipif(bool(missing_tools()), reason=f"needs {', '.join(missing_tools())}")]


@pytest.fixture(scope="module", autouse=True)
def image():
    build_image(cf.IMAGE)
    yield cf.IMAGE


def no_container_left(prefix: str):
    names = podman("ps", "-a", "--format", "{{.Names}}").stdout.split()
    assert [n for n in names if n.startswith(prefix)] == []


def test_the_demo_builds_runs_checks_and_removes_everything(tmp_path):
    record = tmp_path / "demo.qsrec"
    done = subprocess.run(["deploy/containers-demo.sh", "scenarios/open_field.toml", "60"], cwd=ROOT,
                          env={**os.environ, "RECORD": str(record), "IMAGE": cf.IMAGE},
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "from nothing to a checked record" in done.stdout
    report = check_record(read_record(record))
    assert report.ok, format_report(report)
    no_container_left("qs-demo-")


def test_the_demo_on_the_locked_bus(tmp_path):
    record, material = tmp_path / "locked.qsrec", tmp_path / "material"
    done = subprocess.run(["deploy/containers-demo.sh", "--secure", str(material), "scenarios/open_field.toml", "40"],
                          cwd=ROOT, env={**os.environ, "RECORD": str(record), "IMAGE": cf.IMAGE},
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    rec = read_record(record)
    assert rec.header["bus"] == "locked"
    assert check_record(rec).ok
    no_container_left("qs-demo-")


def test_a_killed_robot_container_is_replaced_and_its_slot_taken(tmp_path):
    r = cf.kill(tmp_path)
    assert r["ok"], r["report"]
    assert [e["slot"] for e in r["leaves"]] == r["victim_slot"]
    assert r["newcomer_slot"] == r["victim_slot"]        # the new replica took the vacant slot
    assert r["world_status"] == 0 and set(r["robot_status"].values()) == {0}, r["robot_status"]
    no_container_left("qs-kill-")


def test_paused_robot_containers(tmp_path):
    r = cf.pause(tmp_path)
    assert r["ok"], r["report"]
    short, long = r["paused"].values()
    # within the lease: it kept its slot, and its answers to the scans of its pause were refused
    assert short["leaves"] == [] and short["refused"] > 0 and len(short["slots"]) == 1, short
    # past it: the world gave its slot up; thawed, it joined again and applied commands (its old
    # session may first come back for a moment, then go: one more leave and join, same process)
    assert len(long["leaves"]) >= 1 and len(long["slots"]) == len(long["leaves"]) + 1, long
    assert long["back_s"] is not None, long
    assert set(r["robot_status"].values()) == {0}, r["robot_status"]
    no_container_left("qs-pause-")


def test_a_killed_world_container_leaves_no_robot_running(tmp_path):
    r = cf.world_killed(tmp_path, join_timeout_s=10.0)
    statuses = {status for status, _ in r["robots"].values()}
    assert statuses == {4}, r["robots"]                 # EXIT_NO_WORLD, each by itself
    # within the silence that starts asking (2 s) and its join timeout, and some seconds for a
    # loaded machine and podman (12.7-14.1 s at a load average of 125)
    assert max(t for _, t in r["robots"].values()) < 2 + 10 + 5, r["robots"]
    assert r["running_after"] == []
    assert r["summary"] is None and not r["truncated"] and r["ok"], r["report"]
    no_container_left("qs-world-")


def test_a_robot_container_held_to_a_small_cpu_share(tmp_path):
    r = cf.quota(tmp_path, 0.005, 1000, steps=200)
    assert r["joined"] and r["ok"], r["report"]
    assert r["others_pct"] > 90, r        # the others do not notice
    assert r["running_after"] == []
    no_container_left("qs-quota")
