"""Theorem 1's motion constraints (1) and (2), as an exact clamp on a proposed step.

Frames and units: every vector here is in the robot's own frame (robot at the origin, axes
parallel to the world's), in world length units. ``neighbours`` is the robot's scan: the
relative positions x_k of the robots it senses, unlabeled, possibly empty. ``dm`` is
dmax - dr (section III).

For a step x, S_p = {k : x . x_k <= 0} and S_q = {k : x . x_k > 0}, and Theorem 1 asks

    (1)  |x|   <= (dm - max_{p in S_p} |x_p|) / 2        (dm / 2 when S_p is empty)
    (2)  |x|^2 <= min_{q in S_q} x . x_q                (no bound when S_q is empty)

Both sets depend only on the direction u = x / |x|, and dividing (2) by |x| gives
|x| <= min_q u . x_q. So along u the allowed lengths form the interval [0, s_max(u)] with
s_max(u) = max(0, min(bound (1), min_q u . x_q)). Section V's "the movement is realized only if
it satisfies (1) and (2)" becomes: shorten the gradient step to s_max, never stretch it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from operator import mul

from robot_agent.vec import Vector, check_same_dim, dot, norm, scale, zero

Neighbours = Sequence[Sequence[float]]


def _check_dm(dm: float) -> None:
    if not (math.isfinite(dm) and dm > 0.0):
        raise ValueError(f"dm: must be a finite number > 0, got {dm!r}")


def max_step_length(u: Sequence[float], neighbours: Neighbours, dm: float) -> float:
    """s_max(u): the longest step along unit direction ``u`` that satisfies (1) and (2).

    Never negative: a neighbour measured beyond dm behind the robot (possible with range
    noise) makes bound (1) negative, and the answer is then 0, i.e. "do not move this way".
    """
    _check_dm(dm)
    # One pass, the inner products inlined (this loop is the largest part of a robot's Python
    # per scan: 5.1 instead of 8.5 µs for 20 neighbours); the same fsum as vec.dot.
    dim = len(u)
    farthest_behind = 0.0          # max_{p in S_p} |x_p|; 0 makes bound (1) dm/2 when S_p is empty
    nearest_ahead = math.inf       # min_{q in S_q} u . x_q; inf when S_q is empty
    for x_k in neighbours:
        if len(x_k) != dim:
            check_same_dim(u, x_k)      # raises
        along = math.fsum(map(mul, u, x_k))
        if along > 0.0:
            if along < nearest_ahead:
                nearest_ahead = along
        else:
            behind = math.hypot(*x_k)
            if behind > farthest_behind:
                farthest_behind = behind
    return max(0.0, min((dm - farthest_behind) / 2.0, nearest_ahead))


def clamp_step(step: Sequence[float], neighbours: Neighbours, dm: float) -> Vector:
    """``step`` shortened (same direction) to at most s_max of its direction; eq. (1), (2).

    A zero step stays zero; a step already short enough is returned unchanged (as a tuple).
    """
    return _clamp_along(step, lambda u: max_step_length(u, neighbours, dm), dm)


def _clamp_along(step: Sequence[float], allowed_along, dm: float) -> Vector:
    """``step`` shortened (same direction) to ``allowed_along(direction)``: the one clamp both
    bounds, the paper's and the robust one, use."""
    _check_dm(dm)
    length = norm(step)
    if length == 0.0:
        return zero(len(step))
    u = tuple(c / length for c in step)     # divide: 1/length overflows for subnormal steps
    allowed = allowed_along(u)
    if length <= allowed:
        return tuple(float(c) for c in step)
    if allowed == 0.0:
        return zero(len(step))
    return scale(u, allowed)


def satisfies_constraints(step: Sequence[float], neighbours: Neighbours, dm: float,
                          tol: float = 1e-9) -> bool:
    """True when ``step`` obeys (1) and (2) as the paper writes them, up to ``tol``.

    (1) is a bound by a max and (2) by a min, so both hold exactly when every neighbour passes
    its own test: |x| <= (dm - |x_p|)/2 for p in S_p, |x|^2 <= x . x_q for q in S_q. The
    zero step passes trivially (the theorem is about motion).

    ``tol`` (world units, or units^2 for (2)) absorbs rounding. It also applies to the split
    into S_p and S_q: a neighbour with |x . x_k| <= tol is almost exactly sideways, where
    rounding in a clamped step can flip the sign of x . x_k; such a neighbour passes if it
    satisfies the test of either set. Geometrically both readings are equally safe there.
    """
    _check_dm(dm)
    length = norm(step)
    if length == 0.0:
        return True
    if length > dm / 2.0 + tol:       # (1) with max_p |x_p| >= 0, and its S_p-empty case
        return False
    for x_k in neighbours:
        along = dot(step, x_k)
        ok_as_p = length <= (dm - norm(x_k)) / 2.0 + tol
        ok_as_q = length * length <= along + tol
        if along > tol:
            ok = ok_as_q
        elif along <= -tol:
            ok = ok_as_p
        else:
            ok = ok_as_p or ok_as_q
        if not ok:
            return False
    return True


