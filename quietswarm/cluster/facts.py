"""What runs on a worker: its facts (quietswarm's version, its host), checked before the first
run, and the wrapper every run goes through there (the version again, for a worker that joined
later; the run's host and its start and end on the worker's clock)."""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.util
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

from swarm_contract.errors import BadInput

PACKAGES = ("swarm_contract", "swarm_runtime", "robot_agent", "world_server", "quietswarm")


class VersionMismatch(BadInput):
    """A worker runs another quietswarm than the caller: its runs would not be the caller's."""


@functools.cache
def quietswarm_version() -> str:
    """The package's version and a digest of its Python source: two trees that differ by one
    line run different code, whatever their version number says (0.1.0+1a2b3c4d5e)."""
    digest = hashlib.sha256()
    for package in PACKAGES:
        spec = importlib.util.find_spec(package)
        for base in (spec.submodule_search_locations or []) if spec else []:
            for path in sorted(Path(base).rglob("*.py")):
                digest.update(path.relative_to(base).as_posix().encode() + b"\0" + path.read_bytes())
    return f"{metadata.version('quietswarm')}+{digest.hexdigest()[:10]}"


def worker_facts() -> dict[str, str]:
    return {"version": quietswarm_version(), "host": socket.gethostname()}


def warm_up(module: str) -> None:
    """Import a run's module ahead of the first run (numpy and the checker: a second or two,
    once per worker), so that no run's own time holds it."""
    importlib.import_module(module)


@dataclass(frozen=True)
class TaskOutcome:
    value: Any
    host: str
    started: float      # the worker's time.time(): the scheduler's share of a run is measured
    ended: float        # from these and the caller's clock (docs/cluster.md)


STARTS = "quietswarm-run-start"     # the event topic: a run started here (the caller sees retries)


def _announce_start() -> None:
    """Tell the caller, through the scheduler, that this run starts on this worker: a run that
    starts on two workers was lost with the first (a task queued on a worker that dies was not)."""
    from distributed import get_worker
    try:
        worker = get_worker()
    except ValueError:      # not on a worker
        return
    worker.log_event(STARTS, {"key": worker.get_current_task(), "worker": worker.address,
                              "host": socket.gethostname()})


def run_task(fn: Callable[[Any], Any], job: Any, expected_version: str) -> TaskOutcome:
    """One run on a worker; refused if this worker's quietswarm is not the caller's."""
    mine = quietswarm_version()
    if mine != expected_version:
        raise VersionMismatch(f"worker {socket.gethostname()} runs quietswarm {mine}, "
                              f"the caller {expected_version}")
    _announce_start()
    started = time.time()
    value = fn(job)
    return TaskOutcome(value, socket.gethostname(), started, time.time())
