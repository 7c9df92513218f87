"""The two ways to run many jobs: Sequential (here, one after another: the default) and Dask
(one run per worker holding the resource ``swarm=1``), both yielding a Done per job."""

from __future__ import annotations

import argparse
import socket
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from typing import Any

from quietswarm.cluster.facts import (STARTS, TaskOutcome, VersionMismatch, quietswarm_version, run_task, warm_up,
                                     worker_facts)
from swarm_contract.errors import BadInput

RESOURCE = "swarm"
CONNECT_TIMEOUT_S = 5.0
WORKER_HINT = f"dask worker ADDRESS --resources {RESOURCE}=1 --nthreads 1"


class SchedulerUnreachable(ConnectionError):
    """No Dask scheduler answered at the address given."""


class NoSwarmWorker(BadInput):
    """The scheduler has no worker that holds the resource every run asks for."""


@dataclass
class Done:
    index: int              # the job's place in the list given
    value: Any
    host: str               # where it ran (the worker's hostname)
    lost_on: list[str] = field(default_factory=list)    # workers it was lost with, in order
    started: float = 0.0    # on the worker's clock (time.time())
    ended: float = 0.0
    received: float = 0.0   # on the caller's clock


class Sequential:
    """Every job here, one after another, in this process (today's behaviour)."""
    distributed = False

    def __enter__(self) -> Sequential:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def run(self, fn: Callable[[Any], Any], jobs: Sequence[Any],
            failed: Callable[[Any], bool] = lambda v: False) -> Iterator[Done]:
        host = socket.gethostname()
        for i, job in enumerate(jobs):
            started = time.time()
            value = fn(job)
            ended = time.time()
            yield Done(i, value, host, [], started, ended, ended)


class DaskExecutor:
    """Jobs on a Dask cluster: a scheduler's address, or a LocalCluster of ``local_workers``."""
    distributed = True

    def __init__(self, address: str | None = None, local_workers: int | None = None,
                 connect_timeout_s: float = CONNECT_TIMEOUT_S, progress_to=sys.stderr, label: str = "swarm"):
        self.address, self.local_workers, self.connect_timeout_s = address, local_workers, connect_timeout_s
        self.progress_to, self.label = progress_to, label
        self.cluster: Any = None
        self.client: Any = None
        self.workers: dict[str, str] = {}       # address -> "host (address)"
        self._tag = ""                          # the keys of the campaign running
        self.warm_up_s = 0.0                    # importing the runs' module on every worker
        self._lock = threading.Lock()           # `seen` and `workers`, shared with the client's thread

    # ------------------------------------------------------------ connecting and checking
    def __enter__(self) -> DaskExecutor:
        from distributed import Client, LocalCluster
        try:
            if self.local_workers is not None:
                # fresh worker processes (spawned, never forked), one thread and one run each
                self.cluster = LocalCluster(n_workers=self.local_workers, threads_per_worker=1,
                                            resources={RESOURCE: 1}, processes=True, dashboard_address=None)
                self.address = self.cluster.scheduler_address
            try:
                self.client = Client(self.address, timeout=self.connect_timeout_s)
            except (OSError, TimeoutError) as exc:
                raise SchedulerUnreachable(f"no Dask scheduler answered at {self.address} within "
                                           f"{self.connect_timeout_s:g} s ({_first_line(exc)})") from None
            except Exception as exc:    # a bad address, or a peer that is no Dask scheduler
                raise SchedulerUnreachable(f"no Dask scheduler at {self.address} "
                                           f"({type(exc).__name__}: {_first_line(exc)})") from None
            self._check_workers()
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        if self.client is not None:
            self.client.close(timeout=10)
            self.client = None
        if self.cluster is not None:
            self.cluster.close(timeout=20)
            self.cluster = None

    def _swarm_workers(self) -> dict[str, dict]:
        info = self.client.scheduler_info(n_workers=-1)["workers"]
        return {a: w for a, w in info.items() if (w.get("resources") or {}).get(RESOURCE, 0) >= 1}

    def _check_workers(self) -> None:
        """Refused at once: no worker with the resource; a worker with another quietswarm."""
        holders = self._swarm_workers()
        if not holders:
            count = len(self.client.scheduler_info(n_workers=-1)["workers"])
            raise NoSwarmWorker(f"the Dask scheduler at {self.address} has {count} worker(s), none holding the "
                                f"resource {RESOURCE} (start them as: {WORKER_HINT})")
        mine = quietswarm_version()
        facts = self.client.run(worker_facts, workers=list(holders), on_error="return")
        for address, fact in sorted(facts.items()):
            if isinstance(fact, BaseException):
                raise BadInput(f"worker {address} cannot run quietswarm ({type(fact).__name__}: {fact})")
            if fact["version"] != mine:
                raise VersionMismatch(f"worker {fact['host']} ({address}) runs quietswarm {fact['version']}, "
                               f"this caller {mine}: install the same tree on every worker")
            self.workers[address] = f"{fact['host']} ({address})"

    def _name(self, address: str) -> str:
        return self.workers.get(address, address)

    # ------------------------------------------------------------ running
    def run(self, fn: Callable[[Any], Any], jobs: Sequence[Any],
            failed: Callable[[Any], bool] = lambda v: False) -> Iterator[Done]:
        """Every job as a task asking for ``swarm=1``; Done as each arrives (in any order).
        Runs are handed out as workers free up, as many at once as the workers hold: Dask would
        queue restricted tasks on busy workers ahead of time, where a free worker cannot take
        them. A task that raises ends the whole: its error is raised here, the rest cancelled."""
        from distributed import as_completed
        mine, tag = quietswarm_version(), uuid.uuid4().hex[:8]
        self._tag = f"{getattr(fn, '__name__', 'run')}-{tag}-"
        warming = time.monotonic()
        self.client.run(warm_up, fn.__module__, workers=list(self._swarm_workers()))
        self.warm_up_s = time.monotonic() - warming
        seen: dict[Any, list[str]] = {}     # key -> the workers its run started on, in order
        self.client.subscribe_topic(STARTS, lambda event: self._started(event[1], seen))
        waiting = list(enumerate(jobs))[::-1]
        index: dict[Any, int] = {}
        handed: dict[Any, float] = {}       # key -> when it was handed out (time.time())
        in_flight = as_completed()
        futures = []

        def hand_out() -> None:
            room = max(1, self._slots()) - in_flight.count()
            while waiting and room > 0:
                i, job = waiting.pop()
                future = self.client.submit(run_task, fn, job, mine, key=f"{self._tag}{i}",
                                            resources={RESOURCE: 1}, pure=False, retries=0)
                index[future.key], handed[future.key] = i, time.time()
                futures.append(future)
                in_flight.add(future)
                room -= 1

        progress = Progress(len(jobs), self.label, self.progress_to)
        ends: dict[str, list[float]] = {}     # worker address -> its runs' ends
        overheads: list[float] = []
        try:
            hand_out()
            for future in in_flight:
                outcome: TaskOutcome = future.result()      # a task's own error is raised here
                received = time.time()
                hand_out()          # the freed worker's next run, before this one is looked at
                holder = next(iter(self.client.who_has([future]).get(future.key, ())), None)
                future.release()
                with self._lock:
                    lost = [self._name(a) for a in dict.fromkeys(seen.get(future.key, [])) if a != holder]
                done = Done(index[future.key], outcome.value, outcome.host, lost, outcome.started,
                            outcome.ended, received)
                if not lost and holder is not None:
                    overheads.append(_overhead(done, ends.setdefault(holder, []), handed[future.key]))
                progress.update(failed(done.value), bool(lost))
                yield done
            progress.finish(overheads, self.warm_up_s)
        finally:
            self.client.unsubscribe_topic(STARTS)
            for future in futures:
                if not future.done():
                    future.cancel()

    def _slots(self) -> int:
        """Runs the workers hold at once now (the sum of their ``swarm`` resource)."""
        return int(sum(w["resources"][RESOURCE] for w in self._swarm_workers().values()))

    def _started(self, msg: dict, seen: dict[Any, list[str]]) -> None:
        """A run started on a worker (facts.STARTS, in the client's thread)."""
        with self._lock:
            if str(msg.get("key", "")).startswith(self._tag):     # this campaign's
                seen.setdefault(msg["key"], []).append(msg["worker"])
                self.workers.setdefault(msg["worker"], f"{msg['host']} ({msg['worker']})")


