"""Specs for walls in the scan: the range finder, the wall term of the steering, and the
autonomous switching rule (docs/scenarios.md, docs/autonomous.md).

Three pieces, read by the same ``from_dict`` from a scenario file and from a welcome:
- ``RangefinderSpec`` ([rangefinder]): the world's sensor, a ring of range beams per robot.
- ``WallSpec`` (a welcome's ``walls``): what a robot needs to read its beams and to keep its
  target off the walls; built by the scenario from [rangefinder], [steering] and [sensing].
- ``AutonomousSpec`` ([autonomous], a welcome's ``autonomous``): when a robot lines up alone.
Errors name the offending key by its dotted path, as in swarm_contract.specs.
"""

from __future__ import annotations

import sys
from array import array
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from swarm_contract.specs import SpecError, check_keys, number

# The wire carries a reading as a uint16 fraction of the beam range (swarm_contract.wire), and a
# msgpack bin is at most MAX_STR_LEN = 4096 bytes there: 2048 beams is the ceiling.
MAX_BEAMS = 2048
RANGE_STEPS = 65535     # quantization: a reading is q * range / RANGE_STEPS, q in [0, 65535]


def quantize_ranges(ranges: Sequence[float], range_max: float) -> bytes:
    """Readings in [0, range_max] as little-endian uint16 q = round(r / range_max * 65535), the
    bin a scan's ``ranges`` carries (swarm_contract.wire, docs/wire.md 4.2). The world does the
    same in bulk with numpy (world_server/rangefinder.py; a test checks both give the same bytes)."""
    q = array("H", (round(min(max(r, 0.0), range_max) / range_max * RANGE_STEPS) for r in ranges))
    if sys.byteorder == "big":
        q.byteswap()
    return q.tobytes()


def dequantize_ranges(raw: bytes, beams: int, range_max: float) -> tuple[float, ...]:
    """The readings a quantized bin stands for: q * range_max / 65535 each."""
    if len(raw) != 2 * beams:
        raise ValueError(f"'ranges' holds {len(raw)} bytes, {beams} beams need {2 * beams}")
    q = array("H")
    q.frombytes(raw)
    if sys.byteorder == "big":
        q.byteswap()
    return tuple(v * range_max / RANGE_STEPS for v in q)


def _integer(table: dict, key: str, path: str, lo: int, hi: int) -> int:
    value = table[key]
    if type(value) is not int or not lo <= value <= hi:
        raise SpecError(f"{path}.{key}: must be an integer in [{lo}, {hi}], got {value!r}")
    return value


def _boolean(table: dict, key: str, path: str) -> bool:
    value = table[key]
    if type(value) is not bool:
        raise SpecError(f"{path}.{key}: must be true or false, got {value!r}")
    return value


def quantization_error(range_max: float) -> float:
    """The most the wire's uint16 rounding moves a reading: half a step of range / 65535."""
    return range_max / (2.0 * RANGE_STEPS)


@dataclass(frozen=True)
class RangefinderSpec:
    """A 2-D range finder on every robot: `beams` rays at angles 2 pi b / beams (b = 0 .. beams-1,
    counter-clockwise from +x in the robot's world-parallel frame), each reading the distance from
    the robot's centre to the first wall (and, with `disks_block`, the first other disk) it meets,
    or `range` where it meets nothing; a return's error is uniform in [-range_error, range_error]."""
    beams: int = 72
    range: float = 30.0
    range_error: float = 0.1
    disks_block: bool = True

    @staticmethod
    def from_dict(table: Any, path: str, default_range: float) -> RangefinderSpec:
        check_keys(table, path, set(), {"beams", "range", "range_error", "disks_block"})
        d = RangefinderSpec()
        beams = _integer(table, "beams", path, 4, MAX_BEAMS) if "beams" in table else d.beams
        if beams % 2:
            raise SpecError(f"{path}.beams: must be even (a width is read from opposite beams), got {beams}")
        rng = number(table, "range", path, 0.0, lo_open=True) if "range" in table else default_range
        err = number(table, "range_error", path, 0.0) if "range_error" in table else d.range_error
        if not err < rng:
            raise SpecError(f"{path}.range_error: must be smaller than {path}.range ({rng:g}), got {err!r}")
        block = _boolean(table, "disks_block", path) if "disks_block" in table else d.disks_block
        return RangefinderSpec(beams, float(rng), float(err), block)


