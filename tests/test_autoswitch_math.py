"""The autonomous switching rule (robot_agent/autoswitch.py): its hysteresis by hand and as
properties, the sign of the line it picks, and a corridor read from exact beams.

Pure functions only; hand-computed cases first, then hypothesis properties.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot_agent.autoswitch import (AutoState, SwitchRule, choose_sign, gap_ahead, never_back, next_mode,
                                   turn_heading, update)
from robot_agent.beams import BeamRing, read_walls
from tests.test_wall_math import CORRIDOR, D, ring_ranges

RULE = SwitchRule(narrow_width=12.0, wide_width=18.0, enter_periods=3, leave_periods=5)


def run(rule: SwitchRule, widths, holds=None):
    """The mode after each reading, starting open."""
    narrow, streak, modes = False, 0, []
    for k, w in enumerate(widths):
        narrow, streak = next_mode(narrow, streak, w, rule, bool(holds and holds[k]))
        modes.append(narrow)
    return modes


def flips(modes):
    return [k for k in range(1, len(modes)) if modes[k] != modes[k - 1]] + ([0] if modes and modes[0] else [])


# ---------------------------------------------------------------- by hand

def test_it_lines_up_after_enter_periods_narrow_readings_in_a_row():
    assert run(RULE, [11, 11, 11]) == [False, False, True]
    assert run(RULE, [11, 11, 13, 11, 11, 11]) == [False, False, False, False, False, True]
    assert run(RULE, [12.0] * 3)[-1]                    # <= narrow_width counts


def test_it_returns_after_leave_periods_wide_readings_in_a_row():
    modes = run(RULE, [5] * 3 + [20] * 4 + [15] + [20] * 5)
    assert modes[:3] == [False, False, True]
    assert all(modes[3:12])                             # 4 wide, then one in the gap resets
    assert modes[12] is False                           # the fifth wide in a row
    assert run(RULE, [5] * 3 + [18.0] * 5)[-1] is False     # >= wide_width counts


def test_in_between_readings_change_nothing():
    assert not any(run(RULE, [15.0] * 50))              # open stays open in the band
    assert all(run(RULE, [5, 5, 5] + [15.0] * 50)[2:])   # lined up stays lined up


def test_hold_delays_the_return_but_never_makes_a_flip():
    widths, holds = [5] * 3 + [20] * 10, [False] * 3 + [True] * 4 + [False] * 6
    modes = run(RULE, widths, holds)
    assert all(modes[2:11]) and modes[11] is False      # counting starts once the hold ends


def test_the_line_keeps_its_side_and_else_follows_the_motion():
    assert choose_sign((1.0, 0.0), (0.9, 0.1), (-1.0, 0.0)) == (1.0, 0.0)     # the side it had
    assert choose_sign((1.0, 0.0), (-0.9, 0.1), (1.0, 0.0)) == (-1.0, -0.0)
    assert choose_sign((0.0, 1.0), None, (0.2, -0.5)) == (-0.0, -1.0)         # where it went
    assert choose_sign((0.0, 1.0), None, (0.0, 0.0)) == (0.0, 1.0)            # a tie: +axis


def test_rule_validation():
    with pytest.raises(ValueError, match="narrow_width < wide_width"):
        SwitchRule(12.0, 12.0, 1, 1)
    with pytest.raises(ValueError, match="enter_periods"):
        SwitchRule(1.0, 2.0, 0, 1)


def test_in_a_corridor_a_robot_lines_up_along_it_the_way_it_was_going():
    """Exact beams inside a 4-wide corridor along x; the robot's own last steps went -x."""
    ring = BeamRing.of(72, 30.0)
    view = read_walls(ring, ring_ranges(ring, CORRIDOR), D, 0.0, 18.0)
    rule = SwitchRule(12.0, 18.0, 2, 5)
    state = AutoState()
    for _ in range(40):                         # moving -x in the open builds its motion memory
        state = update(state, rule, read_walls(ring, [30.0] * 72, D, 0.0, 18.0), (-0.5, 0.0))
    assert not state.narrow and state.heading is None
    state = update(state, rule, view, (-0.5, 0.0))
    assert not state.narrow                     # one narrow reading of the two it needs
    state = update(state, rule, view, (-0.5, 0.0))
    assert state.narrow and state.heading == pytest.approx((-1.0, 0.0), abs=1e-6)
    for _ in range(30):                         # lined up: the side stays, whatever it does
        state = update(state, rule, view, (0.5, 0.0))
    assert state.heading == pytest.approx((-1.0, 0.0), abs=1e-6)


# ---------------------------------------------------------------- properties

widths = st.lists(st.one_of(st.floats(0.0, 40.0), st.just(math.inf)), max_size=300)
rules = st.builds(lambda n, gap, e, hold: SwitchRule(n, n + gap, e, hold),
                  st.floats(1.0, 20.0), st.floats(0.1, 10.0), st.integers(1, 8), st.integers(1, 40))


