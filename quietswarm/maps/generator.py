"""Corridor maps no one tuned for: seeded families of passages, each a scenario in three
switching modes (docs/autonomous.md).

    m = corridor_map("bend", seed=3)        # geometry, start and the leader's path
    m.scenario("autonomous")                # the checked Scenario (also "preloaded", "none")
    m.scenario_dict("preloaded")            # the same as a TOML-shaped dict (swarm maps writes it)

Every map: an arena 90 high, a group of ``size`` robots (default 10: a jittered 3 x 3 block and
the leader ahead of it, as in the paper's corridor run; other sizes a jittered grid as near
square as fits, its right column where the 3 x 3's is) on the left, and one or two passages across a barrier
that fills the rest of the arena's height. A passage is a centreline polyline with a width at
each vertex; its walls are the centreline offset both ways (mitred at bends), and the faces of
the barrier run from the walls' ends to the arena's top and bottom. The leader's path runs along
every centreline and ends 60 past the last exit (turning parallel to x after 20 where the exit
slants). The sensing and steering are the paper's
(dmax 30, dr 0.9, 12 deg, D 1.5; costs (6) with d0 10 and (10) with d1 4, beta 0.02; gamma 0.12)
with a 72-beam range finder, the same in every mode; only the switching differs:
- "autonomous": no switch plan; [autonomous] with its defaults (robot_agent/autoswitch.py);
- "preloaded": a plan placed by a simple rule from the map: a line along each leg's axis from
  PRE units before the mouth (a half-plane across the axis), a new direction at each bend (the
  half-plane through the vertex along the bisector), amorphous again POST units past the exit;
  where two passages are closer than PRE + POST the group stays in line between them;
- "none": amorphous only;
- "autonomous_corners": [autonomous] with round_corners and passage_width 16, the rule for long
  lines and sharp corners (docs/autonomous.md).
Families: straight corridors 3, 5, 7 and 10 D wide; "offset" (a corridor at 20-40 deg to the
leader's first heading, entered after a turn); "bend" (a bend of 30-50 deg inside); "double"
(two corridors in a row, laterally shifted); "funnel" (walls converging from 4 times the width);
"sharp_bend" (a zig-zag: two corners of 90-120 deg, out and back, 3-8 D wide); "s_bend" (two
opposite arcs of 45-75 deg, radius 12-20, in 15-deg chords, 3-8 D wide).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swarm_contract.errors import BadInput
from swarm_contract.scenario import Scenario, parse_scenario

D = 1.5                     # the paper's robot diameter
HALF_HEIGHT = 45.0          # the arena: y in [-45, 45]
START_X = -85.0             # the start block's centre
STEP_LENGTH = 0.5           # the leader's speed, units a period (as in the paper's corridor run)
END_PAST_EXIT = 60.0
PRE, POST = 40.0, 40.0      # the pre-loaded rule's distances before a mouth and past an exit
MODES = ("autonomous", "preloaded", "none")
CORNERS_MODE = "autonomous_corners"     # autonomous with [autonomous] round_corners, measured beside today's rule
ALL_MODES = MODES + (CORNERS_MODE,)
CORNERS_PASSAGE = 16.0      # ... and [autonomous] passage_width: a 10 D corridor (15) counts as a passage
FAMILIES = ("straight_3D", "straight_5D", "straight_7D", "straight_10D", "offset", "bend",
            "double", "funnel", "sharp_bend", "s_bend")
SIZES = (5, 10, 20, 40)     # the study's group sizes (docs/autonomous.md)
X_MIN = -100.0              # the arena's left end, unless a large group's block needs more

Point = tuple[float, float]


@dataclass(frozen=True)
class Passage:
    centre: tuple[Point, ...]       # centreline, mouth first
    widths: tuple[float, ...]       # the width at each centreline vertex

    @property
    def mouth(self) -> Point:
        return self.centre[0]

    @property
    def exit(self) -> Point:
        return self.centre[-1]

    def axes(self) -> list[Point]:
        """Unit direction of each leg, mouth to exit."""
        return [_unit(np.subtract(b, a)) for a, b in zip(self.centre, self.centre[1:])]

    def walls(self) -> list[tuple[Point, Point]]:
        """The passage's two side walls and its barrier's four faces, as segments."""
        c, axes = np.array(self.centre, dtype=float), self.axes()
        normals = [np.array([-t[1], t[0]]) for t in axes]
        left, right = [], []
        for i, point in enumerate(c):
            if i == 0 or i == len(c) - 1:
                m = normals[0] if i == 0 else normals[-1]
            else:           # the mitre: its projection on both legs' normals is 1
                a, b = normals[i - 1], normals[i]
                m = (a + b) / (1.0 + float(a @ b))
            left.append(point + self.widths[i] / 2 * m)
            right.append(point - self.widths[i] / 2 * m)
        segs = [(tuple(p), tuple(q)) for side in (left, right) for p, q in zip(side, side[1:])]
        for side, edge in ((left, HALF_HEIGHT), (right, -HALF_HEIGHT)):
            for end in (side[0], side[-1]):
                segs.append(((float(end[0]), edge), tuple(end)))
        return [((float(a[0]), float(a[1])), (float(b[0]), float(b[1]))) for a, b in segs]


@dataclass(frozen=True)
class CorridorMap:
    family: str
    seed: int
    passages: tuple[Passage, ...]
    start: tuple[Point, ...]        # slot i's start; the last slot is the leader
    waypoints: tuple[Point, ...]    # the leader's path
    x_max: float                    # the arena's right end
    x_min: float = X_MIN            # the arena's left end

    @property
    def last_exit(self) -> tuple[Point, Point]:
        """(exit point, axis there) of the last passage: "passed" means beyond it."""
        p = self.passages[-1]
        return p.exit, p.axes()[-1]

    def walls(self) -> list[tuple[Point, Point]]:
        h, x0, x1 = HALF_HEIGHT, self.x_min, self.x_max
        arena = [((x0, -h), (x1, -h)), ((x1, -h), (x1, h)), ((x1, h), (x0, h)), ((x0, h), (x0, -h))]
        return arena + [seg for p in self.passages for seg in p.walls()]

    @property
    def size(self) -> int:
        return len(self.start)

    def path_length(self) -> float:
        pts = np.array((self.start[-1],) + self.waypoints)
        return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())

    def step_cap(self) -> int:
        """3 x the path at the leader's speed, and for a group above 10, 3 x the time the leader
        takes to cover a line's length d1 (4) per extra robot (a longer line takes longer in)."""
        extra = 4.0 * max(0, self.size - 10)
        return int(math.ceil(3.0 * self.path_length() / STEP_LENGTH)) + int(math.ceil(3.0 * extra / STEP_LENGTH))

    def scenario_dict(self, mode: str) -> dict:
        if mode not in ALL_MODES:
            raise BadInput(f"mode: must be one of {', '.join(ALL_MODES)}, got {mode!r}")
        costs: dict = {"amorphous": {"kind": "spacing", "d0": 10.0}}
        group: dict = {"name": "all", "slots": "all", "initial": "amorphous"}
        if mode == "preloaded":
            switches, lines = preloaded_plan(self)
            costs.update(lines)
            group["switches"] = switches
        raw = {
            "name": f"{self.family}-{self.seed}-{mode}" + ("" if self.size == 10 else f"-n{self.size}"),
            "description": f"map family {self.family}, seed {self.seed}, switching {mode}"
                           + ("" if self.size == 10 else f", {self.size} robots") + " "
                           "(quietswarm.maps.corridor_map)",
            "run": {"dt_s": 0.04, "steps": self.step_cap(),
                    "seed": self.seed},
            "sensing": {"dmax": 30.0, "range_error": 0.9, "angle_error_deg": 12.0,
                        "robot_diameter": D, "occlusion": "cone", "fix_error": 0.5},
            "world": {"walls": [[list(a), list(b)] for a, b in self.walls()]},
            "robots": {"leader": len(self.start) - 1, "positions": [list(p) for p in self.start]},
            "leader": {"waypoints": [list(p) for p in self.waypoints], "step_length": STEP_LENGTH,
                       "tolerance": 1.0},
            "steering": {"gamma": 0.12, "robust_clamp": True},
            "costs": costs,
            "groups": [group],
            "rangefinder": {"beams": 72},
        }
        if mode == "autonomous":
            raw["autonomous"] = {}
        elif mode == CORNERS_MODE:
            raw["autonomous"] = {"round_corners": True, "passage_width": CORNERS_PASSAGE}
        return raw

    def scenario(self, mode: str, **overrides) -> Scenario:
        return parse_scenario(self.scenario_dict(mode), default_name=f"{self.family}-{self.seed}",
                              **overrides)


