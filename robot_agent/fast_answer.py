"""A follower's plain answer in C: the scan read from its bytes (swarm_contract/_wire_fast.c) and
the spacing or line step clamped by (1) and (2) (robot_agent/_answer.c), the same bits as the
Python path, at a fraction of its cost per answer in a crowded run (docs/performance.md).

Plain means: a 2-D follower with no range finder, no robust clamp and no free clock, a spacing or
line cost, and a scan the C reader takes whole. Anything else, or a C module that was not built,
goes the Python way (robot_agent/controller.py), which also names whatever is wrong with a scan.
"""

from __future__ import annotations

import math
import os

from robot_agent.controller import Controller
from robot_agent.costs import LineCost, SpacingCost
from robot_agent.switching import advance
from swarm_contract.wire import C_READER, plain_scan

try:    # built by `pip install -e .` where a C compiler is (pyproject.toml: optional)
    import robot_agent._answer as _answer
except ImportError:
    _answer = None

# QUIETSWARM_PYTHON_ANSWER=1: the Python path even where the C one is built (benchmarks, a check).
OFF_VARIABLE = "QUIETSWARM_PYTHON_ANSWER"


class FastAnswer:
    """The controller's step for a plain scan, computed in C, with the controller's switch plan
    advanced as its own decide() would; ``answer(payload, slot, last_seq)`` gives (seq, step), or
    None where the scan is not plain, not ours, or not newer (the Python path then says why)."""

    def __init__(self, controller: Controller):
        assert _answer is not None
        self.controller = controller
        p = controller.params
        self._steps = {name: _step_args(cost, p.gamma, p.dm) for name, cost in controller.costs.items()}

    @staticmethod
    def of(controller: Controller) -> FastAnswer | None:
        """The fast path for this controller, or None where its answers are not plain."""
        p = controller.params
        if (_answer is None or not C_READER or os.environ.get(OFF_VARIABLE) or p.dim != 2 or controller.is_leader
                or p.walls is not None or p.robust_clamp is not None or p.free_clock is not None
                or not (math.isfinite(p.gamma) and p.gamma >= 0.0 and math.isfinite(p.dm) and p.dm > 0.0)):
            return None
        return FastAnswer(controller)

    def answer(self, payload: bytes, slot: int, last_seq: int) -> tuple[int, tuple[float, float]] | None:
        view = plain_scan(payload)
        if view is None or view[0] != slot or view[1] <= last_seq:
            return None
        c = self.controller
        try:
            name, next_switch = advance(c.plan, c.next_switch, view[3])
            args = self._steps[name]
            step = None if args is None else args[0](view[4], *args[1:])
        except (ArithmeticError, ValueError):   # (a fix past the float range): the Python path
            return None                         # then takes the scan as its own and raises so
        if step is None:    # an edge the C path leaves to Python (a neighbour on top of the robot)
            return None
        c.cost_name, c.next_switch = name, next_switch
        return view[1], step


def _step_args(cost, gamma: float, dm: float) -> tuple | None:
    """The C call and its arguments after the points, for one of the controller's costs."""
    assert _answer is not None
    if isinstance(cost, SpacingCost):
        return (_answer.spacing_step, cost.d0, gamma, dm)
    if isinstance(cost, LineCost) and cost.dim == 2:
        e = cost.direction
        # the same cosine LineCost.target_index takes
        return (_answer.line_step, cost.d1, cost.beta, e[0], e[1], math.cos(math.radians(cost.ahead_deg)),
                cost.ahead_deg == 90.0, gamma, dm)
    return None
