"""The Python API on top: a run from Python (real processes), its record as arrays, the
in-process reference beside it, and an import of the package that loads nothing heavy."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import quietswarm
from swarm_contract.record import RecordError
from tests.helpers import ROOT

OPEN_FIELD = ROOT / "scenarios" / "open_field.toml"
STEPS = 30


@pytest.fixture(scope="module")
def lockstep_run(tmp_path_factory):
    record = tmp_path_factory.mktemp("api") / "open.qsrec"
    return quietswarm.run_scenario(OPEN_FIELD, record, lockstep=True, steps=STEPS, timeout_s=120)


def test_a_run_from_python_comes_back_as_arrays(lockstep_run):
    run = lockstep_run
    n = run.n_robots
    assert run.positions.shape == (STEPS + 1, n, 2)
    assert run.applied.shape == (STEPS + 1, n) and not run.applied[0].any() and run.applied[1:].all()
    assert run.step.tolist() == list(range(STEPS + 1))
    assert len(run.links) == STEPS + 1 and all(p.ndim == 2 and p.shape[1] == 2 for p in run.links)
    assert (run.link_counts >= n - 1).all()
    assert run.timing["latency"].shape == (STEPS, n)
    assert sorted(run.joins["slot"].tolist()) == list(range(n))
    assert run.summary["reason"] == "completed" and not run.truncated
    assert quietswarm.check_record(run.record).ok


def test_the_distributed_lockstep_run_equals_the_reference(lockstep_run):
    reference = quietswarm.simulate(quietswarm.load_scenario(OPEN_FIELD, steps=STEPS))
    assert np.array_equal(lockstep_run.positions, reference.positions)


def test_a_failed_run_says_why_in_one_line(tmp_path):
    with pytest.raises(quietswarm.RunFailed, match="status 2: .*no such scenario file"):
        quietswarm.run_scenario(tmp_path / "nope.toml", tmp_path / "x.qsrec")


def test_load_record_refuses_what_is_not_a_record(tmp_path):
    junk = tmp_path / "junk.qsrec"
    junk.write_bytes(b"\x93not a record")
    with pytest.raises(RecordError, match="not a quietswarm record"):
        quietswarm.load_record(junk)


def test_importing_the_package_loads_nothing_heavy():
    code = "import sys, quietswarm; print(sorted(m for m in ('numpy', 'zenoh', 'matplotlib') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.stdout.strip() == "[]", out.stderr
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = quietswarm.nope
