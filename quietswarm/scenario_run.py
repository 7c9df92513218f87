"""Running a scenario from Python: ``quietswarm.run_scenario(path, ...)``.

The run is `swarm run` itself, in a child process: its world (the Zenoh router) and its robot
processes, the record written, then read back as arrays. A child, not this process: the world
takes over SIGTERM and opens a router, and a notebook that forks later must hold no Zenoh
session or thread of its own.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from quietswarm.analysis.run_data import RunData, load_record
from swarm_contract.scenario import load_scenario


class RunFailed(RuntimeError):
    """`swarm run` ended with an error; the message holds its last words."""


def run_scenario(scenario: str | Path, record: str | Path | None = None, *, lockstep: bool = False,
                 steps: int | None = None, dt_s: float | None = None, seed: int | None = None,
                 robots: int | None = None, flags: list[str] | tuple[str, ...] = (),
                 timeout_s: float | None = None) -> RunData:
    """Run `scenario` with real robot processes and return its record as arrays.

    `record`: where to write it (default runs/<scenario name>.qsrec, as `swarm run`); `flags`:
    any further `swarm run` flags, e.g. ["--drop-scan", "0.1", "--free-running"]."""
    scenario = Path(scenario)
    if record is None:
        record = Path("runs") / f"{load_scenario(scenario).name}.qsrec"
    argv = [sys.executable, "-m", "quietswarm.cli", "run", str(scenario), "--record", str(record),
            "--quiet", *(["--lockstep"] if lockstep else [])]
    for flag, value in (("--steps", steps), ("--dt", dt_s), ("--seed", seed), ("--robots", robots)):
        if value is not None:
            argv += [flag, str(value)]
    done = subprocess.run([*argv, *flags], stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=timeout_s)
    if done.returncode != 0:
        said = (done.stderr.strip() or done.stdout.strip()).splitlines()
        raise RunFailed(f"swarm run {scenario} ended with status {done.returncode}: "
                        f"{said[-1] if said else 'no output'}")
    return load_record(record)
