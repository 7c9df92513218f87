"""The contract a robot process and the world server share, and nothing else.

This is the bottom layer: it imports neither ``robot_agent``, ``world_server`` nor
``quietswarm``, and both nodes import only it and themselves. A reader learns what crosses the
bus by opening this package (docs/wire.md is the same contract for readers of other languages).

    keys.py          the Zenoh key expressions of a run, built here only
    wire.py          the messages (join, welcome, refusal, scan, command, stop): encode, decode
    specs.py         costs, switch plans, leader paths, clocks: shared by scenario files and the wire
    scenario.py      scenario files (TOML) into frozen dataclasses          (numpy: world side only)
    faults.py        the [faults] table and the seeded dice that inject them
    record.py        the run record's format: writer and reader             (numpy: world side only)
    state.py         the world's public state, once a period (docs/wire.md, section 12)
    mode_replay.py   which cost each robot is in, replayed from its switch plan
    clock_domain.py  which processes share one monotonic clock (the join's boot id)

How a process runs (Zenoh sessions and threads, dying with the parent, drop counting) is not
the contract: it is in ``swarm_runtime``, one layer up.

Importing this package imports none of its modules: a robot process loads only what it uses
(no numpy).
"""
