"""A Dask scheduler and workers as processes of our own (the hand-started cluster of the tests,
of `make demo-cluster` and of docs/cluster.md): their command lines, and waiting for them."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from quietswarm.cluster.executor import RESOURCE

DASK = [sys.executable, "-m", "dask"]


def scheduler_argv(host: str, port: int) -> list[str]:
    """A scheduler on host:port, without a dashboard (nothing else listens)."""
    return [*DASK, "scheduler", "--host", host, "--port", str(port), "--no-dashboard", "--no-show"]


def worker_argv(scheduler: str, name: str, host: str = "127.0.0.1", resource: bool = True,
                preload: Path | None = None) -> list[str]:
    """A worker that holds one run (``swarm=1``, one thread); without ``resource`` it holds none."""
    argv = [*DASK, "worker", scheduler, "--name", name, "--host", host, "--nthreads", "1",
            "--nworkers", "1", "--no-dashboard"]
    if resource:
        argv += ["--resources", f"{RESOURCE}=1"]
    if preload is not None:
        argv += ["--preload", str(preload)]
    return argv


def wait_for_workers(scheduler: str, count: int, timeout_s: float = 60.0) -> None:
    """Until ``count`` workers have joined the scheduler (TimeoutError past ``timeout_s``)."""
    from distributed import Client
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            with Client(scheduler, timeout=5) as client:
                client.wait_for_workers(count, timeout=max(1.0, deadline - time.monotonic()))
                return
        except OSError:         # the scheduler is not listening yet
            if time.monotonic() > deadline:
                raise TimeoutError(f"no scheduler with {count} workers at {scheduler} "
                                   f"within {timeout_s:g} s") from None
            time.sleep(0.5)
