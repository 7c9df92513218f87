"""The paper's cost functions J(x) of a candidate local target x, with closed-form gradients.

Frame: the robot's own (robot at the origin, world-parallel axes). ``neighbours`` holds the
scan's relative positions x_k; z_k = x - x_k (eq. 3). ``value(x, neighbours)`` is J at x;
``gradient(neighbours)`` is dJ/dx at x = 0, the only point eq. (11) needs, so at z_k = -x_k:

    d|z_k|/dx = z_k / |z_k| = -unit(x_k)

A neighbour at exactly the origin has no direction: its unit vector is taken as zero, so it
adds nothing to a gradient instead of dividing by zero. With no neighbours every J is 0 and
every gradient is the zero vector of the cost's dimension ``dim``.

Ties (two neighbours at exactly the same distance) are broken by the smaller coordinate tuple,
never by scan order: scans are unlabeled and shuffled, and the step must not depend on that.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from robot_agent.vec import _TINY, Vector, as_vector, dot, norm, scale, sub, unit, unit_or_zero, zero

Neighbours = Sequence[Sequence[float]]


def _non_negative(value: float, name: str) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name}: must be a finite number >= 0, got {value!r}")
    return float(value)


def _check_dim(dim: int) -> None:
    if not (isinstance(dim, int) and dim >= 1):
        raise ValueError(f"dim: must be an integer >= 1, got {dim!r}")


def _spacing_value(x: Sequence[float], neighbours: Neighbours, d: float) -> float:
    return math.fsum((norm(sub(x, x_k)) - d) ** 2 for x_k in neighbours)


def _spacing_gradient(neighbours: Neighbours, d: float, dim: int) -> Vector:
    # d/dx (|z_k| - d)^2 = 2 (|z_k| - d) z_k/|z_k|, at x = 0: 2 (|x_k| - d) (-unit(x_k)).
    # One pass, no intermediate vectors: this is most of a robot's work in a period.
    # unit_or_zero inlined for the common length (the same divisions, so the same bits): the
    # call, its generator and its tuple were a fifth of a robot's steering per scan.
    acc = [0.0] * dim
    for x_k in neighbours:
        if len(x_k) != dim:
            raise ValueError(f"vector {tuple(x_k)!r} has {len(x_k)} coordinates, expected {dim}")
        length = math.hypot(*x_k)
        pull = -2.0 * (length - d)
        if _TINY < length < math.inf:
            for i, c in enumerate(x_k):
                acc[i] += pull * (c / length)
        else:
            for i, c in enumerate(unit_or_zero(x_k)):
                acc[i] += pull * c
    return tuple(acc)


@dataclass(frozen=True, slots=True)
class MaxDistanceCost:
    """Eq. (5): J = max_k |z_k|. The robot closes in on the farthest robot it senses."""

    dim: int = 2

    def __post_init__(self) -> None:
        _check_dim(self.dim)

    def value(self, x: Sequence[float], neighbours: Neighbours) -> float:
        return max((norm(sub(x, x_k)) for x_k in neighbours), default=0.0)

    def gradient(self, neighbours: Neighbours) -> Vector:
        if not neighbours:
            return zero(self.dim)
        for x_k in neighbours:
            if len(x_k) != self.dim:
                raise ValueError(f"neighbour {tuple(x_k)!r} has {len(x_k)} coordinates, "
                                 f"the cost has dim {self.dim}")
        farthest = min(neighbours, key=lambda x_k: (-norm(x_k), tuple(x_k)))
        # (a subgradient where the max is tied; the tie-break above picks one member)
        return scale(unit_or_zero(farthest), -1.0)


@dataclass(frozen=True, slots=True)
class SpacingCost:
    """Eq. (6): J = sum_k (|z_k| - d0)^2, the "amorphous" formation with spacing d0."""

    d0: float
    dim: int = 2

    def __post_init__(self) -> None:
        object.__setattr__(self, "d0", _non_negative(self.d0, "d0"))
        _check_dim(self.dim)

    def value(self, x: Sequence[float], neighbours: Neighbours) -> float:
        return _spacing_value(x, neighbours, self.d0)

    def gradient(self, neighbours: Neighbours) -> Vector:
        return _spacing_gradient(neighbours, self.d0, self.dim)


@dataclass(frozen=True, slots=True)
class LineCost:
    """Eq. (10): J = 1/2 |z_a + d1 e_l|^2 + beta * sum_{k != a} (|z_k| - d1)^2.

    e_l = unit(direction); a = the nearest neighbour with x_a . e_l >= 0 (eq. 7), i.e. the
    robot to line up behind, at distance d1 along -e_l from it. a depends on the scan only,
    not on x, so ``value`` and ``gradient`` use the same a.

    Front robot (our choice; the paper leaves it open): when no neighbour has x_k . e_l >= 0
    there is no one to line up behind. The robot then drops the line term and minimises
    beta * sum_k (|z_k| - d1)^2 over all neighbours: it keeps spacing d1 from the others but
    does not try to lead. It has no pull forward of its own, so the leader, moving along its
    path, comes level and overtakes it; from then on the leader is ahead and the robot is an
    ordinary line follower. With beta = 0 the front robot simply stays put.
    Caveat (measured, see tests): the spacing term pushes the front robot straight away from
    a leader closing in exactly from behind along e_l, so in that aligned, noise-free case it
    is pushed along ahead (about d1 - v/(2 gamma beta) ahead for leader speed v) and is never
    overtaken; the leader still reaches its path's end. The alignment is unstable: any lateral
    offset (or bearing noise) and the leader gets past.

    ``direction`` is any non-zero vector; it is stored normalised. Its length fixes ``dim``.

    ``ahead_deg`` (ours; the paper's rule is 90): robot a is the nearest neighbour within
    ``ahead_deg`` of e_l, x_a . e_l >= |x_a| cos(ahead_deg). With 90 two robots side by side
    whose directions differ (a V's two arms, robots lining up on their own) can each take the
    other as the one ahead; each then targets a point behind the other, and the pair drifts
    backwards together for good (docs/autonomous.md). A narrower cone leaves them out.
    """

    d1: float
    beta: float
    direction: Vector
    ahead_deg: float = 90.0
    dim: int = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "d1", _non_negative(self.d1, "d1"))
        object.__setattr__(self, "beta", _non_negative(self.beta, "beta"))
        e = unit(as_vector(self.direction, "direction"))
        if e is None:
            raise ValueError(f"direction: must not be the zero vector, got {self.direction!r}")
        object.__setattr__(self, "direction", e)
        object.__setattr__(self, "dim", len(e))
        if not (isinstance(self.ahead_deg, (int, float)) and 0.0 < self.ahead_deg <= 90.0):
            raise ValueError(f"ahead_deg: must be a number in (0, 90], got {self.ahead_deg!r}")

    def target_index(self, neighbours: Neighbours) -> int | None:
        """Index in ``neighbours`` of robot a (eq. 7), or None when nobody is ahead."""
        if self.ahead_deg == 90.0:      # the paper's half-plane, exactly
            ahead = [i for i, x_k in enumerate(neighbours) if dot(x_k, self.direction) >= 0.0]
        else:
            c = math.cos(math.radians(self.ahead_deg))
            ahead = [i for i, x_k in enumerate(neighbours)
                     if dot(x_k, self.direction) >= c * norm(x_k)]
        if not ahead:
            return None
        return min(ahead, key=lambda i: (norm(neighbours[i]), tuple(neighbours[i])))

    def value(self, x: Sequence[float], neighbours: Neighbours) -> float:
        a = self.target_index(neighbours)
        if a is None:
            return self.beta * _spacing_value(x, neighbours, self.d1)
        z_a = sub(x, neighbours[a])
        line = 0.5 * norm(tuple(z + self.d1 * e for z, e in zip(z_a, self.direction))) ** 2
        others = [x_k for i, x_k in enumerate(neighbours) if i != a]
        return line + self.beta * _spacing_value(x, others, self.d1)

    def gradient(self, neighbours: Neighbours) -> Vector:
        a = self.target_index(neighbours)
        if a is None:
            return scale(_spacing_gradient(neighbours, self.d1, self.dim), self.beta)
        # d/dx 1/2 |z_a + d1 e_l|^2 = z_a + d1 e_l, at x = 0: d1 e_l - x_a
        line = sub(scale(self.direction, self.d1), neighbours[a])
        others = [x_k for i, x_k in enumerate(neighbours) if i != a]
        spacing = scale(_spacing_gradient(others, self.d1, self.dim), self.beta)
        return tuple(p + q for p, q in zip(line, spacing, strict=True))


Cost = MaxDistanceCost | SpacingCost | LineCost
