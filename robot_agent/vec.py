"""Tiny vector helpers on tuples of floats, any dimension.

Pure Python on purpose: every robot is its own OS process and we want hundreds of them, so the
robot side avoids numpy (tens of MB per process) for vectors that have 2 or 3 coordinates.

Every binary helper checks lengths: mixing a 2-D scan with a 3-D direction is a bug that must
raise, not silently drop a coordinate. These run once per neighbour per period in hundreds of
robot processes, so the common cases avoid generators where a C-level map will do.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from operator import mul

Vector = tuple[float, ...]

# Below this length a / |a| loses precision (|a| is rounded too coarsely); above it, dividing
# by the length directly is exact to rounding. Far below any distance a robot can sense.
_TINY = 1e-150


def check_same_dim(a: Sequence[float], b: Sequence[float]) -> None:
    if len(a) != len(b):
        raise ValueError(f"vectors of {len(a)} and {len(b)} coordinates")


def dot(a: Sequence[float], b: Sequence[float]) -> float:
    check_same_dim(a, b)
    return math.fsum(map(mul, a, b))


def norm(a: Sequence[float]) -> float:
    # hypot scales internally, so it neither overflows nor loses tiny components
    return math.hypot(*a)


def add(a: Sequence[float], b: Sequence[float]) -> Vector:
    return tuple(x + y for x, y in zip(a, b, strict=True))


def sub(a: Sequence[float], b: Sequence[float]) -> Vector:
    return tuple(x - y for x, y in zip(a, b, strict=True))


def scale(a: Sequence[float], k: float) -> Vector:
    return tuple(k * x for x in a)


def zero(dim: int) -> Vector:
    return (0.0,) * dim


def unit(a: Sequence[float]) -> Vector | None:
    """``a / |a|``, or None for the zero vector (the caller decides what "no direction" means)."""
    length = math.hypot(*a)
    if _TINY < length < math.inf:       # the common case: no rescaling needed
        return tuple(x / length for x in a)
    biggest = max((abs(x) for x in a), default=0.0)
    if biggest == 0.0:
        return None
    # Scale by the largest component first: for subnormal vectors |a| itself is rounded so
    # coarsely that a / |a| is not a unit vector (hypothesis found (5e-324, 5e-324) -> (1, 1)).
    scaled = [x / biggest for x in a]
    n = math.hypot(*scaled)
    return tuple(x / n for x in scaled)


def unit_or_zero(a: Sequence[float]) -> Vector:
    """``a / |a|``, or the zero vector: a robot sitting exactly on a neighbour gets no pull from it."""
    u = unit(a)
    return zero(len(a)) if u is None else u


def is_finite(a: Sequence[float]) -> bool:
    return all(math.isfinite(x) for x in a)


def as_vector(a: Iterable[float], what: str) -> Vector:
    """Validated copy as a tuple of finite floats; ``what`` names the field in the error."""
    v = tuple(float(x) for x in a)
    if not v:
        raise ValueError(f"{what}: must have at least one coordinate")
    if not is_finite(v):
        raise ValueError(f"{what}: must be finite, got {v!r}")
    return v
