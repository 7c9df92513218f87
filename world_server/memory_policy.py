"""Keep the world's heap out of its own periods' way: freed memory stays mapped, so a tick does
not fault its scratch arrays back in, and the set-up's objects are frozen out of the cyclic
garbage collector.

A tick allocates and frees the same few megabytes of numpy scratch every period (the padded
neighbour lists, the cone test's blocks, the (n, n) visibility matrix). glibc hands any freed
block above its mmap threshold (128 KB at first) straight back to the kernel and trims the top of
the heap once enough is free, so the next tick takes those pages as fresh minor faults, a few
per cent of a tick at 1,000 robots. With big blocks served from the heap and the heap never
trimmed, the same pages are reused: no faults. The cost is that the world's heap stays at its
peak. What it saves today: `python -m benchmarks.tick` and docs/performance.md (figures move
with the machine, so they are not quoted here).

Elsewhere than glibc (musl, macOS) this is a no-op: the allocator keeps its own policy.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
# glibc refuses an mmap threshold above 32 MB on 64-bit (DEFAULT_MMAP_THRESHOLD_MAX); blocks
# larger than that (a 5,000-robot visibility matrix) still come and go by mmap.
_MMAP_THRESHOLD = 32 * 1024 * 1024
_TRIM_THRESHOLD = 2**31 - 1     # mallopt takes an int: never trim, in effect


def keep_freed_memory() -> bool:
    """Tell glibc's malloc to reuse freed blocks instead of returning them; True if it took."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c"))
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    took = [bool(mallopt(option, value)) for option, value in
            ((_M_MMAP_THRESHOLD, _MMAP_THRESHOLD), (_M_TRIM_THRESHOLD, _TRIM_THRESHOLD))]
    return all(took)


def freeze_setup_objects() -> None:
    """Collect once, then leave every object alive now out of later collections (gc.freeze).

    Called as a run starts: the modules, sessions and tables of the set-up live as long as the
    run, yet each full collection walked them all again, 28 ms of one period at 200 robots
    (measured with gc.callbacks), on the world's thread while robots waited for scans. Frozen,
    a full collection walks only what the run itself made.
    """
    gc.collect()
    gc.freeze()
