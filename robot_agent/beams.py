"""Walls in a robot's own beams: what they say (which returns are walls, a passage's width and
axis, the openings between walls). Pure Python (no numpy: one robot is one small process), no IO, no clock.

Frame and units: the robot's own (at the origin, axes parallel to the world's), world lengths.
Beam b points along angle 2 pi b / B; its reading is the distance from the robot's centre to
the first thing it met, or the beam range where it met nothing ("no return").

What is a wall. A return is a point p_b = r_b u_b. Returns of neighbouring beams that lie close
together (a "run") belong to one surface. A wall is a long surface; another robot is a disk of
diameter D, whose run spans at most D plus twice the reading error from its first point. So a
run counts as a wall when some point of it lies at least ``3 D`` from its first point (two
touching disks reach 2 D + error: still not a wall). This needs no neighbour's position (whose
bearing may be 12 degrees off) and works whether or not disks block beams.

The width of the passage through the robot is the narrowest chord r_b + r_{b + B/2} over the
beam pairs whose two ends are a wall or no return (a chord ending on a robot says nothing about
the walls). Between parallel walls W apart, chord(theta) = W / |cos(theta - theta_n)|: the least
chord is W, read from the beam pair nearest the normal, too long by at most a factor
1 / cos(pi / B) (0.1 % at 72 beams), and off by at most twice the reading error.

The axis of the passage is the length-weighted mean direction of the wall runs' pieces near the
robot, taken modulo 180 degrees (doubled angles: a piece t contributes |t| (cos 2 phi, sin 2 phi)),
so the two walls of a corridor, traced in opposite senses, agree (``passage_axis``).

An opening ("gap", ``find_gaps``) is where the walls break and a beam passes through: a
passage's mouth seen from outside, before the robot is in it.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from robot_agent.vec import Vector

WALL_EXTENT_DIAMETERS = 3.0  # a run reaching this many D from its first point is a wall


@dataclass(frozen=True, slots=True)
class BeamRing:
    """The beams' unit directions and range (what a robot knows of its range finder)."""

    directions: tuple[Vector, ...]
    range: float

    @staticmethod
    def of(beams: int, range_max: float) -> BeamRing:
        if not (isinstance(beams, int) and beams >= 4 and beams % 2 == 0):
            raise ValueError(f"beams: must be an even integer >= 4, got {beams!r}")
        if not (math.isfinite(range_max) and range_max > 0.0):
            raise ValueError(f"range: must be a finite number > 0, got {range_max!r}")
        step = 2.0 * math.pi / beams
        return BeamRing(tuple((math.cos(b * step), math.sin(b * step)) for b in range(beams)),
                        float(range_max))

    @property
    def beams(self) -> int:
        return len(self.directions)


@dataclass(frozen=True, slots=True)
class Gap:
    """An opening between two wall surfaces (find_gaps): its narrowest segment a-b, from an end
    of one surface to the nearest return of the other."""

    a: Vector
    b: Vector
    width: float            # |b - a|
    middle: Vector
    axis: Vector            # unit: the passage's axis as its walls beyond a-b show it (else
    #                         across a-b), pointing from the robot toward the opening


@dataclass(frozen=True, slots=True)
class WallView:
    """One scan's beams, read: every return (walls and robots: obstacles for the wall term),
    which returns are walls, the passage's width through the robot and its axis."""

    points: tuple[Vector | None, ...]   # per beam: the return's point, None for no return
    wall: tuple[bool, ...]              # per beam: the return belongs to a wall
    width: float                        # narrowest wall-to-wall chord (inf: none seen)
    width_beam: int | None              # the beam b of that chord (its pair is b + B/2)
    pieces: tuple[Vector, ...]          # t = p_{b+1} - p_b of neighbouring wall returns near
    #                                     the robot: what a passage's axis is read from
    gaps: tuple[Gap, ...] = ()        # openings between walls (see find_gaps)
    surfaces: tuple[tuple[int, ...], ...] = ()   # wall surfaces: beam indices, counter-clockwise
    ranges: tuple[float, ...] = ()      # the readings

    @property
    def obstacles(self) -> list[Vector]:
        return [p for p in self.points if p is not None]


def _runs(returned: Sequence[bool], linked: Sequence[bool]) -> list[list[int]]:
    """Maximal runs of neighbouring returns (cyclic), beam indices in order; ``linked[b]``: the
    returns of beams b and b + 1 lie on one surface."""
    count = len(returned)
    if all(linked):
        return [list(range(count))]
    start = linked.index(False) + 1         # a run begins after a break
    runs, current = [], []
    for k in range(count):
        b = (start + k) % count
        if not returned[b]:
            continue
        current.append(b)
        if not linked[b]:
            runs.append(current)
            current = []
    if current:
        runs.append(current)
    return runs