def constraint_violations(step: Sequence[float], neighbours: Neighbours, dm: float,
                          tol: float = 1e-9) -> list[str]:
    """Why ``satisfies_constraints`` fails, one message per offending neighbour (for checkers)."""
    out = []
    length = norm(step)
    if length > dm / 2.0 + tol:
        out.append(f"|x| = {length:.6g} > dm/2 = {dm / 2.0:.6g} (constraint (1))")
    for i, x_k in enumerate(neighbours):
        if length == 0.0 or satisfies_constraints(step, (x_k,), dm, tol):
            continue
        along = dot(step, x_k)
        if along > 0.0:
            out.append(f"neighbour {i} at {tuple(x_k)!r}: moving toward it, |x|^2 = "
                       f"{length * length:.6g} > x . x_q = {along:.6g} (constraint (2))")
        else:
            out.append(f"neighbour {i} at {tuple(x_k)!r}: moving away, |x| = {length:.6g} > "
                       f"(dm - |x_p|)/2 = {(dm - norm(x_k)) / 2.0:.6g} (constraint (1))")
    return out


# ---------------------------------------------------------------- under bounded sensing error

def robust_max_step_length(u: Sequence[float], neighbours: Neighbours, dm: float,
                           range_error: float, angle_error_deg: float) -> float:
    """The longest step along unit ``u`` that keeps Theorem 1's argument true for every true
    position consistent with the measurements, each off by up to ``range_error`` in range and
    ``angle_error_deg`` in bearing (2-D; the paper's own bounds).

    The proof needs, for each neighbour, either (1) |x| <= (dm - |x_p|) / 2, whichever way the
    robots go, or that the robot stays inside the disk whose diameter joins it to the
    neighbour (Thales: then two robots moving toward each other end inside one disk, and the
    distance cannot grow), which is what (2) says for exact positions. With measured range r
    and angle a between u and the measured bearing, the true angle is within a +- e and the
    true range within r +- dr, so:
      a + e <  90 deg  (toward it, whatever the error): |x| <= (r - dr) cos(a + e), the Thales
                       bound of the worst consistent position (and below (2)'s r cos a);
      a <  90 <= a + e (it may truly be behind):       |x| <= min((dm - r) / 2, r cos a);
      a >= 90 deg     (behind as measured):            |x| <= (dm - r) / 2, as (1).
    So every step it allows obeys (1) and (2) as the paper writes them, for the measurements,
    and for the truth either the true (1) (dm = dmax - dr absorbs the range error) or the true
    Thales bound: a link between two robots that both clamp this way never ends beyond dmax.
    """
    _check_dm(dm)
    if len(u) != 2:
        raise ValueError("robust_max_step_length: the bearing error model is 2-D")
    ce, se = math.cos(math.radians(angle_error_deg)), math.sin(math.radians(angle_error_deg))
    best = dm / 2.0                 # (1) with S_p empty
    for x_k in neighbours:
        if len(x_k) != 2:
            check_same_dim(u, x_k)      # raises
        r = math.hypot(x_k[0], x_k[1])
        if r == 0.0:
            continue
        cos_a = (u[0] * x_k[0] + u[1] * x_k[1]) / r
        away = (dm - r) / 2.0
        if cos_a <= 0.0:
            bound = away
        else:
            sin_a = math.sqrt(max(0.0, 1.0 - cos_a * cos_a))
            cos_ae = cos_a * ce - sin_a * se            # cos(a + e)
            bound = (r - range_error) * cos_ae if cos_ae > 0.0 else min(away, r * cos_a)
        if bound < best:
            best = bound
    return max(0.0, best)


def robust_clamp_step(step: Sequence[float], neighbours: Neighbours, dm: float,
                      range_error: float, angle_error_deg: float) -> Vector:
    """``step`` shortened (same direction) to robust_max_step_length of its direction."""
    return _clamp_along(step, lambda u: robust_max_step_length(u, neighbours, dm, range_error,
                                                               angle_error_deg), dm)
