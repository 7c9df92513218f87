"""Benchmarks of quietswarm: world tick, bare Zenoh floor, per-process memory.

Each module runs as ``python -m benchmarks.NAME`` and prints a table; each also has a
``rows(...)`` function returning the measured rows as dicts (for ``make bench``).

    python -m benchmarks.tick         # sensing + motion per world tick, vectorised vs loop
    python -m benchmarks.bare_floor   # N client processes answering N private messages per period
    python -m benchmarks.memory       # USS / RSS of a bare client and of a robot process
"""
