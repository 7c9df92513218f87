"""The world's motion step: apply every robot's commanded displacement at once, safely.

Pure numpy: no IO, no clock, no randomness. Shapes and units:
  positions, steps: (n, dim) float64, world frame, world length units (the paper's D = 1.5).
  walls: (w, 2, 2) float64 segments [[x1, y1], [x2, y2]]; 2-D only (dim != 2: no walls).

Model. Over one period (time t in [0, 1]) every robot i moves at the same time, at constant
velocity c_i (its capped command) along the straight segment p_i -> p_i + c_i, and halts
for good at its stop time T_i in [0, 1]; it ends at p_i + T_i c_i, a prefix of its command.
A disk halts at first contact: the world keeps centre distances >= D and centre-to-wall
distances >= D/2 at every moment, and a centre path never crosses a wall. Contacts are not
sticky: at a contact only a robot whose own velocity points into it (a "pusher") halts; one
moving away or tangentially goes on. So a robot rear-ended by a faster one is not stopped,
and a queue piles up behind a blocked leader the way real disks would.

Float safety (`gap`, default 1e-9 units). A robot that must stop is stopped at distance
limit + gap (disk pair: D + gap; wall: D/2 + gap), but motion only counts as a conflict if
it would go below limit + gap/2. The two levels give hysteresis: a pair stopped this round
never re-triggers on round-off (~1e-16 relative), so rounds settle, and round-off never
yields an overlap (the margin stays gap/2 for coordinates up to ~1e5).

Algorithm (no loop over robots; loops are over a bounded number of rounds):
 1. Cap each step at max_step keeping its direction (the world's own guard: dm / 2).
 2. Walls, once: T_i = first time the centre reaches the capsule of radius D/2 + gap
    around any nearby wall (contact.capsule_entry_time). Walls are static and any prefix
    of a safe path is safe, so later disk stops never undo this.
 3. Disks, in rounds. Candidate pairs start within L_i + L_j + D + gap, L = path length
    left after walls (found with a grid, never an (n, n) matrix); no other pair can touch.
    A pair's offset d(t) = x_j(t) - x_i(t) is piecewise linear: both move until
    min(T_i, T_j), then only the later one until max(T_i, T_j). On each piece |d|^2 is a
    convex quadratic, so the pair conflicts on it iff it approaches (d . v < 0) and its
    minimum there is below (D + gap/2)^2. At the pair's first conflict, t_c = the first
    time |d| = D + gap (the piece start if it is already inside that); each pusher at t_c
    gets T = min(T, t_c).
    If only one robot pushes, the other moves away from the contact from then on (convex
    again), so the pair is settled. Stops change other pairs' timelines, so repeat,
    rechecking only pairs with a robot that was in a conflict (no other pair changed).
    Stop when a round finds no conflict.
 4. After `max_rounds` such rounds (a queue of k robots behind a stop needs about k), every
    robot still in a conflict is stopped at t = 0 instead; repeat while conflicts remain.
Termination: a conflicting pair approaches, so at least one of its robots still moves (T > 0);
each fallback round stops at least one more robot, and two stopped robots cannot conflict:
at most max_rounds + n + 1 evaluations. Safety: the loop ends only when no candidate pair
conflicts, i.e. each pair either stays beyond D + gap/2 throughout or never gets closer
than it started; walls as in step 2.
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
DEFAULT_MAX_ROUNDS = 32   # stop rounds before the zeroing fallback (a queue of k robots
                          # behind a stop needs about k rounds)


@dataclass(frozen=True)
class MotionResult:
    """Outcome of one period's motion; every array is indexed like the input robots."""

    positions: np.ndarray        # (n, dim) new centres, world frame
    applied_steps: np.ndarray    # (n, dim) what each robot actually moved (prefix of capped)
    stop_times: np.ndarray       # (n,) in [0, 1]: applied = stop_times * capped step; also
                                 # when it halted, moving at full speed until then
    capped: np.ndarray           # (n,) bool: command longer than max_step, shortened to it
    blocked_by_wall: np.ndarray  # (n,) bool: a wall shortened the (capped) step
    blocked_by_disk: np.ndarray  # (n,) bool: another disk shortened it (after walls)
    unresolved: np.ndarray       # (n,) bool: zeroed by the fallback after max_rounds
    rounds: int                  # disk stop rounds used (0: no disk contact at all)


def cap_steps(steps: np.ndarray, max_step: float) -> tuple[np.ndarray, np.ndarray]:
    """Shorten each (n, dim) step longer than max_step to exactly that length (same direction).

    Returns (capped_steps (n, dim), was_capped (n,) bool). Lengths are computed on rows
    scaled by their largest component, so huge finite steps keep their direction too.
    """
    amax = np.abs(steps).max(axis=1, initial=0.0)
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
    t_wall = _wall_stop_times(p, commanded, w, diameter / 2.0, gap)      # (n,) in [0, 1]
    t_stop, unresolved, rounds = _resolve_disks(
        p, commanded, t_wall.copy(), diameter, gap, int(max_rounds)
    )
    applied = commanded * t_stop[:, None]
    return MotionResult(
        positions=p + applied,
        applied_steps=applied,
        stop_times=t_stop,
        capped=capped,
        blocked_by_wall=t_wall < 1.0,
        blocked_by_disk=t_stop < t_wall,
        unresolved=unresolved,
        rounds=rounds,
    )


