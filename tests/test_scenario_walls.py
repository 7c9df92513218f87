"""The scenario keys of walls in the scan ([rangefinder], [autonomous], [steering] wall_margin,
wall_slide, robust_clamp; a line cost's ahead_deg): defaults, what a file without them gives,
and every mistake refused with its key named. (The done-means run of issue 15, the corridors
file over real processes: tests/test_end_to_end.py.)"""

from __future__ import annotations

import copy
import tomllib

import pytest

from swarm_contract.scenario import load_scenario, parse_scenario
from swarm_contract.specs import SpecError
from tests.helpers import ROOT

CORRIDORS = ROOT / "scenarios" / "autonomous_corridors.toml"
RAW = tomllib.loads(CORRIDORS.read_text())


def _with(change) -> dict:
    raw = copy.deepcopy(RAW)
    change(raw)
    return raw


def test_the_corridors_file_has_beams_an_autonomous_rule_and_no_switch():
    s = load_scenario(CORRIDORS)
    assert s.rangefinder.beams == 72 and s.autonomous is not None and s.robust_clamp
    assert all(not g.plan.switches for g in s.groups)
    params = s.robot_params(0)
    assert params.walls.beams == 72 and params.autonomous == s.autonomous


def test_a_scenario_without_the_keys_gives_what_it_gave_before():
    s = load_scenario(ROOT / "scenarios" / "paper_corridor.toml")
    assert s.rangefinder is None and s.autonomous is None and not s.robust_clamp
    p = s.robot_params(0)
    assert (p.walls, p.autonomous, p.robust_clamp) == (None, None, None)
    assert all(c.ahead_deg == 90.0 and "ahead_deg" not in c.to_dict() for c in s.costs.values())


def test_defaults_of_the_rangefinder_and_the_rule():
    raw = _with(lambda r: (r.__setitem__("rangefinder", {}), r.__setitem__("autonomous", {})))
    s = parse_scenario(raw)
    assert (s.rangefinder.beams, s.rangefinder.range, s.rangefinder.disks_block) == (72, 30.0, True)
    assert (s.autonomous.narrow_width, s.autonomous.wide_width, s.autonomous.ahead_deg) == (12.0, 18.0, 90.0)


def test_round_corners_is_off_unless_asked_and_travels_only_when_on():
    s = load_scenario(CORRIDORS)
    assert not s.autonomous.round_corners and "round_corners" not in s.autonomous.to_dict()
    on = parse_scenario(_with(lambda r: r["autonomous"].__setitem__("round_corners", True)))
    assert on.autonomous.round_corners and on.autonomous.to_dict()["round_corners"] is True
    assert on.robot_params(0).autonomous == on.autonomous


def test_passage_width_travels_only_when_set():
    s = load_scenario(CORRIDORS)
    assert s.autonomous.passage_width is None and "passage_width" not in s.autonomous.to_dict()
    on = parse_scenario(_with(lambda r: r["autonomous"].__setitem__("passage_width", 16.0)))
    assert on.autonomous.passage_width == 16.0 and on.autonomous.to_dict()["passage_width"] == 16.0
    assert on.robot_params(0).autonomous == on.autonomous


@pytest.mark.parametrize("change, named", [
    (lambda r: r["rangefinder"].__setitem__("beams", 71), "rangefinder.beams"),
    (lambda r: r["rangefinder"].__setitem__("beams", 3), "rangefinder.beams"),
    (lambda r: r["rangefinder"].__setitem__("range_error", 40.0), "rangefinder.range_error"),
    (lambda r: r["rangefinder"].__setitem__("disks_block", "yes"), "rangefinder.disks_block"),
    (lambda r: r["rangefinder"].__setitem__("colour", 1), "colour"),
    (lambda r: r["autonomous"].__setitem__("wide_width", 11.0), "autonomous.wide_width"),
    (lambda r: r["autonomous"].__setitem__("wide_width", 12.1), "autonomous.wide_width"),   # < noise
    (lambda r: r["autonomous"].__setitem__("wide_width", 31.0), "autonomous.wide_width"),   # > range
    (lambda r: r["autonomous"].__setitem__("enter_periods", 0), "autonomous.enter_periods"),
    (lambda r: r["autonomous"].__setitem__("ahead_deg", 95.0), "autonomous.ahead_deg"),
    (lambda r: r["autonomous"].__setitem__("shape", "V"), "shape"),
    (lambda r: r["autonomous"].__setitem__("round_corners", 1), "autonomous.round_corners"),
    (lambda r: r["autonomous"].__setitem__("passage_width", 11.0), "autonomous.passage_width"),
    (lambda r: r["autonomous"].__setitem__("passage_width", "wide"), "autonomous.passage_width"),
    (lambda r: r.pop("rangefinder"), "autonomous"),
    (lambda r: r["groups"][0].__setitem__("switches", [
        {"at": {"kind": "halfplane", "point": [0.0, 0.0], "normal": [1.0, 0.0]}, "cost": "amorphous"}]),
     "groups[0].switches"),
    (lambda r: r["steering"].__setitem__("robust_clamp", 1), "steering.robust_clamp"),
    (lambda r: r["steering"].__setitem__("wall_margin", -1.0), "steering.wall_margin"),
    (lambda r: (r.pop("rangefinder"), r.pop("autonomous"), r["steering"].__setitem__("wall_slide", False)),
     "steering.wall_slide"),
    (lambda r: r["costs"].__setitem__("line", {"kind": "line", "d1": 4.0, "beta": 0.0,
                                               "direction": [1.0, 0.0], "ahead_deg": 0.0}),
     "costs.line.ahead_deg"),
])
def test_every_mistake_names_its_key(change, named):
    with pytest.raises(SpecError, match=named.replace("[", r"\[").replace("]", r"\]")):
        parse_scenario(_with(change))
