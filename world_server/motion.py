"""The world's motion step: apply every robot's commanded displacement at once, safely.

Pure numpy: no IO, no clock, no randomness. Shapes and units:
  positions, steps: (n, dim) float64, world frame, world length units (the paper's D = 1.5).
  walls: (w, 2, 2) float64 segments [[x1, y1], [x2, y2]]; 2-D only (dim != 2: no walls).

Model. Each period every robot i moves along the straight segment p_i -> p_i + a_i, all at
the same time (parameter t in [0, 1]), where a_i = f_i * c_i is a prefix (0 <= f_i <= 1) of
its capped command c_i. A disk stops at first contact, so the world keeps (between periods
and during them) centre distances >= D and centre-to-wall distances >= D/2, and a centre
path never crosses a wall. Contacts are not sticky: only motion that would bring a distance
below its limit is stopped; moving away from, or tangentially along, a contact is free.

Float safety (`gap`, default 1e-9 units). A robot that must stop is stopped at distance
limit + gap (disk pair: D + gap; wall: D/2 + gap), but a motion only counts as a conflict
if it would go below limit + gap/2. The two levels give hysteresis: a pair stopped this
round never re-triggers on round-off (which is ~1e-15 relative), so rounds terminate, and
round-off can never produce an overlap (the margin stays gap/2 for coordinates up to ~1e5).

Algorithm (no loop over robots; loops are over a bounded number of rounds):
 1. Cap each step at max_step keeping its direction (the world's own guard: dm / 2).
 2. Walls, once: for each robot and each nearby wall the first time its centre reaches the
    capsule of radius D/2 + gap around the segment (contact.capsule_entry_time); shorten
    to the earliest. Walls are static and any prefix of a safe path is safe, so later
    shortening by disks can never undo this.
 3. Disks, in rounds: candidate pairs are those whose centres start within
    |a_i| + |a_j| + D + gap (found with a grid, never an (n, n) matrix); no other pair can
    come into contact. For each candidate pair, with d0 = p_j - p_i and v = a_j - a_i,
    |d0 + t v|^2 is a convex quadratic in t: the pair conflicts iff it approaches
    (d0 . v < 0) and its minimum over [0, 1] is below (D + gap/2)^2. Every robot in a
    conflict is shortened to its earliest contact time (first t with |d0 + t v| = D + gap,
    or 0 if it already starts inside that). Shortening changes relative paths, so repeat,
    rechecking only pairs that touch a robot that was in a conflict (other pairs cannot
    have changed). Stop when a round finds no conflict.
 4. After `max_rounds` shortening rounds (long chains of robots pushing into each other),
    robots still in conflict are zeroed instead; repeat while conflicts remain.
Termination: a conflicting pair has v != 0, so at least one of its robots still moves; each
fallback round stops at least one more robot, and a pair of stopped robots cannot
conflict. So at most max_rounds + n + 1 evaluations. Safety: the loop ends only when no
candidate pair conflicts, i.e. each pair either never comes within D + gap/2 during the
motion or never gets closer than it started; walls as in step 2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from world_server.contact import (
    approach_rate,
    capsule_entry_time,
    check_walls,
    close_pairs,
    crosses_wall,
    overlapping_pairs,
    point_segment_offset,
    wall_clearance,
)

__all__ = [
    "CONTACT_GAP",
    "DEFAULT_MAX_ROUNDS",
    "MotionResult",
    "apply_steps",
    "cap_steps",
    "crosses_wall",
    "overlapping_pairs",
    "wall_clearance",
]

CONTACT_GAP = 1e-9        # world units; see "Float safety" above
DEFAULT_MAX_ROUNDS = 32   # shortening rounds before the zeroing fallback (a chain of k
                          # robots queued behind a stop needs about k rounds)


@dataclass(frozen=True)
class MotionResult:
    """Outcome of one period's motion; every array is indexed like the input robots."""

    positions: np.ndarray        # (n, dim) new centres, world frame
    applied_steps: np.ndarray    # (n, dim) what each robot actually moved (prefix of capped)
    capped: np.ndarray           # (n,) bool: command longer than max_step, shortened to it
    blocked_by_wall: np.ndarray  # (n,) bool: a wall shortened the (capped) step
    blocked_by_disk: np.ndarray  # (n,) bool: another disk shortened it (after walls)
    unresolved: np.ndarray       # (n,) bool: zeroed by the fallback after max_rounds
    rounds: int                  # disk shortening rounds used (0: no disk contact at all)