def _wall_stop_times(p, steps, walls, radius, gap) -> np.ndarray:
    """(n,) stop time (= fraction) of each (n, 2) step against static walls (step 2)."""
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


def _piece_contact(e, v, h, floor2, stop2) -> tuple[np.ndarray, np.ndarray]:
    """First conflict on linear pieces d(t) = e + t v, t in [0, h].

    e, v: (m, dim) start offset and relative velocity; h: (m,) duration; floor2, stop2:
    squared conflict and stop distances. Returns (conflict (m,) bool, local time (m,)
    of the stop: first |d| = stop, or 0 if it starts inside; meaningful where conflict).
    """
    aa = np.einsum("ij,ij->i", v, v)
    bh = approach_rate(e, v)                           # half the slope of |d|^2 at t = 0
    c0 = np.einsum("ij,ij->i", e, e)
    approaching = (bh < 0.0) & (h > 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        tmin = np.where(approaching, np.minimum(h, -bh / aa), 0.0)  # where |d| bottoms out
    qmin = c0 + tmin * (2.0 * bh + tmin * aa)
    conflict = approaching & (qmin < floor2)
    c = c0 - stop2
    disc = np.maximum(bh * bh - aa * c, 0.0)           # > 0 in exact arithmetic here
    root = conflict & (c > 0.0)
    t = np.zeros(len(e))
    t[root] = c[root] / (np.sqrt(disc[root]) - bh[root])
    return conflict, t


def _pair_conflicts(d0, si, sj, ti, tj, floor2, stop2):
    """Conflicts among (m,) candidate pairs under stop times ti, tj (m,).

    d0: (m, dim) offsets p_j - p_i; si, sj: (m, dim) velocities. Returns (hit (k,) indices,
    contact time (k,), push_i (k,) bool, push_j (k,) bool).
    """
    t_lo = np.minimum(ti, tj)
    v1 = sj - si                                       # piece 1: both moving
    hit1, t1 = _piece_contact(d0, v1, t_lo, floor2, stop2)
    j_later = tj > ti
    e2 = d0 + t_lo[:, None] * v1
    v2 = np.where(j_later[:, None], sj, -si)           # piece 2: only the later one moves
    hit2, t2 = _piece_contact(e2, v2, np.abs(tj - ti), floor2, stop2)
    hit = np.flatnonzero(hit1 | hit2)
    first = hit1[hit]
    t_c = np.where(first, t1[hit], t_lo[hit] + t2[hit])
    e_c = np.where(first[:, None], d0[hit] + t1[hit, None] * v1[hit],
                   e2[hit] + t2[hit, None] * v2[hit])  # (k, dim) offset at contact
    push_i = np.where(first, approach_rate(si[hit], e_c) > 0.0, ~j_later[hit])
    push_j = np.where(first, approach_rate(sj[hit], e_c) < 0.0, j_later[hit])
    # Some robot pushes whenever the pair approaches; if round-off hides which, stop both.
    neither = ~(push_i | push_j)
    return hit, t_c, push_i | neither, push_j | neither


def _resolve_disks(p, steps, stop_t, diameter, gap, max_rounds):
    """Lower stop times (n,) in rounds until no disk pair conflicts (steps 3 and 4).

    Returns (stop times (n,), unresolved (n,) bool, rounds used)."""
    n = len(p)
    unresolved = np.zeros(n, dtype=bool)
    length = np.sqrt(np.einsum("ij,ij->i", steps, steps))               # (n,) |c_i|
    moving = stop_t * length > 0.0
    if not moving.any():
        return stop_t, unresolved, 0
    stop, floor = diameter + gap, diameter + gap / 2.0
    reach = np.where(moving, stop_t * length, 0.0)                      # (n,) path length
    i, j = close_pairs(p, 2.0 * float(reach.max()) + stop, sort=False)
    d0 = p[j] - p[i]                                                     # (m, dim)
    c0 = np.einsum("ij,ij->i", d0, d0)
    keep = (moving[i] | moving[j]) & (c0 <= np.square(reach[i] + reach[j] + stop))
    i, j, d0 = i[keep], j[keep], d0[keep]
    active = np.arange(len(i))
    rounds = 0
    for rnd in range(max_rounds + n + 1):
        ai, aj = i[active], j[active]
        hit, t_c, push_i, push_j = _pair_conflicts(
            d0[active], steps[ai], steps[aj], stop_t[ai], stop_t[aj],
            floor * floor, stop * stop,
        )
        if len(hit) == 0:
            return stop_t, unresolved, rounds
        hi, hj = ai[hit], aj[hit]
        if rnd < max_rounds:
            np.minimum.at(stop_t, hi[push_i], t_c[push_i])
            np.minimum.at(stop_t, hj[push_j], t_c[push_j])
            rounds += 1
        else:
            both = np.concatenate((hi, hj))
            unresolved[both[stop_t[both] * length[both] > 0.0]] = True
            stop_t[both] = 0.0
        dirty = np.zeros(n, dtype=bool)
        dirty[hi] = True
        dirty[hj] = True
        active = np.flatnonzero(dirty[i] | dirty[j])
    raise AssertionError("disk resolution did not terminate (see module docstring proof)")
