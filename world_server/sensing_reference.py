"""Plain-loop sensor model: the test oracle and the "straightforward loop" benchmark baseline.

Written from the paper's words (section II and V), one robot triple at a time, with no
numpy in the geometry: "For each robot in the group, this value [the diameter] and its
position information in local coordinates were used to determine the occlusion cone caused
by that robot with respect to the robot at the origin of that local coordinates. Any
partially occluded robot was taken as if fully occluded." Deliberately slow (O(n^3)).
"""

from __future__ import annotations

import math

import numpy as np

from world_server.sensing import SensorModel


def _sub(b: list[float], a: list[float]) -> list[float]:
    return [bb - aa for aa, bb in zip(a, b)]


def _norm(v: list[float]) -> float:
    # Summed axis by axis in order, as sensing.py does, so ranges agree bit for bit.
    total = 0.0
    for c in v:
        total += c * c
    return math.sqrt(total)


def _dot(a: list[float], b: list[float]) -> float:
    return sum(x * y for x, y in zip(a, b))


def _angle(a: list[float], b: list[float]) -> float:
    """Angle in radians between nonzero vectors a and b (atan2 form: accurate near 0)."""
    if len(a) == 2:
        cross = abs(a[0] * b[1] - a[1] * b[0])
    elif len(a) == 3:
        cross = _norm([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
    else:  # Lagrange's identity: |a x b|^2 = |a|^2 |b|^2 - (a . b)^2
        cross = math.sqrt(max(0.0, _dot(a, a) * _dot(b, b) - _dot(a, b) ** 2))
    return math.atan2(cross, _dot(a, b))


def _half_width(d: float, r: float) -> float:
    """Half-width of the occlusion cone of a disk of radius r whose centre is d away."""
    if d <= r:  # overlapping robots, i's centre inside k's disk: clip at 90 degrees
        return math.pi / 2
    return math.asin(r / d)


def _cone_hidden(p: list[list[float]], i: int, j: int, r: float) -> bool:
    """Is j hidden from i by the occlusion cone of a robot strictly nearer to i?"""
    xj = _sub(p[j], p[i])
    dj = _norm(xj)
    for k in range(len(p)):
        if k == i or k == j:
            continue
        xk = _sub(p[k], p[i])
        dk = _norm(xk)
        if not dk < dj:  # only strictly nearer robots cast a cone over j
            continue
        if dk == 0.0:  # k sits on i: a disk there covers every direction
            if r > 0:
                return True
            continue
        # j's own interval counts: partly hidden is hidden (overlapping intervals).
        if _angle(xk, xj) < _half_width(dk, r) + _half_width(dj, r):
            return True
    return False


def _segment_distance(q: list[float], a: list[float], b: list[float]) -> float:
    """Distance from point q to the segment a-b."""
    ab = _sub(b, a)
    length2 = _dot(ab, ab)
    t = 0.0 if length2 == 0.0 else min(1.0, max(0.0, _dot(_sub(q, a), ab) / length2))
    closest = [aa + t * c for aa, c in zip(a, ab)]
    return _norm(_sub(q, closest))


def _los_hidden(p: list[list[float]], i: int, j: int, r: float) -> bool:
    """Is the segment between the centres of i and j crossed by a third robot's disk?"""
    return any(
        _segment_distance(p[k], p[i], p[j]) < r for k in range(len(p)) if k != i and k != j
    )


def visible(positions: np.ndarray, model: SensorModel) -> np.ndarray:
    """(n, n) bool, directed: [i, j] = "i sees j", one triple at a time."""
    p = np.asarray(positions, dtype=np.float64).tolist()
    n = len(p)
    r = model.robot_diameter / 2
    hidden = _cone_hidden if model.occlusion == "cone" else _los_hidden
    out = np.zeros((n, n), dtype=bool)
    for i in range(n):
        for j in range(n):
            if i != j and _norm(_sub(p[j], p[i])) <= model.dmax and not hidden(p, i, j, r):
                out[i, j] = True
    return out


def mutual_links(positions: np.ndarray, model: SensorModel) -> np.ndarray:
    """(n, n) bool: i-j only where i sees j and j sees i."""
    return mutual_pass(visible(positions, model))


def mutual_pass(seen: np.ndarray) -> np.ndarray:
    """(n, n) bool from the directed (n, n) "i sees j": both ways, pair by pair."""
    n = seen.shape[0]
    out = np.zeros((n, n), dtype=bool)
    for i in range(n):
        for j in range(n):
            out[i, j] = bool(seen[i, j] and seen[j, i])
    return out
