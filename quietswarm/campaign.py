"""`swarm faults`: many short seeded runs with random mixes of faults, judged by the checker.

Run i uses seed S + i: the same seed draws the same fault mix and, through the world's seeded
dice, the same per-message faults, so a failing run is replayed by the command it prints. Each
run is a real `swarm run` (world + robot processes over Zenoh), and its record is read back and
checked by `quietswarm.analysis.invariants`, the same checker the tests and `swarm check` use. A run
also fails if any of its processes outlives it (each run has key prefix of its own, which every
one of its robots carries on its command line).
"""

from __future__ import annotations

import os
import random
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from quietswarm.analysis.invariants import check_record
from quietswarm.processes.supervisor import processes_mentioning
from swarm_contract.record import RecordError, read_record
from swarm_contract.scenario import load_scenario

INVARIANTS = ("connectivity", "links", "step_bound", "overlap", "wall", "contiguity")


def random_fault_flags(seed: int, n_robots: int, steps: int, dt_s: float) -> list[str]:
    """A random mix of faults for one run, as `swarm run` flags (seeded, so replayable)."""
    rng = random.Random(seed)
    flags: list[str] = []
    pick = lambda: rng.random() < 0.5
    if pick():
        flags += ["--drop-scan", f"{rng.uniform(0, 0.3):.3f}"]
    if pick():
        flags += ["--drop-command", f"{rng.uniform(0, 0.3):.3f}"]
    for name in ("--delay-scan", "--delay-command"):
        if pick():   # up to two periods: past one period a command is stale
            flags += [name, f"{rng.uniform(0.05, 0.5):.3f}:0:{rng.uniform(0.2, 2.0) * dt_s:.4f}"]
    if pick():
        flags += ["--duplicate", f"{rng.uniform(0, 0.2):.3f}"]
    if pick():
        flags += ["--reorder", f"{rng.uniform(0, 0.1):.3f}"]
    if pick():
        flags += ["--late", f"{rng.randint(1, max(1, n_robots // 3))}@{rng.randint(3, steps // 2)}"]
    if pick():
        crash_step = rng.randint(3, steps - 5)
        flags += ["--crash", f"{rng.randrange(n_robots)}@{crash_step}"]
        if pick():
            flags += ["--restart", str(rng.randint(crash_step + 1, steps - 2))]
    if pick():
        start = rng.randint(3, steps - 5)
        flags += ["--pause", f"{rng.randrange(n_robots)}@{start}-{min(steps - 1, start + rng.randint(2, 20))}"]
    if rng.random() < 0.1:
        flags += ["--kill-world", str(rng.randint(5, steps - 3))]
    return flags


@dataclass
class RunResult:
    seed: int
    flags: list[str]
    exit_code: int
    steps: int = 0
    faults: Counter = field(default_factory=Counter)
    stale: int = 0
    violations: Counter = field(default_factory=Counter)
    problem: str = ""          # why the run could not be judged, if so
    host: str = ""             # where it ran, and the workers it was lost with (on a cluster)
    lost_on: list[str] = field(default_factory=list)

    @property
    def failed(self) -> bool:
        return bool(self.violations) or bool(self.problem)


def run_one(scenario: Path, seed: int, steps: int, dt_s: float, record: Path,
            timeout_s: float, secure: bool = False) -> RunResult:
    n = load_scenario(scenario).robots.count
    flags = random_fault_flags(seed, n, steps, dt_s)
    # this run's keys, and how to find its processes ("e": seed 5's is no part of seed 50's)
    prefix = f"faults{os.getpid()}s{seed}e"
    cmd = [sys.executable, "-m", "quietswarm.cli", "run", str(scenario), "--seed", str(seed),
           "--steps", str(steps), "--dt", str(dt_s), "--record", str(record), "--quiet",
           "--prefix", prefix, *flags, *(["--secure"] if secure else [])]
    try:
        done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              stdin=subprocess.DEVNULL, timeout=timeout_s)
        code, err = done.returncode, done.stderr.decode("utf-8", "replace")
    except subprocess.TimeoutExpired:
        return RunResult(seed, flags, -1, problem=f"timed out after {timeout_s:g} s")
    result = RunResult(seed, flags, code)
    leftover = _leftover_processes(prefix)
    if leftover:
        result.problem = f"{leftover} process(es) of the run outlived it (killed now)"
        return result
    killed = "--kill-world" in flags
    try:
        rec = read_record(record)
    except RecordError as exc:
        result.problem = f"unreadable record: {exc}"
        return result
    result.steps = len(rec.steps) - 1
    result.faults = Counter(e["kind"] for e in rec.events.get("fault", []))
    result.stale = (rec.summary or {}).get("commands_stale", 0)
    report = check_record(rec, require_all_joined=False)
    result.violations = Counter({k: v for k, v in report.counts.items() if k in INVARIANTS})
    if killed:
        kill_step = int(flags[flags.index("--kill-world") + 1])
        if rec.summary is not None or result.steps != min(kill_step, steps):
            result.problem = f"killed world: record ends at step {result.steps}, expected {kill_step} and no summary"
    elif code != 0 or rec.summary is None:
        result.problem = f"exit status {code}: {err.strip().splitlines()[-1] if err.strip() else ''}"
    return result


