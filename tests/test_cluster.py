"""quietswarm.cluster: a campaign and the corridor study on a LocalCluster of two workers give
what the sequential runs give; the three refusals (no scheduler, no worker with the resource, a
worker with another quietswarm) are one line and exit 2, and quick."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import pytest

from quietswarm.campaign import format_table, run_campaign
from quietswarm.cluster.executor import DaskExecutor, Sequential
from quietswarm.cluster.facts import quietswarm_version
from quietswarm.cluster.processes import scheduler_argv, wait_for_workers, worker_argv
from quietswarm.maps.generator import MODES
from quietswarm.maps.study import run_study
from quietswarm.processes.ports import free_tcp_port
from tests.helpers import ROOT, _kill_group, run_swarm

OPEN_FIELD = str(ROOT / "scenarios" / "open_field.toml")
OTHER_VERSION = ROOT / "tests" / "cluster_preload_other_version.py"


@pytest.fixture(scope="module")
def two_workers():
    with DaskExecutor(local_workers=2, progress_to=None) as executor:
        yield executor


def _verdicts(results):
    return [(r.seed, r.flags, r.failed, dict(r.violations)) for r in results]


def test_a_campaign_on_two_workers_gives_the_sequential_verdicts(two_workers, tmp_path):
    rows: list[str] = []
    spread = run_campaign(Path(OPEN_FIELD), 3, 300, 30, 0.03, tmp_path / "records", echo=rows.append,
                          executor=two_workers)
    here = run_campaign(Path(OPEN_FIELD), 3, 300, 30, 0.03, echo=lambda line: None, executor=Sequential())
    assert _verdicts(spread) == _verdicts(here)
    assert not any(r.failed for r in spread), format_table(spread)
    assert sorted(p.name for p in (tmp_path / "records").iterdir()) == [f"run-{s}.qsrec" for s in (300, 301, 302)]
    assert all(r.host and not r.lost_on for r in spread)
    assert len(rows) == 3 and all(" host " in row for row in rows)


def test_the_corridor_study_is_the_same_bytes_on_workers(two_workers):
    spread = run_study(["straight_10D"], [1], MODES, executor=two_workers)
    assert spread == run_study(["straight_10D"], [1], MODES, workers=1)


def _refused(args: list[str], timeout: float = 60) -> str:
    started = time.monotonic()
    done = run_swarm(["faults", OPEN_FIELD, "--runs", "1", *args], timeout=timeout)
    assert done.returncode == 2, done.stdout[-2000:] + done.stderr[-2000:]
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert time.monotonic() - started < timeout
    return lines[0]


def test_an_unreachable_scheduler_is_one_line_within_seconds():
    started = time.monotonic()
    line = _refused(["--cluster", f"tcp://127.0.0.1:{free_tcp_port()}"])
    assert "no Dask scheduler" in line and time.monotonic() - started < 20, line


class _HandStarted:
    """A scheduler and workers started by hand (dask's own commands) on loopback; all killed."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.procs: list[subprocess.Popen] = []
        self.port = free_tcp_port()
        self.address = f"tcp://127.0.0.1:{self.port}"

    def start(self, argv: list[str]) -> subprocess.Popen:
        self.procs.append(subprocess.Popen(argv, cwd=self.folder, stdout=subprocess.DEVNULL,
                                           stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL, process_group=0))
        return self.procs[-1]

    def __enter__(self) -> _HandStarted:
        self.start(scheduler_argv("127.0.0.1", self.port))
        return self

    def __exit__(self, *exc) -> None:
        for proc in self.procs:
            _kill_group(proc)
            proc.wait(timeout=10)


def test_no_worker_with_the_resource_then_a_worker_of_another_version_are_refused(tmp_path):
    with _HandStarted(tmp_path) as cluster:
        cluster.start(worker_argv(cluster.address, "plain", resource=False))
        wait_for_workers(cluster.address, 1)
        line = _refused(["--cluster", cluster.address])
        assert "none holding the resource swarm" in line, line
        cluster.start(worker_argv(cluster.address, "elsewhere", preload=OTHER_VERSION))
        wait_for_workers(cluster.address, 2)
        line = _refused(["--cluster", cluster.address])
        assert "0.0.9+elsewhere" in line and quietswarm_version() in line, line


@pytest.mark.slow
def test_a_worker_killed_mid_campaign_loses_no_run(tmp_path):
    with _HandStarted(tmp_path) as cluster:
        victim = cluster.start(worker_argv(cluster.address, "victim"))
        cluster.start(worker_argv(cluster.address, "survivor"))
        wait_for_workers(cluster.address, 2)
        rows: list[str] = []

        def echo(line: str) -> None:
            rows.append(line)
            if len(rows) == 1:      # the first run is in: the victim holds one now, or soon
                _kill_group(victim)
        with DaskExecutor(cluster.address, progress_to=None) as executor:
            spread = run_campaign(Path(OPEN_FIELD), 6, 700, 40, 0.03, echo=echo, executor=executor)
    assert [r.seed for r in spread] == list(range(700, 706))
    assert not any(r.failed for r in spread), format_table(spread)
    assert all(len(r.lost_on) <= 1 for r in spread)