@dataclass(frozen=True)
class WallSpec:
    """What a robot knows of its range finder and keeps from walls.

    `range_error` is the range finder's bound; the robot adds the wire's quantization to it.
    `scan_range_error` and `scan_angle_deg` bound the errors of its robot sensor (the scan's
    points): the robot uses them to tell a beam that met a robot it senses from one that met
    a wall. `margin` is the free gap it keeps between its rim and anything its beams return;
    `slide` = False turns the wall term off (the beams are still read, e.g. for switching)."""
    beams: int
    range: float
    range_error: float
    robot_radius: float
    margin: float
    slide: bool = True
    scan_range_error: float = 0.0
    scan_angle_deg: float = 0.0

    @staticmethod
    def from_dict(table: Any, path: str) -> WallSpec:
        check_keys(table, path, {"beams", "range", "range_error", "robot_radius", "margin", "slide",
                                 "scan_range_error", "scan_angle_deg"})
        beams = _integer(table, "beams", path, 4, MAX_BEAMS)
        if beams % 2:
            raise SpecError(f"{path}.beams: must be even, got {beams}")
        spec = WallSpec(beams, number(table, "range", path, 0.0, lo_open=True),
                        number(table, "range_error", path, 0.0),
                        number(table, "robot_radius", path, 0.0, lo_open=True),
                        number(table, "margin", path, 0.0), _boolean(table, "slide", path),
                        number(table, "scan_range_error", path, 0.0),
                        number(table, "scan_angle_deg", path, 0.0, 90.0))
        if not spec.range_error < spec.range:
            raise SpecError(f"{path}.range_error: must be smaller than {path}.range")
        return spec

    def to_dict(self) -> dict[str, Any]:
        return {"beams": self.beams, "range": self.range, "range_error": self.range_error,
                "robot_radius": self.robot_radius, "margin": self.margin, "slide": self.slide,
                "scan_range_error": self.scan_range_error, "scan_angle_deg": self.scan_angle_deg}

    @property
    def error_bound(self) -> float:
        """The most a reading the robot decodes is off: the sensor's bound plus the wire's rounding."""
        return self.range_error + quantization_error(self.range)


@dataclass(frozen=True)
class WallSteeringSpec:
    """[steering] keys of the wall term (robot_agent/walls.py), used only with a range finder."""
    margin: float = 0.25    # free gap kept between a robot's rim and what its beams return
    slide: bool = True      # False: no wall term, the paper's steering (beams still read)


WALL_STEERING_KEYS = {"wall_margin", "wall_slide"}
STEERING_KEYS = WALL_STEERING_KEYS | {"robust_clamp"}


@dataclass(frozen=True)
class ClampNoiseSpec:
    """The robust clamp (robot_agent.constraints.robust_clamp_step, [steering] robust_clamp):
    the robot sensor's error bounds it clamps against."""
    range_error: float
    angle_error_deg: float

    @staticmethod
    def from_dict(table: Any, path: str) -> ClampNoiseSpec:
        check_keys(table, path, {"range_error", "angle_error_deg"})
        return ClampNoiseSpec(number(table, "range_error", path, 0.0),
                              number(table, "angle_error_deg", path, 0.0, 90.0))

    def to_dict(self) -> dict[str, Any]:
        return {"range_error": self.range_error, "angle_error_deg": self.angle_error_deg}


AUTONOMOUS_KEYS = ("d1", "beta", "ahead_deg", "narrow_width", "wide_width", "enter_periods",
                   "leave_periods", "lookahead")


