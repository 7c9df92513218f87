"""The record's first entry: everything an outside tool needs to read the run without the
scenario file (docs/record-format.md lists the fields)."""

from __future__ import annotations

import socket
import time

import numpy as np

from swarm_contract.record import FORMAT, VERSION
from swarm_contract.scenario import Scenario


def record_header(scenario: Scenario, positions: np.ndarray, world_pid: int, mode: str,
                  answer_window: float, host_stalls: dict | None = None, clock_s: float = 0.0) -> dict:
    """`answer_window`: the one the world keeps (0 in lockstep and free running);
    `host_stalls`: what the world does with the host's stalls (HostStalls.header); `clock_s`:
    the world's clock now (the record's `t`)."""
    s = scenario.sensing
    now = time.time()
    return {
        "type": "header", "format": FORMAT, "version": VERSION,
        "scenario": scenario.to_dict(),
        "n_robots": scenario.robots.count, "leader": scenario.robots.leader,
        "dim": scenario.dim, "dt": scenario.run.dt_s, "steps": scenario.run.steps,
        "seed": scenario.run.seed, "mode": mode,
        "dmax": s.dmax, "range_error": s.range_error, "dm": s.dm,
        "angle_error_deg": s.angle_error_deg, "robot_diameter": s.robot_diameter,
        "occlusion": s.occlusion, "fix_error": s.fix_error,
        "walls": [[list(a), list(b)] for a, b in scenario.walls],
        "leader_path": [list(p) for p in scenario.leader_path.waypoints],
        "leader_tolerance": scenario.leader_path.tolerance,
        "initial_positions": positions.tolist(),
        "timing": {"mode": scenario.timing.mode, "drift": scenario.timing.drift,
                   "phase": scenario.timing.phase, "jitter": scenario.timing.jitter,
                   "answer_window": answer_window,
                   **(host_stalls or {"host_stalls": "off", "stall_watch": None})},
        # A pid is unique on one host only: robots in containers or on other machines may
        # have the world's pid, so the check compares (host, pid).
        "world_pid": world_pid, "world_host": socket.gethostname(), "started_at": now,
        # Places what was seen outside the world (a fault a deployment tool made, a log line
        # with a wall-clock time) on the record's clock: t = unix time - t_zero_unix.
        "t_zero_unix": now - clock_s,
    }
