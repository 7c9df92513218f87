"""The record as the world's loop writes it: one `step` entry a period (and its `timing`), the
events that Zenoh threads queue (joins, leaves, faults), and what the summary takes from the
record: the fault events written, the links seen, when the leader reached its goal.

Zenoh threads only put events on the queue; every write happens on the loop's thread, in order.
"""

from __future__ import annotations

import queue
import time
from collections import Counter
from pathlib import Path
from collections.abc import Callable

import numpy as np

from swarm_contract.record import RecordWriter
from world_server.period_timing import PeriodTiming


class RunLog:
    def __init__(self, now: Callable[[], float]):
        self.now = now
        self.events: queue.SimpleQueue[dict] = queue.SimpleQueue()   # from any thread
        self.faults: Counter[str] = Counter()       # fault events written, by kind
        self.links_seen: list[int] = []
        self.leader_reached_step: int | None = None
        self.last_step = -1
        self.writer: RecordWriter | None = None
        self.on_event: Callable[[dict], None] | None = None     # each event as written (the live state)

    def open(self, path: Path, header: dict) -> None:
        """Create the record: the file, once it exists, starts with its header."""
        self.writer = RecordWriter(path)
        self.writer.write(header)

    def drain(self) -> None:
        """Write the queued events, in the order they came."""
        while True:
            try:
                event = self.events.get_nowait()
            except queue.Empty:
                return
            if event.get("type") == "fault":
                self.faults[event["kind"]] += 1
            self._write(event)
            if self.on_event is not None:
                self.on_event(event)

    def step(self, k: int, positions: np.ndarray, applied: np.ndarray, pairs: np.ndarray,
             timing: PeriodTiming | None, moves: np.ndarray | None, leader_at_end: bool) -> None:
        """Step k's entry (after the events before it) and, past step 0, its timing entry.
        `moves`: free running only, how many times each body moved since the last step."""
        started = time.perf_counter()
        self.drain()
        self.links_seen.append(len(pairs))
        if self.leader_reached_step is None and leader_at_end:
            self.leader_reached_step = k
        self.last_step = k
        entry: dict = {"type": "step", "step": k, "t": self.now(), "positions": positions.tolist(),
                 "applied": applied.tolist(), "links": pairs.tolist()}
        if moves is not None:
            entry["moves"] = moves.tolist()     # free running: a body may move 0, 1, 2... times
        self._write(entry)
        if timing is not None:
            self._write(timing.entry(k, time.perf_counter() - started))

    def write(self, entry: dict) -> None:
        self._write(entry)

    def _write(self, entry: dict) -> None:
        if self.writer is None:
            raise RuntimeError("the record is not open")
        self.writer.write(entry)

    def close(self) -> None:
        if self.writer is not None and not self.writer.closed:
            self.writer.close()
