"""A diagnosis for long runs: where a robot's Python memory goes, on request.

With QUIETSWARM_TRACEMALLOC=DIR in its environment, a robot traces its Python allocations
(tracemalloc, 10 frames) from its start, and on SIGUSR2 writes the 25 allocation sites that
hold the most memory to DIR/robot-<pid>.txt, and what a full gc.collect() then frees. Why: in the hour-long soak (benchmarks.soak) the
robots' private memory grew in pymalloc's pools, which a robot answering the same scans
in-process does not show (docs/performance.md, "Soak"). Tracing slows every allocation: for a
diagnosis, never for figures.
"""

from __future__ import annotations

import os
import signal

ENV = "QUIETSWARM_TRACEMALLOC"


def trace_on_request() -> None:
    folder = os.environ.get(ENV)
    if not folder:
        return
    import tracemalloc     # only here: it imports pickle and linecache, which robots never need
    tracemalloc.start(10)

    def dump(_signum, _frame) -> None:
        import gc
        stats = tracemalloc.take_snapshot().statistics("traceback")[:25]
        current, peak = tracemalloc.get_traced_memory()
        found = gc.collect()        # is what grew garbage in cycles, or held?
        after, _ = tracemalloc.get_traced_memory()
        with open(os.path.join(folder, f"robot-{os.getpid()}.txt"), "w") as f:
            f.write(f"traced now {current} B, peak {peak} B; after gc.collect() {after} B "
                    f"({found} unreachable objects; gc counts {gc.get_count()})\n")
            for stat in stats:
                f.write(f"\n{stat}\n" + "\n".join(stat.traceback.format()) + "\n")

    signal.signal(signal.SIGUSR2, dump)
