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
    zenoh_config.py  Zenoh flags into a config, sessions opened and closed one way
    drops.py         counting what is dropped, by kind
    hostclock.py     which processes share one monotonic clock
    parent_death.py  children that die with their parent

Importing this package imports none of its modules: a robot process loads only what it uses
(no numpy).
"""
