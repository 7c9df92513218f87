"""An in-process reference run: the world core and one Controller per slot, no bus, no clock.

It is what a lockstep run over Zenoh must reproduce step for step (tests compare the two), and a
quick way to tune a scenario before spending real processes on it. It shares every piece of
logic with the distributed run: ``WorldCore`` for ground truth, ``Controller`` for the robots, and
the same wire encoding of scans and commands (so float rounding is the same too).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from robot_agent.controller import Controller
from swarm_contract.scenario import Scenario
from swarm_contract.wire import (Command, decode_command, decode_scan, encode_command, pack_scan)
from world_server.ground_truth import WorldCore


@dataclass
class SimulationResult:
    positions: np.ndarray       # (steps + 1, n, dim)
    link_counts: np.ndarray     # (steps + 1,)
    pairs: list[np.ndarray]     # per step, (m, 2)
    leader_reached_step: int | None
    cost_names: list[list[str]] | None = None   # per step k >= 1, each slot's cost in force
    #                                             when it answered scan k - 1 (the leader: "")


def _scan_bytes(obs, slot: int, seq: int) -> bytes:
    """Scan `seq` for `slot` as the world puts it on the wire (world_server/scan_publishers.py)."""
    return pack_scan(slot, seq, 0.0, obs.scans[slot].tolist(), obs.fixes[slot].tolist(),
                     None if obs.ranges is None else obs.ranges[slot].tobytes())


def simulate(scenario: Scenario, steps: int | None = None,
             stop: Callable[[int, np.ndarray, np.ndarray], bool] | None = None) -> SimulationResult:
    """Run ``steps`` periods (the scenario's by default). ``stop(k, positions, pairs)``, asked
    after every step k with that step's ground truth, may end the run early (a study that has
    measured all it needs); the result then holds steps 0..k."""
    steps = scenario.run.steps if steps is None else steps
    core = WorldCore(scenario)
    controllers = [Controller(scenario.robot_params(slot)) for slot in range(core.n)]
    dim = scenario.dim
    walls = scenario.wall_spec()
    history, pairs, reached, names = [core.positions.copy()], [], None, []
    obs = core.observe()
    pairs.append(obs.pairs)
    for k in range(1, steps + 1):
        moves = np.zeros_like(core.positions)
        for slot, controller in enumerate(controllers):
            step = controller.decide(decode_scan(_scan_bytes(obs, slot, k - 1), dim, walls))
            cmd = decode_command(encode_command(Command(slot, 0, k - 1, step)), dim)
            moves[slot] = cmd.step
        names.append(["" if b.is_leader else b.cost_name for b in controllers])
        core.move(moves)
        obs = core.observe()
        history.append(core.positions.copy())
        pairs.append(obs.pairs)
        if reached is None and core.leader_at_end():
            reached = k
        if stop is not None and stop(k, core.positions, obs.pairs):
            break
    return SimulationResult(np.array(history), np.array([len(p) for p in pairs]), pairs, reached,
                            names)
