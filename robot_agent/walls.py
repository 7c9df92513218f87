"""The wall term of the steering: a robot's step kept off what its beams return (they are
read in robot_agent/beams.py). Pure Python, no IO, no clock; frame and units as there.

The wall term (``slide``): a projection of the robot's step onto the free space its beams show,
"collide and slide" as in game physics. The robot's disk, inflated by a margin and the reading
error, is swept along the step; where it would touch a return it stops there and the rest of
the step loses its component into the contact normal; at most SLIDE_CONTACTS contacts, then the
straight step from the origin to the end point is swept once more and shortened to what is free.
So the step never grows (|slide(x)| <= |x|), stays x where nothing is within reach, and its
straight segment keeps the inflated disk off every return it starts clear of. Theorem 1 is
untouched: the steering clamps the slid step by (1) and (2) afterwards, and a clamp only
shortens along the direction, which keeps the segment inside the free space it was in.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from robot_agent.beams import WallView
from robot_agent.vec import Vector

SLIDE_CONTACTS = 3          # contacts a step may slide along before it stops (a corner takes 2)
_SKIN = 1e-9                # a contact stops this much short, so the next sweep starts clear


def sweep(points: Sequence[Vector], start: Vector, u: Vector, radius: float,
          length: float) -> tuple[float, Vector | None]:
    """How far a disk of ``radius`` centred at ``start`` moves along unit ``u`` before it
    touches one of ``points``, up to ``length``; and the contact normal (unit, from the point
    toward the centre at contact), or None if it gets the whole way.

    A point q = p - start with along = q . u and perp^2 = |q|^2 - along^2 is touched iff along > 0
    and perp^2 < radius^2, first after along - sqrt(radius^2 - perp^2). A point already within
    the radius stops any motion toward it (along > 0) at once and lets motion away go on."""
    best, normal, _ = _sweep_indexed(list(enumerate(points)), start, u, radius, length)
    return best, normal


def _sweep_indexed(points, start: Vector, u: Vector, radius: float, length: float):
    """sweep() over (index, point) pairs: (distance, normal, the index touched or None)."""
    best, normal, which = length, None, None
    sx, sy = start
    ux, uy = u
    r2 = radius * radius
    for b, (px, py) in points:
        qx, qy = px - sx, py - sy
        along = qx * ux + qy * uy
        if along <= 0.0:
            continue
        q2 = qx * qx + qy * qy
        perp2 = q2 - along * along
        if perp2 >= r2:
            continue
        if q2 < r2:
            s = 0.0
        else:
            s = along - math.sqrt(r2 - perp2)
        if s < best:
            best, which = max(s, 0.0), b
            cx, cy = sx + best * ux - px, sy + best * uy - py       # contact centre - point
            n = math.hypot(cx, cy)
            normal = (cx / n, cy / n) if n > 0.0 else (-ux, -uy)
    return best, normal, which


def route(step: Sequence[float], view: WallView, radius: float) -> Vector:
    """``step`` turned toward the end of the wall that blocks it (as TangentBug does): if the
    disk of ``radius`` swept along the step meets a wall return before its end, the step keeps
    its length and heads past whichever end of that wall surface lies most in its direction (an
    end whose next beam reads deeper: a corner, not a robot's shadow), passing it at ``radius``.
    A robot pressed against the face beside a passage's mouth then goes round the corner into
    the mouth, where sliding would leave it only the noisy sideways part of its step. Where no
    end lies within 90 degrees of the step, or nothing blocks it: ``step`` unchanged."""
    x, y = float(step[0]), float(step[1])
    length = math.hypot(x, y)
    if length == 0.0 or not view.surfaces:
        return (x, y)
    u = (x / length, y / length)
    count = len(view.points)
    near = [(b, p) for b, (p, w) in enumerate(zip(view.points, view.wall))
            if w and p is not None and math.hypot(*p) <= length + radius]
    if not near:
        return (x, y)
    _, _, hit = _sweep_indexed(near, (0.0, 0.0), u, radius, length)
    if hit is None:
        return (x, y)
    best, best_cos = None, 0.0
    for g in view.gaps:                 # an opening on the step's side first
        mx, my = g.middle
        dist = math.hypot(mx, my)
        if g.width > 2.0 * radius and dist > 0.0 and (mx * u[0] + my * u[1]) / dist > best_cos:
            best, best_cos = (mx / dist, my / dist), (mx * u[0] + my * u[1]) / dist
    if best is not None:
        return (length * best[0], length * best[1])
    best, best_cos = None, 0.0
    surface = next((run for run in view.surfaces if hit in run), None)
    if surface is None or len(surface) == count:
        return (x, y)
    for end, outside, turn in ((surface[0], (surface[0] - 1) % count, -1.0),
                               (surface[-1], (surface[-1] + 1) % count, 1.0)):
        r_end = view.ranges[end]
        if view.ranges[outside] <= r_end + 2.0 * radius:    # no corner there: a shadow
            continue
        corner = view.points[end]
        assert corner is not None           # a wall surface's beams all returned
        ex, ey = corner
        if r_end <= radius:
            continue
        a = turn * math.asin(min(1.0, radius / r_end))     # pass the corner at radius
        dx = (ex * math.cos(a) - ey * math.sin(a)) / r_end
        dy = (ex * math.sin(a) + ey * math.cos(a)) / r_end
        cos = dx * u[0] + dy * u[1]
        if cos > best_cos:
            best, best_cos = (dx, dy), cos
    if best is None:
        return (x, y)
    return (length * best[0], length * best[1])


def slide(step: Sequence[float], points: Sequence[Vector], radius: float) -> Vector:
    """The wall term: ``step`` projected onto the free space of a disk of ``radius`` among
    ``points`` (collide and slide; see the module docstring). Never longer than ``step``."""
    x, y = float(step[0]), float(step[1])
    total = math.hypot(x, y)
    if total == 0.0:
        return (0.0, 0.0)
    near = [p for p in points if math.hypot(*p) <= total + radius]
    if not near:
        return (x, y)
    px = py = 0.0               # where the path has got to
    rx, ry = x, y               # what is left of the step
    for _ in range(SLIDE_CONTACTS + 1):
        left = math.hypot(rx, ry)
        if left == 0.0:
            break
        u = (rx / left, ry / left)
        s, n = sweep(near, (px, py), u, radius, left)
        if n is None:
            px, py = px + rx, py + ry
            break
        s = max(s - _SKIN, 0.0)
        px, py = px + s * u[0], py + s * u[1]
        rx, ry = (left - s) * u[0], (left - s) * u[1]
        into = rx * n[0] + ry * n[1]
        if into < 0.0:              # remove the part of the rest that presses into the contact
            rx, ry = rx - into * n[0], ry - into * n[1]
    chord = math.hypot(px, py)
    if chord == 0.0:
        return (0.0, 0.0)
    u = (px / chord, py / chord)
    s, n = sweep(near, (0.0, 0.0), u, radius, chord)
    if n is not None:
        chord = max(s - _SKIN, 0.0)
    return (chord * u[0], chord * u[1])


def wall_term(step: Sequence[float], view: WallView, radius: float) -> Vector:
    """The step a robot asks for before its clamp, kept off its walls: turned toward an opening
    or round a corner where a wall blocks it (route), then slid along what it would touch
    (slide). Never longer than ``step``; the clamp of (1) and (2) comes after (controller.py)."""
    return slide(route(step, view, radius), view.obstacles, radius)
