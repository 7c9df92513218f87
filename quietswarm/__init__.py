"""quietswarm: the tools on top of the swarm (the `swarm` CLI, the supervisor, campaigns, the
analysis of records) and its Python API:

    load_record(path)        a recorded run as arrays (quietswarm.analysis.run_data.RunData)
    run_scenario(path, ...)  run a scenario with real robot processes (as `swarm run`) -> RunData
    simulate(scenario)       the in-process reference run (no bus, no clock)
    load_scenario(path)      a scenario file, checked (swarm_contract.scenario)
    check_record(record)     the invariant checker (quietswarm.analysis.invariants)

The names load on first use: importing the package loads nothing else (a robot process that
imports robot_agent never pays for numpy or matplotlib through it).
"""

from __future__ import annotations

import importlib

_API = {
    "load_record": "quietswarm.analysis.run_data",
    "RunData": "quietswarm.analysis.run_data",
    "run_scenario": "quietswarm.scenario_run",
    "RunFailed": "quietswarm.scenario_run",
    "simulate": "quietswarm.simulation",
    "load_scenario": "swarm_contract.scenario",
    "check_record": "quietswarm.analysis.invariants",
}
__all__ = sorted(_API)


def __getattr__(name: str):
    if name not in _API:
        raise AttributeError(f"module 'quietswarm' has no attribute {name!r}")
    return getattr(importlib.import_module(_API[name]), name)


def __dir__() -> list[str]:
    return __all__