def _unit(v) -> Point:
    v = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(v))
    return (float(v[0] / n), float(v[1] / n))


def _line_cost(direction: Point) -> dict:
    return {"kind": "line", "d1": 4.0, "beta": 0.02, "direction": [direction[0], direction[1]]}


def _halfplane(point, normal) -> dict:
    return {"kind": "halfplane", "point": [float(point[0]), float(point[1])],
            "normal": [float(normal[0]), float(normal[1])]}


def preloaded_plan(m: CorridorMap) -> tuple[list[dict], dict]:
    """The simple rule's switches and the line costs they name (see the module docstring)."""
    switches: list[dict] = []
    costs: dict[str, dict] = {}

    def line(direction: Point) -> str:
        name = f"line_{len(costs)}"
        costs[name] = _line_cost(direction)
        return name

    passages = m.passages
    for k, p in enumerate(passages):
        axes = p.axes()
        gap_before = (k > 0 and float(np.dot(np.subtract(p.mouth, passages[k - 1].exit), axes[0]))
                      < PRE + POST)
        if not gap_before:      # line up PRE before the mouth (else still in line from before)
            at = np.subtract(p.mouth, np.multiply(PRE, axes[0]))
            switches.append({"at": _halfplane(at, axes[0]), "cost": line(axes[0])})
        elif passages[k - 1].axes()[-1] != axes[0]:     # a new direction halfway between
            mid = np.add(p.mouth, passages[k - 1].exit) / 2
            switches.append({"at": _halfplane(mid, axes[0]), "cost": line(axes[0])})
        for i in range(1, len(axes)):   # bends: the half-plane through the vertex, bisector normal
            if axes[i] != axes[i - 1]:
                switches.append({"at": _halfplane(p.centre[i], _unit(np.add(axes[i - 1], axes[i]))),
                                 "cost": line(axes[i])})
        nxt = passages[k + 1] if k + 1 < len(passages) else None
        if nxt is None or float(np.dot(np.subtract(nxt.mouth, p.exit), axes[-1])) >= PRE + POST:
            at = np.add(p.exit, np.multiply(POST, axes[-1]))
            switches.append({"at": _halfplane(at, axes[-1]), "cost": "amorphous"})
    return switches, costs


