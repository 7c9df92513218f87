"""Autonomous switching: a follower decides alone, from its own beams, when to line up and along
which direction, and when to return to its open-space cost (the paper's future work, section VI).
Pure functions of (state, this period's beams, the robot's own last step): no IO, no clock, no
randomness, no pre-loaded location, no communication, no knowledge of who leads.

The rule (docs/autonomous.md says why each part is there):
- Two readings of narrowness (robot_agent/beams.py): ``width``, the narrowest wall-to-wall chord
  through the robot (it is in a passage), and the width of the narrowest opening ahead within
  ``lookahead`` (a passage's mouth seen from outside; "ahead": on the side the robot has long
  been moving to, DRIFT_GAIN). The mode follows the narrower of the two. With
  ``passage_width`` (wider than narrow_width) a chord that wide counts as a passage, and is read
  against the thresholds that much narrower: 20 or 40 robots go through a 10 D corridor (15)
  amorphous too slowly, while an opening that wide, seen from outside, is no reason to line up.
- Mode. Open, a robot counts the periods in a row with a reading <= narrow_width and lines up
  when the count reaches enter_periods; lined up, it counts those >= wide_width and returns to
  its group's initial cost when that count reaches leave_periods; any other reading resets the
  count. Lined up, an opening ahead within 3/4 of the lookahead still counts as narrow (the
  line keeps its shape into the next passage), and a robot that lined up for an opening does
  not count wide readings before it has been in a narrow place itself, for up to
  HOLD_FACTOR x leave_periods (a line's tail waits outside longer than leave_periods).
- Hysteresis, two guarantees (tests/test_autoswitch_math.py checks both):
  (a) whatever the readings, a return comes at least leave_periods after the line-up before it,
      and two line-ups are at least enter_periods + leave_periods apart (a flip resets the
      count; holding only delays a return);
  (b) if the true reading stays put and each reading is within +-noise of it, with
      wide_width - narrow_width > 2 noise, the mode flips at most once: a line-up needs a
      reading <= narrow_width, so the truth is <= narrow_width + noise < wide_width - noise,
      and then no reading can reach wide_width (and the other way round).
  A chord is two readings, so its noise is 2 x a reading's error bound; the loader asks for
  wide_width - narrow_width > 4 x that bound (swarm_contract/wall_specs.py).
- Direction. Lining up for an opening ahead, e_l is the way the robot has lately been going
  (MOTION_GAIN: where its group draws it; the way to the opening if it has hardly moved),
  not the opening's own axis: from outside, the far wall of a mouth is partly hidden. Lining
  up inside a passage, e_l is the passage's axis (beams.passage_axis), its sign the way the
  robot has been going. In line, e_l follows the axis smoothed over periods (AXIS_GAIN, on
  doubled angles: an axis has no sign), read only where the robot is in a passage (or across
  the opening ahead: elsewhere the walls in reach are faces and arena sides), and keeps the
  side of the e_l before (e_l . e_l_before >= 0): it turns with a bend and never reverses.
- With ``corners`` ([autonomous] round_corners, the rule for long lines and sharp corners):
  lining up for an opening, e_l is the way to it and keeps turning toward it until the robot has
  been in the passage (turn_toward); in a passage e_l keeps the signed axis of its leg
  (turn_heading); and the controller drops the part of a lined-up step back along e_l
  (never_back): in a crowd of 20 or more, robots backing off the one ahead drove the group
  back till every link was taut.
Every step is still clamped by (1) and (2) afterwards (robot_agent/controller.py): which cost the
rule picks changes where a robot wants to go, never how far the clamp lets it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from robot_agent.vec import Vector
from robot_agent.beams import WallView, axis_of, passage_axis

AXIS_GAIN = 0.3       # weight of this period's axis in the smoothed one
MOTION_GAIN = 0.05    # weight of this period's own step in the remembered motion (~20 periods)
DRIFT_GAIN = 0.01     # ... in the slow memory that says which openings are ahead (~100 periods)
MOVING = 0.05         # below this remembered speed (units a period) a robot counts as still
MIN_DRIFT = 0.05      # ... and below this slow-memory speed it has no "ahead"
STAY_FRACTION = 0.75  # lined up, an opening ahead within this share of the lookahead counts
HOLD_FACTOR = 4       # a line-up for an opening holds wide readings for this x leave_periods
TURN_COS = math.cos(math.radians(45.0))  # corners: an axis further than this from e_l is a turn
BEHIND_SHARE = 0.8    # corners: this share of the old leg's walls lies behind a robot that has left it


@dataclass(frozen=True, slots=True)
class SwitchRule:
    """The thresholds (world units) and counts (periods) of the rule; see the module docstring."""

    narrow_width: float
    wide_width: float
    enter_periods: int
    leave_periods: int
    lookahead: float = 24.0
    corners: bool = False       # [autonomous] round_corners: e_l turns at sharp corners (turn_heading)
    diameter: float = 1.5       # the robots' D (turn_heading: a new leg is wider than 2 D)
    passage_width: float | None = None  # the chord through the robot that counts as in a passage
    #                                     (default narrow_width; openings ahead keep narrow_width)

    @property
    def passage(self) -> float:
        """The chord at most which a robot counts as in a passage."""
        return self.narrow_width if self.passage_width is None else self.passage_width

    def __post_init__(self) -> None:
        if not (0.0 < self.narrow_width < self.wide_width and math.isfinite(self.wide_width)):
            raise ValueError(f"need 0 < narrow_width < wide_width, got {self.narrow_width!r}, "
                             f"{self.wide_width!r}")
        if self.passage_width is not None and not self.passage_width >= self.narrow_width:
            raise ValueError(f"need passage_width >= narrow_width, got {self.passage_width!r}")
        for name in ("enter_periods", "leave_periods"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{name}: must be an integer >= 1, got {value!r}")


def next_mode(narrow: bool, streak: int, width: float, rule: SwitchRule,
              hold: bool = False) -> tuple[bool, int]:
    """One period of the hysteresis: (in line?, the count of readings in a row for a change).
    ``hold``: in line, a wide reading does not count this period (it cannot make a flip, only
    delay one)."""
    arguing = (width >= rule.wide_width and not hold) if narrow else width <= rule.narrow_width
    streak = streak + 1 if arguing else 0
    if streak >= (rule.leave_periods if narrow else rule.enter_periods):
        return not narrow, 0
    return narrow, streak


def choose_sign(axis: Vector, previous: Vector | None, motion: Vector) -> Vector:
    """``axis`` or its opposite: the side of ``previous`` if there is one, else the side the
    robot has been moving to; a tie (no motion across the axis at all) takes +axis."""
    ref = previous if previous is not None else motion
    along = axis[0] * ref[0] + axis[1] * ref[1]
    return (-axis[0], -axis[1]) if along < 0.0 else axis


@dataclass(frozen=True, slots=True)
class AutoState:
    """What a robot remembers between periods for the rule (all its own, nothing of others)."""

    narrow: bool = False                    # lined up
    streak: int = 0                         # readings in a row that argue for a change
    axis: tuple[float, float] = (0.0, 0.0)  # smoothed doubled-angle axis
    heading: Vector | None = None           # e_l while lined up, None in the open
    motion: Vector = (0.0, 0.0)             # smoothed own steps, robot frame (= world axes)
    inside: bool = False                    # lined up, and been in the passage since
    age: int = 0                            # periods lined up
    drift: Vector = (0.0, 0.0)              # own steps smoothed slowly: where it has been going
    leg: Vector | None = None               # round_corners: the signed axis of the leg followed


def _doubled(e: Vector) -> tuple[float, float]:
    return (e[0] * e[0] - e[1] * e[1], 2.0 * e[0] * e[1])


def gap_ahead(view: WallView, drift: Vector, motion: Vector,
              reach: float, toward: bool = False) -> tuple[float, Vector] | None:
    """The narrowest opening (beams.find_gaps) whose middle lies within ``reach`` on the side
    ``drift`` (where the robot has long been going) points to: (its width, the direction to
    line up along: the way the robot has lately been going, ``motion``, or, if it has hardly
    moved or with ``toward`` (round_corners), the way to the opening), or None."""
    if math.hypot(drift[0], drift[1]) < MIN_DRIFT:
        return None                 # it has not been going anywhere: nothing is ahead
    best = None
    for g in view.gaps:
        mx, my = g.middle
        dist = math.hypot(mx, my)
        if mx * drift[0] + my * drift[1] > 0.0 and 0.0 < dist <= reach:
            if best is None or g.width < best[0]:
                best = (g.width, (mx / dist, my / dist))
    if best is None:
        return None
    speed = math.hypot(motion[0], motion[1])
    if speed > MOVING and not toward:
        return best[0], (motion[0] / speed, motion[1] / speed)
    return best


def wall_pieces(view: WallView, reach: float) -> list[tuple[Vector, Vector]]:
    """(piece t = q - p, its middle) of neighbouring returns of one wall surface, both within
    ``reach``: the walls a passage's axis is read from, with where they lie."""
    out: list[tuple[Vector, Vector]] = []
    for run in view.surfaces:
        for b1, b2 in zip(run, run[1:]):
            p, q = view.points[b1], view.points[b2]
            if p is None or q is None or max(view.ranges[b1], view.ranges[b2]) > reach:
                continue
            t = (q[0] - p[0], q[1] - p[1])
            if t != (0.0, 0.0):
                out.append((t, ((p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0)))
    return out


def _two_sides(pieces: list[tuple[Vector, Vector]], e: Vector, least: float, width: float) -> bool:
    """The pieces lie on both sides of the robot across ``e``, at least ``least`` of them on
    each within ``width`` (the passage's width at the robot) of it: the two walls of a passage
    the robot is in, not one face, nor the walls of the legs before and after its own."""
    left = right = 0.0
    for t, m in pieces:
        across = m[0] * -e[1] + m[1] * e[0]
        if 0.0 < across <= width:
            left += math.hypot(*t)
        elif -width <= across <= 0.0:
            right += math.hypot(*t)
    return left >= least and right >= least


def turn_heading(heading: Vector, leg: Vector | None, view: WallView, reach: float,
                 diameter: float) -> tuple[Vector, Vector]:
    """(e_l, the leg's signed axis) after this period's walls, for [autonomous] round_corners.
    A corner of more than 90 degrees has an axis that, smoothed as an axis, comes round the
    short way and points the line back up the leg it came from. So the robot keeps the axis of
    the leg it follows (``leg``, signed; e_l until it has one) and splits the walls within
    ``reach``: pieces within 45 degrees of it (this leg's) and the rest. Where the rest form a
    passage the robot is in (pieces on both sides of it, 2 ``diameter`` on each within the
    width it reads: not the faces
    of a mouth or an end wall ahead, which lie on one side) and this leg's walls lie behind it
    (their mean 2 ``diameter`` or more along the new axis, BEHIND_SHARE of them on that side:
    it has left them), the new leg's
    axis becomes ``leg``, signed away from this leg's walls (the way the passage goes on, not
    back); else ``leg`` follows this leg's walls on its own side. e_l turns toward ``leg``,
    smoothed as a signed direction (AXIS_GAIN)."""
    ref = heading if leg is None else leg
    pieces = wall_pieces(view, reach)
    rx, ry = ref
    old: list[tuple[Vector, Vector]] = []
    new: list[tuple[Vector, Vector]] = []
    for t, m in pieces:     # one test per piece: this leg's walls, or the rest
        (old if abs(t[0] * rx + t[1] * ry) >= TURN_COS * math.hypot(*t) else new).append((t, m))
    signed = None
    doubled, length = passage_axis([t for t, _ in new])
    e = axis_of(doubled) if length > 0.0 else None
    if e is not None and _two_sides(new, e, 2.0 * diameter, view.width):
        weight = sum(math.hypot(*t) for t, _ in old)
        behind = sum(math.hypot(*t) * (m[0] * e[0] + m[1] * e[1]) for t, m in old) / max(weight, 1e-12)
        side = sum(math.hypot(*t) for t, m in old if (m[0] * e[0] + m[1] * e[1]) * behind > 0.0)
        if weight >= 2.0 * diameter and abs(behind) >= 2.0 * diameter and side >= BEHIND_SHARE * weight:
            signed = (-e[0], -e[1]) if behind > 0.0 else e
    if signed is None:
        doubled, length = passage_axis([t for t, _ in old])
        e = axis_of(doubled) if length > 0.0 else None
        if e is not None:
            signed = e if e[0] * rx + e[1] * ry >= 0.0 else (-e[0], -e[1])
    if signed is None:
        return heading, ref
    return turn_toward(heading, signed), signed


def turn_toward(heading: Vector, e: Vector) -> Vector:
    """``heading`` turned toward the unit ``e``, smoothed as a signed direction (AXIS_GAIN)."""
    a = 1.0 - AXIS_GAIN
    x, y = a * heading[0] + AXIS_GAIN * e[0], a * heading[1] + AXIS_GAIN * e[1]
    n = math.hypot(x, y)
    return heading if n == 0.0 else (x / n, y / n)


def never_back(step: Vector, e: Vector) -> Vector:
    """round_corners: ``step`` without its part along -``e`` (unit). A robot in line that is
    nearer than d1 to the one ahead holds there instead of backing off: in a large group,
    packed before a mouth, every robot backing off drove the group back until its links went
    taut and nothing could move (docs/autonomous.md). Never longer than ``step``."""
    along = step[0] * e[0] + step[1] * e[1]
    if along >= 0.0:
        return step
    return (step[0] - along * e[0], step[1] - along * e[1])


def update(state: AutoState, rule: SwitchRule, view: WallView, last_step: Vector) -> AutoState:
    """The state after this period's beams (``view``, robot_agent/beams.read_walls) and the
    robot's own step of the period before. The mode follows the narrower of the width at the
    robot and the width of the opening ahead of it (gap_ahead)."""
    m = (1.0 - MOTION_GAIN)
    motion = (m * state.motion[0] + MOTION_GAIN * last_step[0],
              m * state.motion[1] + MOTION_GAIN * last_step[1])
    g = (1.0 - DRIFT_GAIN)
    drift = (g * state.drift[0] + DRIFT_GAIN * last_step[0],
             g * state.drift[1] + DRIFT_GAIN * last_step[1])
    width = view.width
    reach = rule.lookahead * (STAY_FRACTION if state.narrow else 1.0)
    ahead = gap_ahead(view, drift, motion, reach, toward=rule.corners)
    ahead_width = math.inf if ahead is None else ahead[0]
    smoothed = state.axis
    # The walls describe a passage's axis only where there is one: in it (a narrow width at
    # the robot: its walls are all it sees), or else inside the opening ahead; elsewhere the
    # walls in reach are faces and arena sides, and the axis is kept as it was.
    a = 1.0 - AXIS_GAIN
    in_passage = width <= rule.passage
    doubled, length = passage_axis(view.pieces) if in_passage else ((0.0, 0.0), 0.0)
    if length > 0.0:                                    # as a unit doubled angle x coherence
        smoothed = (a * smoothed[0] + AXIS_GAIN * doubled[0] / length,
                    a * smoothed[1] + AXIS_GAIN * doubled[1] / length)
    elif ahead is not None and ahead_width <= rule.narrow_width:
        d = _doubled(ahead[1])
        smoothed = (a * smoothed[0] + AXIS_GAIN * d[0], a * smoothed[1] + AXIS_GAIN * d[1])
    # A robot lined up for an opening ahead counts no wide reading before it has been in a
    # narrow place itself (the tail of a line waits outside longer than leave_periods), unless
    # it has waited HOLD_FACTOR times that long (an opening it never reached).
    inside = state.narrow and (state.inside or in_passage)
    hold = state.narrow and not inside and state.age < HOLD_FACTOR * rule.leave_periods
    # a chord is read against the passage width: shifted by its excess over narrow_width
    chord = width - (rule.passage - rule.narrow_width)
    narrow, streak = next_mode(state.narrow, state.streak, min(chord, ahead_width), rule, hold)
    heading, leg = None, None
    if narrow and state.narrow and rule.corners and state.heading is not None:
        if in_passage:                      # in a passage: its legs' walls
            heading, leg = turn_heading(state.heading, state.leg, view, rule.wide_width, rule.diameter)
        elif not inside and ahead is not None and ahead_width <= rule.narrow_width:
            heading, leg = turn_toward(state.heading, ahead[1]), state.leg     # still before the mouth
        else:                               # between passages: hold
            heading, leg = state.heading, state.leg
    elif narrow and state.narrow:           # lined up: follow the axis, keep the side
        e = axis_of(smoothed)
        heading = state.heading if e is None else choose_sign(e, state.heading, motion)
    elif narrow:                            # lining up now: pick the side once
        if ahead is not None and ahead_width <= chord:      # toward the opening ahead
            heading, smoothed = ahead[1], _doubled(ahead[1])
        else:
            e = axis_of(smoothed)
            heading = choose_sign((1.0, 0.0) if e is None else e, None, motion)
    if not narrow:
        inside = False
    elif not state.narrow:
        inside = in_passage
    return AutoState(narrow, streak, smoothed, heading, motion, inside,
                     state.age + 1 if narrow and state.narrow else 0, drift, leg)
