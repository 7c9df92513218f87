"""The multi-machine path on one box: world and robots in two network namespaces."""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest

from quietswarm.analysis.invariants import check_record, format_report
from swarm_contract.record import read_record
from tests.helpers import ROOT

pytestmark = pytest.mark.deploy


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("ip") is None, reason="needs root and ip")
def test_world_and_robots_in_separate_network_namespaces(tmp_path):
    record = tmp_path / "netns.qsrec"
    done = subprocess.run(["bash", "deploy/netns-demo.sh", "scenarios/open_field.toml", "60"],
                          cwd=ROOT, env={**os.environ, "RECORD": str(record)},
                          capture_output=True, timeout=180)
    assert done.returncode == 0, done.stderr.decode()[-3000:]
    rec = read_record(record)
    report = check_record(rec)
    assert report.ok, format_report(report)
    assert len(rec.steps) == 61