def _explained(xs: list[float], ys: list[float], returned: list[bool],
               robots: Sequence[Sequence[float]], reach: float, error: float,
               scan_error: tuple[float, float]) -> list[bool]:
    """Per beam: its return lies where a sensed robot's disk may be. A scan point is off by up
    to dr in range and dtheta in bearing, so the disk's centre lies within dr + 2 |x| sin(dtheta/2)
    of it; the return within D/2 of the centre, and itself off by ``error``."""
    dr, half_angle = scan_error[0], math.sin(math.radians(scan_error[1]) / 2.0)
    out = [False] * len(xs)
    for kx, ky in ((k[0], k[1]) for k in robots):
        d = math.hypot(kx, ky)
        slack = reach + dr + 2.0 * d * half_angle + error
        for b in range(len(xs)):
            if returned[b] and not out[b] and math.hypot(xs[b] - kx, ys[b] - ky) <= slack:
                out[b] = True
    return out


def read_walls(ring: BeamRing, ranges: Sequence[float], diameter: float, error: float,
               axis_radius: float, robots: Sequence[Sequence[float]] = (),
               scan_error: tuple[float, float] = (0.0, 0.0)) -> WallView:
    """Read one scan's beams. ``diameter``: D, the robots' size; ``error``: the bound on a
    reading's error; ``axis_radius``: only wall pieces this close feed the axis; ``robots``:
    the scan's points, with their errors' bounds ``scan_error`` = (range, bearing degrees): a
    return where one of them may be is a robot, never a wall (a robot touching a wall would
    otherwise join the wall's run)."""
    count = ring.beams
    if len(ranges) != count:
        raise ValueError(f"ranges: {len(ranges)} readings for {count} beams")
    limit = ring.range * (1.0 - 1e-9)   # a no return decodes within an ulp of the range
    returned = [r < limit for r in ranges]
    xs = [r * u[0] for r, u in zip(ranges, ring.directions)]
    ys = [r * u[1] for r, u in zip(ranges, ring.directions)]
    robot = _explained(xs, ys, returned, robots, diameter / 2.0, error, scan_error)
    # Neighbouring returns of one surface lie about r * (2 pi / B) apart (more at a slant):
    # three beam spacings, and never less than D, link them; each reading may be off by error.
    slant = 3.0 * 2.0 * math.pi / count
    floor = diameter + 2.0 * error
    linked, gaps = [False] * count, [0.0] * count
    for b in range(count):
        c = b + 1 if b + 1 < count else 0
        if returned[b] and returned[c]:
            gap = math.hypot(xs[c] - xs[b], ys[c] - ys[b])
            gaps[b] = gap
            linked[b] = gap <= max(floor, slant * max(ranges[b], ranges[c]) + 2.0 * error)
    wall = [False] * count
    if any(returned):
        reach = WALL_EXTENT_DIAMETERS * diameter
        for run in _runs(returned, linked):
            x0, y0 = xs[run[0]], ys[run[0]]
            if len(run) == count or any(math.hypot(xs[b] - x0, ys[b] - y0) >= reach for b in run):
                for b in run:
                    wall[b] = not robot[b]
    width, width_beam = math.inf, None
    half = count // 2
    for b in range(half):
        e = b + half
        if (wall[b] or not returned[b]) and (wall[e] or not returned[e]):
            chord = ranges[b] + ranges[e]
            if chord < width:
                width, width_beam = chord, b
    pieces = []
    for b in range(count):
        c = b + 1 if b + 1 < count else 0
        if (wall[b] and wall[c] and linked[b] and gaps[b] > 0.0
                and max(ranges[b], ranges[c]) <= axis_radius):
            pieces.append((xs[c] - xs[b], ys[c] - ys[b]))
    points = tuple((x, y) if ok else None for x, y, ok in zip(xs, ys, returned))
    surfaces = wall_surfaces(wall, linked)
    openings = find_gaps(xs, ys, ring.directions, surfaces, diameter)
    return WallView(points, tuple(wall), width, width_beam, tuple(pieces), openings, surfaces,
                    tuple(ranges))


def wall_surfaces(wall: Sequence[bool], linked: Sequence[bool]) -> tuple[tuple[int, ...], ...]:
    """Maximal sequences of neighbouring wall returns (beam indices, counter-clockwise); one
    surface of every beam where walls surround the robot unbroken."""
    count = len(wall)
    start = next((b for b in range(count) if not wall[b] or not linked[b - 1] or not wall[b - 1]), None)
    if start is None:
        return (tuple(range(count)),) if count and all(wall) else ()
    surfaces, current = [], []
    for k in range(count):
        b = (start + k) % count
        if wall[b]:
            current.append(b)
        nxt = (b + 1) % count
        if current and not (wall[b] and wall[nxt] and linked[b]):
            surfaces.append(tuple(current))
            current = []
    if current:
        surfaces.append(tuple(current))
    return tuple(surfaces)


