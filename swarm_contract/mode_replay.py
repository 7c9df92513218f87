"""Which cost (formation mode) each robot is in, replayed from its pre-loaded switch plan.

A robot does not say which cost it uses (no message carries it), and it switches on its own
noisy fix. What can be known from outside is what the plan gives on the robot's TRUE track:
switches fire in plan order, at most one per period, as on the robot (robot_agent/switching.py).
A robot near a trigger may so have switched a period earlier or later than shown here.

``ModeTracker`` does that for every slot at once, one period at a time (the world, for its
public state); ``replay_modes`` over a whole (T, n, dim) run (the replay and the exports). Pure
numpy, no IO: one vector test per (plan, switch index) a period, not one per robot.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from swarm_contract.specs import SwitchPlanSpec, TriggerSpec

UNKNOWN = 255       # the mode index of a slot with no plan (and the leader, if it has none)


def cost_names(plans: Mapping[int, SwitchPlanSpec], costs: Sequence[str] = ()) -> list[str]:
    """The names a mode index refers to: the scenario's costs in order, then any other name a
    plan uses (a record may name a cost its costs table lacks: never trusted to match)."""
    names = list(dict.fromkeys(costs))
    for plan in plans.values():
        for name in (plan.initial, *(cost for _, cost in plan.switches)):
            if name not in names:
                names.append(name)
    if len(names) >= UNKNOWN:
        raise ValueError(f"{len(names)} cost names: at most {UNKNOWN - 1} can be told apart")
    return names


def _fires(trigger: TriggerSpec, points: np.ndarray) -> np.ndarray:
    """(m,) bool: which of (m, dim) points are inside the trigger (robot_agent/switching.py)."""
    if trigger.kind == "halfplane":
        return (points - np.array(trigger.point)) @ np.array(trigger.normal) >= 0.0
    offset = points - np.array(trigger.center)
    return np.sqrt(np.einsum("ij,ij->i", offset, offset)) <= trigger.radius


class ModeTracker:
    """Each slot's progress through its plan, advanced once a period on true positions."""

    def __init__(self, n: int, plans: Mapping[int, SwitchPlanSpec], names: Sequence[str]):
        self.n = n
        self.names = list(names)
        index = {name: i for i, name in enumerate(self.names)}
        distinct: list[SwitchPlanSpec] = []
        self._plan_of = np.full(n, -1, dtype=int)            # (n,) index into distinct, -1: none
        for slot, plan in plans.items():
            if 0 <= slot < n:
                if plan not in distinct:
                    distinct.append(plan)
                self._plan_of[slot] = distinct.index(plan)
        self._plans = distinct
        # (plan, fired so far) -> mode index: the cost in force once that many switches fired
        self._mode = [[index[p.initial]] + [index[cost] for _, cost in p.switches] for p in distinct]
        self.fired = np.zeros(n, dtype=int)                   # (n,) switches fired per slot
        self.modes = np.full(n, UNKNOWN, dtype=np.uint8)      # (n,) mode index per slot
        self._refresh()

    def _refresh(self) -> None:
        for g, table in enumerate(self._mode):
            mine = self._plan_of == g
            self.modes[mine] = np.array(table, dtype=np.uint8)[self.fired[mine]]

    def update(self, positions: np.ndarray) -> np.ndarray:
        """Advance by one period on (n, dim) true positions; returns the (n,) uint8 modes."""
        positions = np.asarray(positions, dtype=float)
        before = self.fired.copy()          # one switch a period: test against the old count
        for g, plan in enumerate(self._plans):
            mine = self._plan_of == g
            for j, (trigger, _) in enumerate(plan.switches):
                due = mine & (before == j)
                if due.any():
                    slots = np.flatnonzero(due)
                    self.fired[slots[_fires(trigger, positions[slots])]] += 1
        self._refresh()
        return self.modes


def replay_modes(positions: np.ndarray, plans: Mapping[int, SwitchPlanSpec],
                 names: Sequence[str]) -> np.ndarray:
    """(T, n) uint8 mode indices over a (T, n, dim) run, step 0 included (UNKNOWN: no plan)."""
    positions = np.asarray(positions, dtype=float)
    tracker = ModeTracker(positions.shape[1], plans, names)
    out = np.empty(positions.shape[:2], dtype=np.uint8)
    for k, frame in enumerate(positions):
        out[k] = tracker.update(frame)
    return out
