"""`--record-scans`: a real run (world and robot processes over Zenoh) records each robot's scan
as sent and each command it applied; `swarm check` reads the record as before, and a record
without them has none of the entries."""

from __future__ import annotations

import numpy as np

from quietswarm.analysis.run_data import load_record
from quietswarm.analysis.scan_data import run_seen
from tests.helpers import run_swarm

STEPS = 15


def test_a_lockstep_run_records_every_scan_and_command(tmp_path):
    path = tmp_path / "scans.qsrec"
    done = run_swarm(["run", "scenarios/open_field.toml", "--lockstep", "--steps", str(STEPS), "--quiet",
                      "--record-scans", "--record", str(path)])
    assert done.returncode == 0, done.stderr[-2000:]
    run = load_record(path)
    assert run.header["record_scans"] is True
    seen = run_seen(run)
    n = run.n_robots
    assert sorted(seen.scans) == list(range(STEPS))              # no scan after the last step
    assert all(sorted(row) == list(range(n)) for row in seen.scans.values())
    assert sorted(seen.commands) == list(range(1, STEPS + 1))
    for k, row in seen.commands.items():
        assert sorted(row) == sorted(np.flatnonzero(run.applied[run.step.tolist().index(k)]).tolist())
        for slot, c in row.items():
            assert c.seq == k - 1 and c.latency_s > 0
            # the world moved the body by the step asked (no wall in open_field)
            i = run.step.tolist().index(k)
            assert np.allclose(run.positions[i, slot] - run.positions[i - 1, slot], c.step)
            assert c.length <= c.bound * (1 + 1e-9)                # Theorem 1's clamp held
    # each point sensed is a neighbour's true offset, within the range and bearing errors
    h, k, slot = run.header, 5, 0
    pts = seen.scans[k][slot].points
    truth = run.positions[k] - run.positions[k, slot]
    err = np.linalg.norm(pts[:, None, :] - truth[None], axis=-1).min(axis=1)
    bound = h["range_error"] + h["dmax"] * np.sin(np.radians(h["angle_error_deg"]))
    assert len(pts) and err.max() <= bound
    checked = run_swarm(["check", str(path)])
    assert checked.returncode == 0, checked.stdout[-2000:]


def test_without_the_flag_nothing_is_added(tmp_path):
    path = tmp_path / "plain.qsrec"
    assert run_swarm(["run", "scenarios/open_field.toml", "--lockstep", "--steps", "3", "--quiet",
                      "--record", str(path)]).returncode == 0
    run = load_record(path)
    assert run.header["record_scans"] is False and run_seen(run) is None
    assert "scans" not in run.record.events and "commands" not in run.record.events