@settings(max_examples=500)
@given(rules, widths, st.lists(st.booleans(), min_size=300, max_size=300))
def test_flips_are_spaced_whatever_the_readings(rule, ws, holds):
    """(a): a return needs leave_periods wide readings in a row after lining up, a new line-up
    enter_periods after that: two line-ups are at least enter + leave periods apart."""
    modes = run(rule, ws, holds)
    ups = [k for k in range(len(modes)) if modes[k] and (k == 0 or not modes[k - 1])]
    downs = [k for k in range(1, len(modes)) if not modes[k] and modes[k - 1]]
    assert all(b - a >= rule.enter_periods + rule.leave_periods for a, b in zip(ups, ups[1:]))
    assert all(d - u >= rule.leave_periods for u in ups for d in downs if d > u)
    assert all(ups[0] >= rule.enter_periods - 1 for _ in ups[:1])


@settings(max_examples=500)
@given(rules, st.floats(0.0, 40.0), st.data())
def test_bounded_noise_flips_the_mode_at_most_once(rule, true_width, data):
    """(b): the true width stays put, each reading within +-noise of it, and the hysteresis
    band wider than 2 noise: the mode flips at most once, however long it runs."""
    noise = 0.499 * (rule.wide_width - rule.narrow_width)
    readings = data.draw(st.lists(st.floats(-noise, noise), min_size=1, max_size=400))
    modes = run(rule, [true_width + e for e in readings])
    changes = sum(1 for a, b in zip([False] + modes, modes) if a != b)
    assert changes <= 1, (true_width, rule)


# ---------------------------------------------------------------- round_corners: e_l at a sharp corner

def _corner_view(at_leg: int, along: float, turn_deg: float = -100.0, width: float = 6.0):
    """Exact beams of a robot ``along`` into leg ``at_leg`` (0: the leg before the corner, from
    its end; 1: the leg after it) of a passage turning ``turn_deg`` at the origin."""
    from quietswarm.maps.generator import Passage
    a = math.radians(turn_deg)
    d2 = (math.cos(a), math.sin(a))
    p = Passage(((-30.0, 0.0), (0.0, 0.0), (30.0 * d2[0], 30.0 * d2[1])), (width,) * 3)
    at = (-along, 0.0) if at_leg == 0 else (along * d2[0], along * d2[1])
    walls = [((x0 - at[0], y0 - at[1]), (x1 - at[0], y1 - at[1])) for (x0, y0), (x1, y1) in p.walls()]
    ring = BeamRing.of(72, 30.0)
    return read_walls(ring, ring_ranges(ring, walls), D, 0.0, 18.0), d2


@pytest.mark.parametrize("turn", [-100.0, -120.0, 110.0, 60.0])
def test_round_corners_turns_the_line_into_the_next_leg_not_back_up_it(turn):
    """Smoothed as an axis, a turn of more than 90 degrees comes round the short way: e_l would
    point back up the new leg. turn_heading signs it away from the leg behind."""
    view, d2 = _corner_view(1, 5.0, turn)
    heading, leg = (1.0, 0.0), None
    for _ in range(30):
        heading, leg = turn_heading(heading, leg, view, 18.0, D)
    assert heading == pytest.approx(d2, abs=0.15)       # within ~8 degrees: the mitre reads too


@pytest.mark.parametrize("along", [20.0, 6.0])
def test_round_corners_keeps_the_line_along_its_leg_before_the_corner(along):
    """In the leg before the corner the new leg's far wall is an end face (one line): no turn."""
    view, _ = _corner_view(0, along)
    heading, leg = (1.0, 0.0), None
    for _ in range(30):
        heading, leg = turn_heading(heading, leg, view, 18.0, D)
    assert heading == pytest.approx((1.0, 0.0), abs=0.05)


def test_round_corners_in_a_straight_corridor_follows_it_on_its_side():
    ring = BeamRing.of(72, 30.0)
    view = read_walls(ring, ring_ranges(ring, CORRIDOR), D, 0.0, 18.0)
    for start in ((-0.9, 0.3), (0.8, -0.6)):
        heading, leg = start, None
        for _ in range(30):
            heading, leg = turn_heading(heading, leg, view, 18.0, D)
        assert heading == pytest.approx((math.copysign(1.0, start[0]), 0.0), abs=0.01)


# ---------------------------------------------------------------- round_corners: long lines before a mouth

def test_never_back_drops_only_the_part_of_the_step_back_along_the_line():
    assert never_back((0.3, 0.4), (1.0, 0.0)) == (0.3, 0.4)          # forward: unchanged
    assert never_back((-0.3, 0.4), (1.0, 0.0)) == (0.0, 0.4)         # back off: held, sideways kept
    assert never_back((-0.5, 0.0), (0.0, 1.0)) == (-0.5, 0.0)        # across the line: unchanged
    assert never_back((0.0, -1.0), (0.0, 1.0)) == (0.0, 0.0)


