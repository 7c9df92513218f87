"""A diagnosis for long runs: where a robot's Python memory goes, on request.

With QUIETSWARM_MEMDUMP=DIR in its environment, a robot appends a census of its heap to
DIR/robot-<pid>.txt on SIGUSR2: its private memory, pymalloc's blocks in use, CPython's free
lists (freed objects kept for reuse, which pymalloc counts in use), the cyclic collector's
counts and collections per generation, and the tracked objects by type; on SIGUSR1 the same,
then what a full gc.collect() frees (a full collection also empties the free lists: ask for it
last). It costs nothing until a signal. With QUIETSWARM_TRACEMALLOC=DIR it also traces its
Python allocations (tracemalloc, 10 frames) from its start, and the dump adds the 25 sites that
hold the most; tracing slows every allocation: for a diagnosis, never for figures. Why: in the
hour-long soak (benchmarks.soak) the robots' private memory grew in pymalloc's pools
(docs/performance.md, "Robots' memory over an hour").
"""

from __future__ import annotations

import os
import signal
import sys

ENV = "QUIETSWARM_TRACEMALLOC"
CENSUS_ENV = "QUIETSWARM_MEMDUMP"


def uss_kb() -> int:
    total = 0
    with open("/proc/self/smaps_rollup") as f:
        for line in f:
            if line.startswith("Private_"):
                total += int(line.split()[1])
    return total


def free_lists() -> list[str]:
    """CPython's free lists (objects freed but kept for reuse: pymalloc counts them in use), from
    sys._debugmallocstats, which writes to file descriptor 2 only: it is sent to a file here."""
    import tempfile
    with tempfile.TemporaryFile("w+") as tmp:
        sys.stderr.flush()
        saved = os.dup(2)
        try:
            os.dup2(tmp.fileno(), 2)
            sys._debugmallocstats()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        tmp.seek(0)
        return [" ".join(line.split("=")[0].split()) for line in tmp if " free " in line and "Objects" in line]


def census(collect: bool) -> list[str]:
    """The heap's state now (and after a full collection, if `collect`): lines of text."""
    import gc
    from collections import Counter
    lines = [f"uss {uss_kb()} kB; pymalloc blocks {sys.getallocatedblocks()}; gc counts "
             f"{gc.get_count()}; frozen {gc.get_freeze_count()}; collections "
             f"{[s['collections'] for s in gc.get_stats()]}, collected "
             f"{[s['collected'] for s in gc.get_stats()]}"]
    lines.append("free lists: " + "; ".join(free_lists()))
    types = Counter(type(o).__qualname__ for o in gc.get_objects())
    lines.append(f"tracked objects {sum(types.values())}: " +
                 ", ".join(f"{name} {n}" for name, n in types.most_common(15)))
    if not collect:
        return lines
    found = gc.collect()
    lines.append(f"gc.collect() found {found} unreachable; then pymalloc blocks "
                 f"{sys.getallocatedblocks()}, tracked objects {len(gc.get_objects())}")
    return lines


def trace_on_request() -> None:
    folder = os.environ.get(ENV) or os.environ.get(CENSUS_ENV)
    if not folder:
        return
    tracing = bool(os.environ.get(ENV))
    if tracing:
        import tracemalloc     # only here: it imports pickle and linecache, which robots never need
        tracemalloc.start(10)

    def dump(signum, _frame) -> None:
        head = []
        if tracing:
            import tracemalloc
            stats = tracemalloc.take_snapshot().statistics("traceback")[:25]
            current, peak = tracemalloc.get_traced_memory()
            head.append(f"traced now {current} B, peak {peak} B")
        lines = head + census(collect=signum == signal.SIGUSR1)
        if tracing:
            lines.append(f"traced at the end {tracemalloc.get_traced_memory()[0]} B")
            for stat in stats:
                lines.append(f"\n{stat}\n" + "\n".join(stat.traceback.format()))
        with open(os.path.join(folder, f"robot-{os.getpid()}.txt"), "a") as f:
            f.write("\n".join(lines) + "\n\n")

    signal.signal(signal.SIGUSR2, dump)
    signal.signal(signal.SIGUSR1, dump)