def cap_steps(steps: np.ndarray, max_step: float) -> tuple[np.ndarray, np.ndarray]:
    """Shorten each (n, dim) step longer than max_step to exactly that length (same direction).

    Returns (capped_steps (n, dim), was_capped (n,) bool). Lengths are computed on rows
    scaled by their largest component, so huge finite steps keep their direction too.
    """
    amax = np.abs(steps).max(axis=1) if steps.shape[1] else np.zeros(len(steps))
    unit = steps / np.where(amax > 0.0, amax, 1.0)[:, None]
    unit_len = np.sqrt(np.einsum("ij,ij->i", unit, unit))         # in [1, sqrt(dim)] or 0
    with np.errstate(over="ignore"):
        was_capped = amax * unit_len > max_step
    scale = np.ones(len(steps))
    scale[was_capped] = (max_step / amax[was_capped]) / unit_len[was_capped]
    out = steps * scale[:, None]
    # Round-off can leave a capped step an ulp or two over the bound: trim just those.
    over = was_capped & (np.sqrt(np.einsum("ij,ij->i", out, out)) > max_step)
    out[over] *= 1.0 - 1e-15
    return out, was_capped


def apply_steps(
    positions,
    steps,
    diameter: float,
    max_step: float,
    walls=None,
    *,
    max_rounds: int = DEFAULT_MAX_ROUNDS,
    gap: float = CONTACT_GAP,
) -> MotionResult:
    """Move all robots at once by their (capped) steps, stopping disks at first contact.

    positions, steps: (n, dim); diameter D > 0; max_step >= 0 (inf: no cap); walls:
    (w, 2, 2) or None. Raises ValueError on malformed or non-finite input. See the module
    docstring for the model, the guarantees and why it terminates.
    """
    p = np.asarray(positions, dtype=np.float64)
    s = np.asarray(steps, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] < 1:
        raise ValueError(f"positions must have shape (n, dim), got {p.shape}")
    if s.shape != p.shape:
        raise ValueError(f"steps shape {s.shape} must match positions shape {p.shape}")
    if not np.isfinite(p).all():
        raise ValueError("positions contain non-finite values")
    if not np.isfinite(s).all():
        bad = np.flatnonzero(~np.isfinite(s).all(axis=1))
        raise ValueError(f"steps contain non-finite values (robots {bad[:10].tolist()})")
    if not (np.isfinite(diameter) and diameter > 0.0):
        raise ValueError(f"diameter must be finite and > 0, got {diameter}")
    if not max_step >= 0.0:
        raise ValueError(f"max_step must be >= 0, got {max_step}")
    if not (np.isfinite(gap) and gap > 0.0):
        raise ValueError(f"gap must be finite and > 0, got {gap}")
    if int(max_rounds) < 0:
        raise ValueError(f"max_rounds must be >= 0, got {max_rounds}")
    w = check_walls(walls, p.shape[1])

    commanded, capped = cap_steps(s, float(max_step))
    frac_wall = _wall_fractions(p, commanded, w, diameter / 2.0, gap)   # (n,) in [0, 1]
    frac, unresolved, rounds = _resolve_disks(
        p, commanded, frac_wall.copy(), diameter, gap, int(max_rounds)
    )
    applied = commanded * frac[:, None]
    return MotionResult(
        positions=p + applied,
        applied_steps=applied,
        capped=capped,
        blocked_by_wall=frac_wall < 1.0,
        blocked_by_disk=frac < frac_wall,
        unresolved=unresolved,
        rounds=rounds,
    )


