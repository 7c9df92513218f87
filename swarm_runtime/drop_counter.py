"""Counting what is dropped: every refused message is counted by kind, and logged once per kind
per interval so a flood of garbage cannot flood the log (or slow the loop that receives it)."""

from __future__ import annotations

import sys
import threading
import time
from collections import Counter
from typing import TextIO
from collections.abc import Callable


class DropCounter:
    def __init__(self, who: str, interval_s: float = 5.0, stream: TextIO | None = None,
                 now: Callable[[], float] = time.monotonic):
        self.who = who
        self.interval_s = interval_s
        self.stream = stream if stream is not None else sys.stderr
        self._now = now
        self._counts: Counter[str] = Counter()
        self._last_logged: dict[str, float] = {}
        self._lock = threading.Lock()

    def drop(self, kind: str, detail: str) -> None:
        with self._lock:
            self._counts[kind] += 1
            now = self._now()
            last = self._last_logged.get(kind)
            if last is not None and now - last < self.interval_s:
                return
            self._last_logged[kind] = now
            total = self._counts[kind]
        # One write per line: processes that share a pipe must not interleave halves of lines.
        self.stream.write(f"{self.who}: dropped a message ({kind}, {total} so far): {detail}\n")
        self.stream.flush()

    def counts(self) -> dict[str, int]:
        with self._lock:
            return dict(self._counts)

    def __getitem__(self, kind: str) -> int:
        with self._lock:
            return self._counts[kind]