# ---------------------------------------------------------------- the families


def block_shape(followers: int) -> tuple[int, int]:
    """(rows, columns) of the start grid: as near square as holds ``followers`` (9: 3 x 3)."""
    rows = math.ceil(math.sqrt(followers))
    return rows, math.ceil(followers / rows)


def _start(rng: np.random.Generator, y: float, size: int = 10) -> tuple[Point, ...]:
    """``size - 1`` followers in a jittered grid 8 apart, rows centred on y, the right column at
    START_X + 8 (for 10 robots the 3 x 3 block centred at (START_X, y)), and the leader 11 ahead."""
    rows, cols = block_shape(size - 1)
    lim = HALF_HEIGHT - 5.0 - 4.0 * (rows - 1)       # the block stays inside the arena
    y = min(max(y, -lim), lim)
    cells = [(8.0 * ((rows - 1) / 2 - i), 8.0 - 8.0 * (cols - 1 - j)) for i in range(rows) for j in range(cols)]
    block = [(START_X + dx + rng.uniform(-1, 1), y + dy + rng.uniform(-1, 1)) for dy, dx in cells[:size - 1]]
    return tuple((float(a), float(b)) for a, b in block) + ((START_X + 19.0, float(y)),)


def _straight(rng, width: float, angle_deg: float = 0.0, x0=None, y0=None,
              length=None) -> Passage:
    x0 = rng.uniform(-25.0, -5.0) if x0 is None else x0
    y0 = rng.uniform(-10.0, 10.0) if y0 is None else y0
    length = rng.uniform(30.0, 50.0) if length is None else length
    a = math.radians(angle_deg)
    end = (x0 + length * math.cos(a), y0 + length * math.sin(a))
    return Passage(((float(x0), float(y0)), (float(end[0]), float(end[1]))), (width, width))