def _overhead(done: Done, worker_ends: list[float], handed: float) -> float:
    """The scheduler's share of one run: from its worker being free (its previous run ended) or
    the run being handed out, whichever is later, to the run starting there, and from its end to
    its result here.
    Measured on the hosts' clocks, so it holds where they agree (NTP: a few ms; one machine here)."""
    free = max([t for t in worker_ends if t <= done.started], default=handed)
    worker_ends.append(done.ended)
    return max(0.0, done.started - max(free, handed)) + max(0.0, done.received - done.ended)


def _first_line(exc: BaseException, limit: int = 160) -> str:
    text = str(exc).strip()
    return (text.splitlines()[0][:limit] if text else type(exc).__name__)


class Progress:
    """One line on stderr per run done: done, failed, retried, and the time left at this pace."""

    def __init__(self, total: int, label: str, out=sys.stderr):
        self.total, self.label, self.out = total, label, out
        self.done = self.failed = self.retried = 0
        self.t0 = time.monotonic()

    def update(self, failed: bool, retried: bool) -> None:
        self.done += 1
        self.failed += failed
        self.retried += retried
        if self.out is None:
            return
        elapsed = time.monotonic() - self.t0
        left = elapsed / self.done * (self.total - self.done)
        print(f"{self.label}: {self.done}/{self.total} done, {self.failed} failed, {self.retried} retried, "
              f"about {left:.0f} s left", file=self.out, flush=True)


    def finish(self, overheads: list[float], warm_up_s: float) -> None:
        if self.out is not None and overheads:
            print(f"{self.label}: scheduler overhead per run {sum(overheads) / len(overheads):.3f} s mean, "
                  f"{max(overheads):.3f} s max ({len(overheads)} runs not retried; workers warmed up in "
                  f"{warm_up_s:.1f} s; wall {time.monotonic() - self.t0:.1f} s)", file=self.out, flush=True)


def add_cluster_arguments(parser: argparse.ArgumentParser) -> None:
    """--cluster and --local-workers, for every tool that runs many runs."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--cluster", metavar="tcp://HOST:8786",
                       help=f"run on this Dask scheduler's workers, one run each (workers: {WORKER_HINT})")
    where.add_argument("--local-workers", type=int, metavar="N",
                       help="run on a Dask LocalCluster of N workers on this machine")


def open_executor(address: str | None = None, local_workers: int | None = None,
                  label: str = "swarm") -> AbstractContextManager[Sequential | DaskExecutor]:
    """Sequential without either; refuses --local-workers below 1."""
    if local_workers is not None and local_workers < 1:
        raise BadInput(f"--local-workers must be at least 1, got {local_workers}")
    if address is None and local_workers is None:
        return Sequential()
    return DaskExecutor(address, local_workers, label=label)