def find_gaps(xs: list[float], ys: list[float], dirs: Sequence[Vector],
              surfaces: Sequence[Sequence[int]], diameter: float) -> tuple[Gap, ...]:
    count = len(xs)
    out = []
    for i, surface in enumerate(surfaces):
        if len(surfaces) < 2:
            break
        following = surfaces[(i + 1) % len(surfaces)]
        end, begin = surface[-1], following[0]
        ax, ay, bx, by = xs[end], ys[end], xs[begin], ys[begin]
        # Is it open? The segment a-b as the line n . x = c: a beam between them reaches
        # r - c / (n . u) beyond it. Through an opening one reaches farther than the opening is
        # wide (into the passage; a no return reads the range: deep); a wall seen on both
        # sides of a robot's shadow reads around the line, and a corner cut by a-b (its two
        # walls split by a shadow) at most |a - b| / 2 beyond it.
        span = math.hypot(bx - ax, by - ay)
        if span == 0.0:
            continue
        nx, ny = -(by - ay) / span, (bx - ax) / span
        c = nx * ax + ny * ay
        if c < 0.0:
            nx, ny, c = -nx, -ny, -c
        deeper, b = False, (end + 1) % count
        if b == begin:          # neighbouring beams: an edge with a far wall seen behind it
            deeper = abs(math.hypot(ax, ay) - math.hypot(bx, by)) > 2.0 * diameter
        depth = max(diameter, span)
        while b != begin:
            cos = nx * dirs[b][0] + ny * dirs[b][1]
            if cos > 0.0 and nx * xs[b] + ny * ys[b] - c > depth * cos:
                deeper = True
                break
            b = (b + 1) % count
        if not deeper:
            continue
        # How narrow? a and b are where the beams lost the walls, often one a corner and the
        # other deep along the far wall: the width is the least distance from either end to
        # the other surface, and the axis runs across that shortest segment.
        best = (span, (ax, ay), (bx, by))
        for (px, py), other in (((ax, ay), following), ((bx, by), surface)):
            for q in other:
                d = math.hypot(xs[q] - px, ys[q] - py)
                if d < best[0]:
                    best = (d, (px, py), (xs[q], ys[q]))
        width, (px, py), (qx, qy) = best
        if width <= diameter:
            continue
        mx, my = (px + qx) / 2, (py + qy) / 2
        ex, ey = -(qy - py) / width, (qx - px) / width      # across p-q
        if ex * mx + ey * my < 0.0:                         # away from the robot's side
            ex, ey = -ex, -ey
        # The passage's own axis: the walls that go on beyond p-q (its inside, as far as the
        # robot sees into it) near the opening; across p-q where it sees none of them.
        beyond = ex * px + ey * py + diameter      # (the faces lie on the line, read with noise)
        inside = [(xs[s2] - xs[s1], ys[s2] - ys[s1]) for run in (surface, following)
                  for s1, s2 in zip(run, run[1:])
                  if ex * (xs[s1] + xs[s2]) / 2 + ey * (ys[s1] + ys[s2]) / 2 > beyond
                  and math.hypot((xs[s1] + xs[s2]) / 2 - mx, (ys[s1] + ys[s2]) / 2 - my) <= 3.0 * width]
        doubled, length = passage_axis(inside)
        # (pieces at right angles cancel: no axis, as for no pieces at all)
        e = (axis_of(doubled) if length > 0.0 else None) or (ex, ey)
        if e[0] * mx + e[1] * my < 0.0:                     # toward the opening
            e = (-e[0], -e[1])
        out.append(Gap((px, py), (qx, qy), width, (mx, my), e))
    return tuple(out)


def passage_axis(pieces: Sequence[Vector], reference: Vector | None = None,
                 max_angle_deg: float = 45.0) -> tuple[tuple[float, float], float]:
    """The length-weighted doubled-angle sum of wall ``pieces``, sum |t| (cos 2 phi, sin 2 phi),
    and the length it rests on. With a ``reference`` direction (unit), only pieces within
    ``max_angle_deg`` of it (either way: an axis has no sign) count: a lined-up robot follows
    its passage's walls, not the faces across it at a mouth."""
    c2 = s2 = length = 0.0
    cos_max = math.cos(math.radians(max_angle_deg))
    for tx, ty in pieces:
        piece = math.hypot(tx, ty)
        if reference is not None and abs(tx * reference[0] + ty * reference[1]) < cos_max * piece:
            continue
        c2 += (tx * tx - ty * ty) / piece       # |t| cos 2 phi
        s2 += 2.0 * tx * ty / piece             # |t| sin 2 phi
        length += piece
    return (c2, s2), length


def axis_of(doubled: tuple[float, float]) -> Vector | None:
    """The unit axis (modulo 180 degrees, returned with angle in (-90, 90]) of a doubled-angle
    vector (cos 2 phi, sin 2 phi) times any weight; None for the zero vector."""
    c2, s2 = doubled
    if c2 == 0.0 and s2 == 0.0:
        return None
    phi = 0.5 * math.atan2(s2, c2)
    return (math.cos(phi), math.sin(phi))