@given(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), st.floats(0.0, 2.0 * math.pi))
def test_never_back_never_steps_back_never_grows_and_keeps_what_goes_forward(step, angle):
    e = (math.cos(angle), math.sin(angle))
    out = never_back(step, e)
    assert out[0] * e[0] + out[1] * e[1] >= -1e-12
    assert math.hypot(*out) <= math.hypot(*step) + 1e-12
    if step[0] * e[0] + step[1] * e[1] >= 0.0:
        assert out == step
    across = (-e[1], e[0])          # the part across the line is the step's own
    assert out[0] * across[0] + out[1] * across[1] == pytest.approx(step[0] * across[0] + step[1] * across[1],
                                                                    abs=1e-9)


def _mouth_view():
    """Exact beams of a robot 12 before a barrier (x = 12) with a 6-wide passage's mouth at
    y in [-3, 3] straight ahead: the passage's walls run on along +x."""
    walls = [((12.0, 3.0), (12.0, 40.0)), ((12.0, -3.0), (12.0, -40.0)),
             ((12.0, 3.0), (40.0, 3.0)), ((12.0, -3.0), (40.0, -3.0))]
    ring = BeamRing.of(72, 30.0)
    return read_walls(ring, ring_ranges(ring, walls), D, 0.0, 18.0)


def test_lining_up_for_a_mouth_round_corners_heads_for_it_not_the_way_it_drifted():
    """A robot pushed sideways in a crowd lined up along that push, and held it (today's rule);
    with round_corners it lines up toward the opening."""
    view, drift, sideways = _mouth_view(), (0.3, 0.0), (0.0, 0.4)
    width, along = gap_ahead(view, drift, sideways, 24.0)
    assert along == pytest.approx((0.0, 1.0))
    width, toward = gap_ahead(view, drift, sideways, 24.0, toward=True)
    assert width <= 12.0 and toward[0] > 0.99                    # straight at the mouth


def test_round_corners_turns_a_line_still_before_the_mouth_toward_it():
    rule = SwitchRule(12.0, 18.0, 1, 5, corners=True)
    view = _mouth_view()
    state = AutoState(narrow=True, heading=(0.0, 1.0), drift=(0.3, 0.0), motion=(0.0, 0.4), age=1)
    for _ in range(30):
        state = update(state, rule, view, (0.0, 0.0))
    assert state.narrow and state.heading[0] > 0.99


# ---------------------------------------------------------------- passage_width: a wider corridor counts as a passage

def _corridor_view(width: float):
    """Exact beams at the middle of a corridor ``width`` wide along x."""
    h = width / 2.0
    walls = [((-40.0, h), (40.0, h)), ((-40.0, -h), (40.0, -h))]
    ring = BeamRing.of(72, 30.0)
    return read_walls(ring, ring_ranges(ring, walls), D, 0.0, 22.0)


def test_passage_width_lines_up_in_a_corridor_wider_than_narrow_width():
    """15 wide (10 D): today's 12 leaves a robot amorphous there; passage_width 16 lines it up
    along the corridor, the way it was going."""
    view = _corridor_view(15.0)
    assert 14.9 < view.width < 15.1
    plain = SwitchRule(12.0, 18.0, 1, 5, corners=True)
    wider = SwitchRule(12.0, 18.0, 1, 5, corners=True, passage_width=16.0)
    for rule, lined in ((plain, False), (wider, True)):
        state = AutoState(drift=(0.3, 0.0), motion=(0.3, 0.0))
        for _ in range(3):
            state = update(state, rule, view, (0.3, 0.0))
        assert state.narrow is lined
        if lined:
            assert state.inside and state.heading[0] > 0.99


def test_passage_width_shifts_a_chord_so_the_hysteresis_keeps_its_gap():
    """A chord is read passage_width - narrow_width narrower: it returns only at wide_width plus
    that shift (22 here), so the gap a noisy width needs to cross is still wide - narrow."""
    rule = SwitchRule(12.0, 18.0, 1, 1, corners=True, passage_width=16.0)
    state = AutoState(drift=(0.3, 0.0), motion=(0.3, 0.0))
    state = update(state, rule, _corridor_view(15.0), (0.3, 0.0))
    assert state.narrow
    assert update(state, rule, _corridor_view(20.0), (0.3, 0.0)).narrow        # 20 - 4 < 18
    assert not update(state, rule, _corridor_view(23.0), (0.3, 0.0)).narrow    # 23 - 4 >= 18


def test_passage_width_below_narrow_width_is_refused():
    with pytest.raises(ValueError, match="passage_width"):
        SwitchRule(12.0, 18.0, 1, 5, passage_width=10.0)