def _end_of(p: Passage) -> tuple[Point, ...]:
    """The path past the last exit: END_PAST_EXIT along the exit's axis, or, where that axis
    slants (it would leave the arena), 20 along it and the rest parallel to x."""
    e, t = p.exit, p.axes()[-1]
    if abs(t[1]) < 0.2:
        return ((e[0] + END_PAST_EXIT * t[0], e[1] + END_PAST_EXIT * t[1]),)
    out = (e[0] + 20.0 * t[0], e[1] + 20.0 * t[1])
    return (out, (out[0] + END_PAST_EXIT - 20.0, out[1]))


def _polyline(start: Point, headings_deg, lengths) -> tuple[Point, ...]:
    """The points from ``start`` along legs of the given headings and lengths."""
    pts = [(float(start[0]), float(start[1]))]
    for h, length in zip(headings_deg, lengths):
        a = math.radians(h)
        x, y = pts[-1]
        pts.append((float(x + length * math.cos(a)), float(y + length * math.sin(a))))
    return tuple(pts)


def _sharp_bend(rng) -> Passage:
    """A zig-zag: +x, a corner of 90-120 deg, a leg, the same corner back to +x. The legs are long
    enough that the barrier's faces (vertical from the walls' ends) cross no leg."""
    w = float(rng.uniform(3.0, 8.0)) * D
    sign = float(rng.choice([-1.0, 1.0]))
    turn = float(rng.uniform(90.0, 120.0))
    leg2 = float(rng.uniform(25.0, 35.0))
    back = leg2 * max(0.0, -math.cos(math.radians(turn)))       # how far leg 2 runs back in x
    leg1 = back + w + float(rng.uniform(12.0, 20.0))
    leg3 = back + w + float(rng.uniform(15.0, 25.0))
    rise = leg2 * math.sin(math.radians(turn))
    x0, y0 = float(rng.uniform(-30.0, -15.0)), -sign * rise / 2 + float(rng.uniform(-4.0, 4.0))
    centre = _polyline((x0, y0), (0.0, sign * turn, 0.0), (leg1, leg2, leg3))
    return Passage(centre, (w,) * len(centre))


def _s_bend(rng) -> Passage:
    """Two opposite arcs of 45-75 deg and radius 12-20 (chords of at most 15 deg), 10-15 straight
    before, between and after."""
    w = float(rng.uniform(3.0, 8.0)) * D
    sign = float(rng.choice([-1.0, 1.0]))
    arc, radius = float(rng.uniform(45.0, 75.0)), float(rng.uniform(12.0, 20.0))
    pieces = math.ceil(arc / 15.0)
    chord = 2.0 * radius * math.sin(math.radians(arc / pieces) / 2.0)
    step = arc / pieces
    headings = ([0.0] + [sign * step * (k + 0.5) for k in range(pieces)] + [sign * arc]
                + [sign * (arc - step * (k + 0.5)) for k in range(pieces)] + [0.0])
    straight = [float(rng.uniform(10.0, 15.0)) for _ in range(3)]
    lengths = [straight[0]] + [chord] * pieces + [straight[1]] + [chord] * pieces + [straight[2]]
    rise = sum(length * math.sin(math.radians(h)) for h, length in zip(headings, lengths))
    x0, y0 = float(rng.uniform(-30.0, -15.0)), -rise / 2 + float(rng.uniform(-4.0, 4.0))
    centre = _polyline((x0, y0), headings, lengths)
    return Passage(centre, (w,) * len(centre))