@dataclass(frozen=True)
class AutonomousSpec:
    """Autonomous switching (robot_agent/autoswitch.py): a follower lines up, with the line
    cost (10) of spacing `d1` and weight `beta` (robot a: the nearest within `ahead_deg` of e_l),
    once what its beams read (the narrowest chord through it, or an opening within `lookahead`
    ahead) has been <= `narrow_width` for
    `enter_periods` periods in a row; it returns to its group's initial cost once it has read
    >= `wide_width` for `leave_periods` periods in a row. Lengths in world units.
    `round_corners` (off by default; written only when on, so welcomes without it are as before):
    the rule for long lines and sharp corners: a robot in line never steps back along e_l, lines
    up and turns toward an opening it is still before, keeps the signed axis of the leg it
    follows, slides along a wall the way its line goes where the wall term cuts its step below
    half, and with no one in its cone ahead lines up toward the neighbour most ahead within
    120 deg of e_l (robot_agent/autoswitch.py, controller.py; docs/autonomous.md).
    `passage_width` (optional, written only when set; >= narrow_width): the chord through the
    robot that counts as in a passage, where openings ahead keep `narrow_width` (a chord is read
    against the hysteresis shifted by the difference)."""
    d1: float = 4.0
    beta: float = 0.02
    ahead_deg: float = 90.0     # the line's cone "ahead" (90: the paper's half-plane; costs.LineCost)
    narrow_width: float = 12.0
    wide_width: float = 18.0
    enter_periods: int = 1
    leave_periods: int = 120
    lookahead: float = 24.0
    round_corners: bool = False
    passage_width: float | None = None

    @staticmethod
    def from_dict(table: Any, path: str) -> AutonomousSpec:
        check_keys(table, path, set(), set(AUTONOMOUS_KEYS) | {"round_corners", "passage_width"})
        d = AutonomousSpec()
        values = {k: getattr(d, k) for k in AUTONOMOUS_KEYS}
        for key in ("d1", "narrow_width", "wide_width", "lookahead"):
            if key in table:
                values[key] = number(table, key, path, 0.0, lo_open=True)
        if "beta" in table:
            values["beta"] = number(table, "beta", path, 0.0)
        if "ahead_deg" in table:
            values["ahead_deg"] = number(table, "ahead_deg", path, 0.0, 90.0, lo_open=True)
        for key in ("enter_periods", "leave_periods"):
            if key in table:
                values[key] = _integer(table, key, path, 1, 1_000_000)
        slide = table.get("round_corners", False)
        if type(slide) is not bool:
            raise SpecError(f"{path}.round_corners: must be true or false, got {slide!r}")
        passage = None
        if "passage_width" in table:
            passage = number(table, "passage_width", path, 0.0, lo_open=True)
        spec = AutonomousSpec(**values, round_corners=slide, passage_width=passage)
        if not spec.wide_width > spec.narrow_width:
            raise SpecError(f"{path}.wide_width: must be larger than {path}.narrow_width "
                            f"({spec.narrow_width:g}): the gap is the switch's hysteresis")
        if passage is not None and passage < spec.narrow_width:
            raise SpecError(f"{path}.passage_width: must be at least {path}.narrow_width "
                            f"({spec.narrow_width:g}), got {passage:g}")
        return spec

    def to_dict(self) -> dict[str, Any]:
        out = {k: getattr(self, k) for k in AUTONOMOUS_KEYS}
        if self.round_corners:
            out["round_corners"] = True
        if self.passage_width is not None:
            out["passage_width"] = self.passage_width
        return out

    def check_against(self, walls: WallSpec, path: str) -> None:
        """The hysteresis must be wider than what noise can move a width, and the beams must
        reach far enough to tell a wide passage from a narrow one."""
        noise = 4.0 * walls.error_bound
        if not self.wide_width - self.narrow_width > noise:
            raise SpecError(f"{path}.wide_width: must exceed narrow_width by more than 4 x the "
                            f"range finder's error bound ({noise:.4g}): a width is two readings, "
                            f"each off by up to that bound")
        if self.wide_width > walls.range:
            raise SpecError(f"{path}.wide_width: must be at most rangefinder.range ({walls.range:g}): "
                            f"beams that reach nothing read the range, so a wider width is never seen")


def walls_in_scan(raw: dict, steering: dict, dim: int, dmax: float, robot_diameter: float,
                  group_switches: list[bool]):
    """A scenario's [rangefinder], the wall keys of its [steering], its [autonomous] and the
    robust clamp, checked against each other: (RangefinderSpec | None, WallSteeringSpec,
    AutonomousSpec | None, robust_clamp). `group_switches[g]`: whether groups[g] has
    pre-loaded switches."""
    robust = steering.get("robust_clamp", False)
    if type(robust) is not bool:
        raise SpecError(f"steering.robust_clamp: must be true or false, got {robust!r}")
    if robust and dim != 2:
        raise SpecError("steering.robust_clamp: its bearing-error model is 2-D; world.dim must be 2")
    rangefinder = None
    if "rangefinder" in raw:
        if dim != 2:
            raise SpecError("rangefinder: a ring of beams in the plane needs world.dim = 2")
        rangefinder = RangefinderSpec.from_dict(raw["rangefinder"], "rangefinder", dmax)
    for key in sorted(WALL_STEERING_KEYS & set(steering)):
        if rangefinder is None:
            raise SpecError(f"steering.{key}: the wall term needs a [rangefinder] to see walls")
    d = WallSteeringSpec()
    margin = number(steering, "wall_margin", "steering", 0.0) if "wall_margin" in steering else d.margin
    slide = _boolean(steering, "wall_slide", "steering") if "wall_slide" in steering else d.slide
    wall_steering = WallSteeringSpec(margin, slide)
    autonomous = None
    if "autonomous" in raw:
        if rangefinder is None:
            raise SpecError("autonomous: switching on its own needs a [rangefinder] (wall readings)")
        autonomous = AutonomousSpec.from_dict(raw["autonomous"], "autonomous")
        walls = WallSpec(rangefinder.beams, rangefinder.range, rangefinder.range_error,
                         robot_diameter / 2, margin, slide)      # (the checks need no more)
        autonomous.check_against(walls, "autonomous")
        for g, has_switches in enumerate(group_switches):
            if has_switches:
                raise SpecError(f"groups[{g}].switches: pre-loaded switches and [autonomous] "
                                f"exclude each other (remove one)")
    return rangefinder, wall_steering, autonomous, robust