def _wall_fractions(p, steps, walls, radius, gap) -> np.ndarray:
    """(n,) largest safe fraction of each (n, dim) step against static walls (step 2)."""
    frac = np.ones(len(p))
    moving = np.flatnonzero(np.any(steps != 0.0, axis=1))
    if len(walls) == 0 or len(moving) == 0:
        return frac
    r_stop, r_floor = radius + gap, radius + gap / 2.0
    p0, a = p[moving], steps[moving]                                     # (m, 2)
    # Bounding boxes (swept path grown by r_stop vs wall) prune robot/wall pairs cheaply.
    lo, hi = np.minimum(p0, p0 + a) - r_stop, np.maximum(p0, p0 + a) + r_stop
    wlo, whi = walls.min(axis=1), walls.max(axis=1)                      # (w, 2)
    near = ((lo[:, None] <= whi[None]) & (wlo[None] <= hi[:, None])).all(axis=2)
    ri, wi = np.nonzero(near)                                            # (k,) each
    if len(ri) == 0:
        return frac
    q0, av, wa, wb = p0[ri], a[ri], walls[wi, 0], walls[wi, 1]
    off = point_segment_offset(q0, wa, wb)             # (k, 2) from nearest wall point
    f0 = np.hypot(off[:, 0], off[:, 1])                # (k,) starting clearance
    # d f / dt at t = 0 is off . a / f0 (distance to a convex set is smooth outside it);
    # a centre exactly on the wall counts as approaching whatever it does.
    approaching = (approach_rate(off, av) < 0.0) | (f0 == 0.0)
    outside = f0 > r_stop
    # Outside the skin: stop on reaching r_stop. In the skin (r_floor, r_stop]: stop at
    # once, but only if the path would go below r_floor. At or below r_floor: stop at
    # once iff approaching (distance is convex in t, so otherwise it never shrinks).
    rad = np.where(outside, r_stop, r_floor)
    t = np.where(approaching, 0.0, np.inf)
    far = f0 > rad
    t[far] = capsule_entry_time(q0[far], av[far], wa[far], wb[far], rad[far])
    stop = np.where(outside | (t > 1.0), t, 0.0)
    frac_m = np.ones(len(moving))
    np.minimum.at(frac_m, ri, np.minimum(stop, 1.0))
    frac[moving] = frac_m
    return frac


def _pair_conflicts(d0, c0, v, floor2, stop2) -> tuple[np.ndarray, np.ndarray]:
    """Conflicting pairs among (m,) candidates and their safe fractions of this motion.

    d0, v: (m, dim) start offset and relative motion; c0 = |d0|^2; floor2, stop2: squared
    conflict and stop distances. Returns (indices (k,), fraction (k,) in [0, 1)).
    """
    aa = np.einsum("ij,ij->i", v, v)
    bh = approach_rate(d0, v)                          # half the slope of |d0 + t v|^2
    hit = np.flatnonzero(bh < 0.0)
    aa, bh, c0 = aa[hit], bh[hit], c0[hit]
    with np.errstate(divide="ignore"):
        tmin = np.minimum(1.0, -bh / aa)               # where the quadratic bottoms out
    qmin = c0 + tmin * (2.0 * bh + tmin * aa)
    sel = qmin < floor2
    hit, aa, bh, c0 = hit[sel], aa[sel], bh[sel], c0[sel]
    c = c0 - stop2
    disc = np.maximum(bh * bh - aa * c, 0.0)           # > 0 in exact arithmetic here
    tau = np.where(c > 0.0, np.maximum(c, 0.0) / (np.sqrt(disc) - bh), 0.0)
    return hit, tau


def _resolve_disks(p, steps, frac, diameter, gap, max_rounds):
    """Shorten fractions (n,) in rounds until no disk pair conflicts (steps 3 and 4)."""
    n = len(p)
    unresolved = np.zeros(n, dtype=bool)
    length = frac * np.sqrt(np.einsum("ij,ij->i", steps, steps))         # (n,)
    moving = length > 0.0
    if not moving.any():
        return frac, unresolved, 0
    stop, floor = diameter + gap, diameter + gap / 2.0
    i, j = close_pairs(p, 2.0 * float(length.max()) + stop)
    d0 = p[j] - p[i]                                                     # (m, dim)
    c0 = np.einsum("ij,ij->i", d0, d0)
    keep = (moving[i] | moving[j]) & (c0 <= np.square(length[i] + length[j] + stop))
    i, j, d0, c0 = i[keep], j[keep], d0[keep], c0[keep]
    active = np.arange(len(i))
    rounds = 0
    for rnd in range(max_rounds + n + 1):
        ai, aj = i[active], j[active]
        v = steps[aj] * frac[aj, None] - steps[ai] * frac[ai, None]
        hit, tau = _pair_conflicts(d0[active], c0[active], v, floor * floor, stop * stop)
        if len(hit) == 0:
            return frac, unresolved, rounds
        hi, hj = ai[hit], aj[hit]
        if rnd < max_rounds:
            cut = np.ones(n)
            np.minimum.at(cut, hi, tau)
            np.minimum.at(cut, hj, tau)
            frac *= cut
            rounds += 1
        else:
            both = np.concatenate((hi, hj))
            unresolved[both[(frac[both] > 0.0) & (length[both] > 0.0)]] = True
            frac[both] = 0.0
        dirty = np.zeros(n, dtype=bool)
        dirty[hi] = True
        dirty[hj] = True
        active = np.flatnonzero(dirty[i] | dirty[j])
    raise AssertionError("disk resolution did not terminate (see module docstring proof)")