def corridor_map(family: str, seed: int, size: int = 10) -> CorridorMap:
    """One map of ``family`` (FAMILIES), its geometry drawn from ``seed`` (stream [seed, 11]),
    with ``size`` robots (the geometry does not depend on it: the start is drawn last)."""
    if family not in FAMILIES:
        raise BadInput(f"family: must be one of {', '.join(FAMILIES)}, got {family!r}")
    if type(seed) is not int or seed < 0:
        raise BadInput(f"seed: must be a non-negative integer, got {seed!r}")
    if type(size) is not int or not 2 <= size <= 64:
        raise BadInput(f"size: must be an integer from 2 to 64, got {size!r}")
    rng = np.random.default_rng([seed, 11])
    narrow = lambda: float(rng.uniform(3.0, 6.0)) * D      # noqa: E731 (the non-straight widths)
    via: tuple[Point, ...]
    passages: tuple[Passage, ...]
    if family.startswith("straight_"):
        p = _straight(rng, float(family[len("straight_"):-1]) * D)
        start, via = _start(rng, p.mouth[1] + rng.uniform(-3.0, 3.0), size), ()
        passages = (p,)
    elif family == "offset":
        angle = float(rng.choice([-1.0, 1.0]) * rng.uniform(20.0, 40.0))
        p = _straight(rng, narrow(), angle, length=rng.uniform(30.0, 45.0),
                      y0=-math.copysign(rng.uniform(10.0, 20.0), angle))
        t = p.axes()[0]
        approach = (p.mouth[0] - 20.0 * t[0], p.mouth[1] - 20.0 * t[1])
        start = _start(rng, float(np.clip(approach[1] + math.copysign(rng.uniform(10.0, 20.0), angle),
                                          -25.0, 25.0)), size)
        via, passages = (approach,), (p,)
    elif family == "bend":
        w, turn = narrow(), math.radians(rng.choice([-1.0, 1.0]) * rng.uniform(30.0, 50.0))
        x0, y0 = rng.uniform(-25.0, -10.0), -math.copysign(rng.uniform(5.0, 15.0), turn)
        leg1, leg2 = rng.uniform(20.0, 30.0), rng.uniform(20.0, 30.0)
        bend = (x0 + leg1, y0)
        end = (bend[0] + leg2 * math.cos(turn), bend[1] + leg2 * math.sin(turn))
        p = Passage(((float(x0), float(y0)), (float(bend[0]), float(bend[1])),
                     (float(end[0]), float(end[1]))), (w, w, w))
        start, via, passages = _start(rng, y0 + rng.uniform(-3.0, 3.0), size), (), (p,)
    elif family == "double":
        p1 = _straight(rng, narrow(), x0=rng.uniform(-35.0, -20.0), length=rng.uniform(20.0, 30.0))
        chamber = rng.uniform(30.0, 50.0)
        y2 = float(np.clip(p1.exit[1] + rng.choice([-1.0, 1.0]) * rng.uniform(10.0, 20.0), -20.0, 20.0))
        p2 = _straight(rng, narrow(), x0=p1.exit[0] + chamber, y0=y2, length=rng.uniform(20.0, 30.0))
        start, via, passages = _start(rng, p1.mouth[1] + rng.uniform(-3.0, 3.0), size), (), (p1, p2)
    elif family in ("sharp_bend", "s_bend"):
        p = (_sharp_bend if family == "sharp_bend" else _s_bend)(rng)
        start, via, passages = _start(rng, p.mouth[1] + rng.uniform(-3.0, 3.0), size), (), (p,)
    else:   # funnel
        w = narrow()
        x0, y0 = rng.uniform(-30.0, -15.0), rng.uniform(-8.0, 8.0)
        taper, length = rng.uniform(20.0, 30.0), rng.uniform(20.0, 30.0)
        p = Passage(((float(x0), float(y0)), (float(x0 + taper), float(y0)),
                     (float(x0 + taper + length), float(y0))), (min(4.0 * w, 40.0), w, w))
        start, via, passages = _start(rng, y0 + rng.uniform(-3.0, 3.0), size), (), (p,)
    waypoints = via + tuple(pt for p in passages for pt in p.centre) + _end_of(passages[-1])
    x_max = max(pt[0] for pt in waypoints) + 15.0
    x_min = min(X_MIN, min(pt[0] for pt in start) - 6.0)
    return CorridorMap(family, seed, passages, start,
                       tuple((float(a), float(b)) for a, b in waypoints), float(x_max), float(x_min))
