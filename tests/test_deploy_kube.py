"""deploy/kubernetes/ under podman kube play (root, slow): both overlays end in a checked record
with a distinct host for every robot process, a deleted robot pod's slot taken by a new pod,
and nothing left behind (deploy/kube_demo.py says what differs from a cluster)."""

from __future__ import annotations

import os

import pytest

from deploy import kube_demo
from deploy.podman import ROOT, build_image, missing_tools
from swarm_contract.record import read_record

MISSING = [t for t in missing_tools() if t != "podman-compose"]
pytestmark = [pytest.mark.deploy, pytest.mark.skipif(bool(MISSING), reason=f"needs {', '.join(MISSING)}")]


@pytest.mark.parametrize("overlay", ["open", "locked"])
def test_the_overlay_plays_under_podman_and_a_deleted_pod_is_replaced(overlay, tmp_path):
    os.environ["CONTAINERS_CONF"] = str(ROOT / "deploy" / "containers.conf")
    build_image(kube_demo.IMAGE)
    record = tmp_path / f"{overlay}.qsrec"
    out = kube_demo.demo(overlay, 300, record, 0.0)
    assert out["problems"] == [], out
    assert out["hosts"] == out["processes"] == out["robots"] + 1
    assert out["replacement_slot"] == out["victim_slot"] is not None
    assert read_record(record).header["bus"] == overlay
    assert out["left"] == []
