"""An in-process reference run: the world core and one Brain per slot, no bus, no clock.

It is what a lockstep run over Zenoh must reproduce step for step (tests compare the two), and a
quick way to tune a scenario before spending real processes on it. It shares every piece of
logic with the distributed run: ``WorldCore`` for ground truth, ``Brain`` for the robots, and
the same wire encoding of scans and commands (so float rounding is the same too).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot_agent.brain import Brain
from swarm_contract.scenario import Scenario
from swarm_contract.wire import Command, Scan, decode_command, decode_scan, encode_command, encode_scan
from world_server.core import WorldCore


@dataclass
class SimulationResult:
    positions: np.ndarray       # (steps + 1, n, dim)
    link_counts: np.ndarray     # (steps + 1,)
    pairs: list[np.ndarray]     # per step, (m, 2)
    leader_reached_step: int | None


def simulate(scenario: Scenario, steps: int | None = None) -> SimulationResult:
    steps = scenario.run.steps if steps is None else steps
    core = WorldCore(scenario)
    brains = [Brain(scenario.robot_params(slot)) for slot in range(core.n)]
    dim = scenario.dim
    history, pairs, reached = [core.positions.copy()], [], None
    obs = core.observe()
    pairs.append(obs.pairs)
    for k in range(1, steps + 1):
        moves = np.zeros_like(core.positions)
        for slot, brain in enumerate(brains):
            scan = Scan(slot, k - 1, 0.0, tuple(map(tuple, obs.scans[slot].tolist())),
                        tuple(obs.fixes[slot].tolist()))
            step = brain.decide(decode_scan(encode_scan(scan), dim))
            cmd = decode_command(encode_command(Command(slot, 0, k - 1, step)), dim)
            moves[slot] = cmd.step
        core.move(moves)
        obs = core.observe()
        history.append(core.positions.copy())
        pairs.append(obs.pairs)
        if reached is None and core.leader_at_end():
            reached = k
    return SimulationResult(np.array(history), np.array([len(p) for p in pairs]), pairs, reached)