def _leftover_processes(prefix: str, grace_s: float = 10.0) -> int:
    """How many processes of the run with this key prefix are still there after ``grace_s``
    (robots leave on their own within a second or two); any found are SIGKILLed."""
    deadline = time.monotonic() + grace_s
    while (pids := processes_mentioning(prefix)) and time.monotonic() < deadline:
        time.sleep(0.1)
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return len(pids)


def replay_command(scenario: Path, r: RunResult, steps: int, dt_s: float, secure: bool = False) -> str:
    return shlex.join(["swarm", "run", str(scenario), "--seed", str(r.seed), "--steps", str(steps),
                       "--dt", str(dt_s), *r.flags, *(["--secure"] if secure else [])])


@dataclass(frozen=True)
class CampaignJob:
    """One run of a campaign, as sent to wherever it runs (the scenario's text goes with it)."""
    scenario: str
    scenario_text: str
    seed: int
    steps: int
    dt_s: float
    timeout_s: float
    secure: bool = False


def campaign_run(job: CampaignJob) -> tuple[RunResult, bytes]:
    """One run in a folder of its own; its result and its record's bytes (b"" if none)."""
    with tempfile.TemporaryDirectory(prefix="swarm-faults-run-") as tmp:
        scenario = Path(job.scenario)
        if not (scenario.is_file() and scenario.read_text() == job.scenario_text):
            scenario = Path(tmp) / scenario.name        # another host: the caller's scenario, written here
            scenario.write_text(job.scenario_text)
        record = Path(tmp) / f"run-{job.seed}.qsrec"
        result = run_one(scenario, job.seed, job.steps, job.dt_s, record, job.timeout_s, job.secure)
        return result, record.read_bytes() if record.exists() else b""


def run_campaign(scenario: Path, runs: int, seed: int, steps: int, dt_s: float,
                 out_dir: Path | None = None, timeout_s: float = 120.0, echo=print,
                 secure: bool = False, executor=None) -> list[RunResult]:
    """`secure`: every run on the locked bus, with material made for it (swarm run --secure).
    `executor` (quietswarm.cluster): where the runs go; here, one after another, without it.
    The results come in seed order wherever the runs went; on a cluster each names its host."""
    from quietswarm.cluster.executor import Sequential
    executor = executor or Sequential()
    text = Path(scenario).read_text(encoding="utf-8")
    jobs = [CampaignJob(str(scenario), text, seed + i, steps, dt_s, timeout_s, secure) for i in range(runs)]
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    results: dict[int, RunResult] = {}
    for done in executor.run(campaign_run, jobs, failed=lambda v: v[0].failed):
        r, record = done.value
        r.host, r.lost_on = done.host, done.lost_on
        results[done.index] = r
        if out_dir is not None and record:
            (out_dir / f"run-{r.seed}.qsrec").write_bytes(record)
        status = "FAIL" if r.failed else "ok"
        where = ""
        if executor.distributed:
            where = f"  host {r.host}" + (f"  retried (lost on {', '.join(r.lost_on)})" if r.lost_on else "")
        echo(f"run {done.index + 1:4d}/{runs}  seed {r.seed:6d}  steps {r.steps:4d}  "
             f"faults {sum(r.faults.values()):5d}  stale {r.stale:4d}  "
             f"violations {sum(r.violations.values()):3d}  {status}{where}")
        if r.failed:
            echo(f"    {r.problem or dict(r.violations)}\n"
                 f"    replay: {replay_command(scenario, r, steps, dt_s, secure)}")
    return [results[i] for i in range(runs)]


def format_placement(results: list[RunResult]) -> str:
    """Where the runs went (a cluster's campaign): runs per host, and every run retried."""
    hosts = Counter(r.host for r in results)
    lines = ["runs per host: " + ", ".join(f"{h} {n}" for h, n in sorted(hosts.items()))]
    retried = [r for r in results if r.lost_on]
    lines.append(f"{len(retried)} runs retried" + (":" if retried else ""))
    lines += [f"    seed {r.seed}: lost on {', '.join(r.lost_on)}; done on {r.host}" for r in retried]
    return "\n".join(lines)


def format_table(results: list[RunResult]) -> str:
    faults: Counter[str] = Counter()
    violations: Counter[str] = Counter()
    for r in results:
        faults.update(r.faults)
        violations.update(r.violations)
    failed = [r for r in results if r.failed]
    lines = [f"{len(results)} runs, {sum(r.steps for r in results)} steps, "
             f"{sum(r.stale for r in results)} commands refused as stale, {len(failed)} failed runs",
             "", "| fault | injected |", "| --- | ---: |"]
    lines += [f"| {k} | {v} |" for k, v in sorted(faults.items())]
    lines += ["", "| invariant | violations |", "| --- | ---: |"]
    lines += [f"| {k} | {violations.get(k, 0)} |" for k in INVARIANTS]
    if failed:
        lines += ["", "failing seeds: " + ", ".join(str(r.seed) for r in failed)]
    return "\n".join(lines)
