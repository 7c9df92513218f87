"""Scenario files: every shipped one loads and starts valid; every mistake stops the real CLI
with exit status 2 and one line naming the key, before anything (a record, a robot) starts."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from swarm_contract.scenario import ScenarioError, load_scenario
from world_server.placement import initial_positions, start_problem

ROOT = Path(__file__).resolve().parent.parent
SWARM = Path(sys.executable).parent / "swarm"       # the installed entry point, in this venv
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))

# A valid scenario to break one key at a time (4 robots in a diamond, 10 apart, dmax 30).
BASE = """\
name = "NAME"
description = "test scenario"

[run]
dt_s = 0.05
steps = 10
seed = 3

[sensing]
dmax = 30.0
range_error = 0.9
angle_error_deg = 12.0
robot_diameter = 1.5

[robots]
leader = "last"
positions = [[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]]

[leader]
waypoints = [[40.0, 0.0]]
step_length = 0.3
tolerance = 1.0

[steering]
gamma = 0.25

[costs.amorphous]
kind = "spacing"
d0 = 8.0

[costs.line]
kind = "line"
d1 = 6.0
beta = 0.02
direction = [1.0, 0.0]

[[groups]]
slots = "all"
initial = "amorphous"
switches = [{ at = { kind = "halfplane", point = [20.0, 0.0], normal = [1.0, 0.0] }, cost = "line" }]
"""

RANDOM = """\
name = "random_field"

[run]
seed = 5

[robots]
count = 5
leader = "last"

[robots.random]
center = [0, 0]
spacing = 6

[leader]
waypoints = [[40.0, 0.0]]
step_length = 0.3
tolerance = 1.0

[steering]
gamma = 0.25

[costs.amorphous]
kind = "spacing"
d0 = 8.0

[[groups]]
slots = "all"
initial = "amorphous"
"""


def edit(old: str, new: str, text: str = BASE) -> str:
    assert old in text, f"test bug: {old!r} is not in the base scenario"
    return text.replace(old, new, 1)


def write(tmp_path: Path, text: str, name: str = "case") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(text.replace('"NAME"', f'"qs_test_{tmp_path.name}"'), encoding="utf-8")
    return path


def swarm_fails(tmp_path: Path, scenario: Path | str, *extra: str) -> str:
    """Run `swarm run SCENARIO --steps 1`; assert exit 2, one stderr line, no record. Returns it."""
    record = tmp_path / "out.qsrec"
    done = subprocess.run([str(SWARM), "run", str(scenario), "--steps", "1", "--record", str(record),
                           "--quiet", *extra], cwd=ROOT, capture_output=True, text=True, timeout=60)
    lines = done.stderr.splitlines()
    assert done.returncode == 2, f"exit {done.returncode}\n{done.stderr[-2000:]}"
    assert len(lines) == 1, done.stderr[-2000:]
    assert not record.exists(), "a record was written for a scenario that cannot run"
    assert not (ROOT / "runs" / f"qs_test_{tmp_path.name}.qsrec").exists()
    return lines[0]


# ---------------------------------------------------------------- the shipped scenarios

def test_there_are_scenarios():
    assert SCENARIOS, "scenarios/*.toml is empty"


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.name)
def test_every_shipped_scenario_loads_and_starts_valid(path):
    scenario = load_scenario(path)
    positions = initial_positions(scenario)
    assert positions.shape == (scenario.robots.count, scenario.dim)
    assert start_problem(scenario, positions) is None
    assert 0 <= scenario.robots.leader < scenario.robots.count
    covered = sorted(s for g in scenario.groups for s in g.slots)
    assert covered == list(range(scenario.robots.count))
    for slot in range(scenario.robots.count):
        params = scenario.robot_params(slot)
        assert (params.leader_path is not None) == (slot == scenario.robots.leader)
        assert params.dm == pytest.approx(scenario.sensing.dmax - scenario.sensing.range_error)


def test_base_scenario_is_valid(tmp_path):
    scenario = load_scenario(write(tmp_path, BASE))
    assert scenario.robots.leader == 3 and scenario.dim == 2
    assert start_problem(scenario, initial_positions(scenario)) is None


def test_defaults_and_overrides(tmp_path):
    path = write(tmp_path, edit("[run]\ndt_s = 0.05\nsteps = 10\nseed = 3\n", ""))
    s = load_scenario(path)
    assert (s.run.dt_s, s.run.steps, s.run.seed) == (0.1, 500, 0)
    assert s.sensing.occlusion == "cone" and s.sensing.fix_error == 0.5
    s = load_scenario(path, dt_s=0.02, steps=7, seed=11)
    assert (s.run.dt_s, s.run.steps, s.run.seed) == (0.02, 7, 11)
    assert s.timing.answer_window == 0.75
    assert load_scenario(path, timing={"answer_window": 0.0}).timing.answer_window == 0.0
    assert s.timing.host_stalls == "give-back"
    assert load_scenario(path, timing={"host_stalls": "record"}).timing.host_stalls == "record"


# ---------------------------------------------------------------- each mistake, through the CLI

MISTAKES = {
    "unknown_top_level_key": (edit('description = "test scenario"', 'descripton = "typo"'),
                              ["descripton"]),
    "unknown_nested_key": (edit("dmax = 30.0", "dmaxx = 30.0"), ["sensing.dmaxx"]),
    "unknown_key_in_random": (edit('positions = [[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]]',
                                   "count = 4\nrandom = { center = [0, 0], spacing = 6, spasing = 2 }"),
                              ["robots.random.spasing"]),
    "unknown_key_in_cost": (edit("d0 = 8.0", "d0 = 8.0\nd1 = 3.0"), ["costs.amorphous.d1"]),
    "wrong_type_steps": (edit("steps = 10", 'steps = "ten"'), ["run.steps"]),
    "wrong_type_dmax": (edit("dmax = 30.0", 'dmax = "far"'), ["sensing.dmax"]),
    "wrong_type_positions": (edit("[10.0, 10.0]]", '[10.0, "y"]]'), ["robots.positions[3]"]),
    "negative_dmax": (edit("dmax = 30.0", "dmax = -30.0"), ["sensing.dmax"]),
    "angle_out_of_range": (edit("angle_error_deg = 12.0", "angle_error_deg = 200"),
                           ["sensing.angle_error_deg"]),
    "bad_occlusion": (edit("robot_diameter = 1.5", 'robot_diameter = 1.5\nocclusion = "xray"'),
                      ["sensing.occlusion"]),
    "zero_gamma": (edit("gamma = 0.25", "gamma = 0.0"), ["steering.gamma"]),
    "not_connected": (edit("[0.0, 10.0], [10.0, 10.0]]", "[200.0, 0.0], [210.0, 0.0]]"),
                      ["robots.positions", "not connected"]),
    "overlapping": (edit("[10.0, 0.0]", "[1.0, 0.0]"), ["robots.positions", "overlap"]),
    "touching_a_wall": (edit("[robots]", "[world]\nwalls = [[[10.5, -5.0], [10.5, 5.0]]]\n\n[robots]"),
                        ["robots.positions", "wall"]),
    "leader_out_of_range": (edit('leader = "last"', "leader = 4"), ["robots.leader"]),
    "leader_negative": (edit('leader = "last"', "leader = -1"), ["robots.leader"]),
    "group_names_unknown_cost": (edit('initial = "amorphous"', 'initial = "amorfous"'),
                                 ["groups[0]", "amorfous"]),
    "switch_names_unknown_cost": (edit('cost = "line"', 'cost = "lines"'), ["groups[0]", "lines"]),
    "slot_in_no_group": (edit('slots = "all"', "slots = [0, 1, 2]"), ["groups", "[3]"]),
    "slot_out_of_range": (edit('slots = "all"', "slots = [0, 1, 2, 3, 4]"), ["groups[0].slots"]),
    "unknown_cost_kind": (edit('kind = "spacing"', 'kind = "spiral"'), ["costs.amorphous.kind"]),
    "zero_line_direction": (edit("direction = [1.0, 0.0]", "direction = [0.0, 0.0]"),
                            ["costs.line.direction"]),
    "missing_required_table": (edit("[steering]\ngamma = 0.25\n", ""), ["steering.gamma"]),
    "invalid_toml": (BASE + "\n[run\n", ["not valid TOML"]),
    "answer_window_too_wide": (BASE + "\n[timing]\nanswer_window = 1.0\n", ["timing.answer_window"]),
    "answer_window_negative": (BASE + "\n[timing]\nanswer_window = -0.1\n", ["timing.answer_window"]),
    "host_stalls_unknown": (BASE + '\n[timing]\nhost_stalls = "forgive"\n',
                            ["timing.host_stalls", "give-back, record, off", "forgive"]),
}


@pytest.mark.parametrize("kind", sorted(MISTAKES))
def test_mistake_stops_the_cli(tmp_path, kind):
    text, named = MISTAKES[kind]
    line = swarm_fails(tmp_path, write(tmp_path, text))
    for word in named:
        assert word in line, line


def test_missing_file_stops_the_cli(tmp_path):
    line = swarm_fails(tmp_path, tmp_path / "nowhere.toml")
    assert "nowhere.toml" in line and "no such scenario file" in line


def test_robots_override_on_fixed_positions_stops_the_cli(tmp_path):
    line = swarm_fails(tmp_path, write(tmp_path, BASE), "--robots", "8")
    assert "--robots 8" in line


def test_too_few_robots_stops_the_cli(tmp_path):
    line = swarm_fails(tmp_path, write(tmp_path, RANDOM), "--robots", "1")
    assert "robots.count" in line


def test_bad_dt_override_stops_the_cli(tmp_path):
    line = swarm_fails(tmp_path, write(tmp_path, BASE), "--dt", "0")
    assert "--dt" in line


def test_negative_seed_override_names_the_seed(tmp_path):
    line = swarm_fails(tmp_path, write(tmp_path, BASE), "--seed", "-1")
    assert "seed" in line


def test_directory_as_scenario_stops_the_cli(tmp_path):
    swarm_fails(tmp_path, tmp_path)


def test_unhashable_cost_kind_stops_the_cli(tmp_path):
    line = swarm_fails(tmp_path, write(tmp_path, edit('kind = "spacing"', "kind = []")))
    assert "costs.amorphous.kind" in line


@pytest.mark.parametrize("value", ['"half"', "inf", "nan"])
def test_bad_slot_fraction_stops_the_cli(tmp_path, value):
    line = swarm_fails(tmp_path, write(tmp_path, edit('slots = "all"', f"slots = {{ fraction_from = {value} }}")))
    assert "groups[0].slots" in line


# ---------------------------------------------------------------- mistakes the loader lets through

def test_fractional_dim_is_refused(tmp_path):
    with pytest.raises(ScenarioError, match="world.dim"):
        load_scenario(write(tmp_path, edit("[robots]", "[world]\ndim = 2.5\n\n[robots]")))


@pytest.mark.parametrize("dt", [math.nan, math.inf])
def test_non_finite_dt_override_is_refused(tmp_path, dt):
    with pytest.raises(ScenarioError, match="dt"):
        load_scenario(write(tmp_path, BASE), dt_s=dt)


@pytest.mark.parametrize("trigger", [
    '{ kind = "halfplane", point = [20.0, 0.0, 0.0], normal = [1.0, 0.0, 0.0] }',
    '{ kind = "halfplane", point = [20.0, 0.0], normal = [1.0, 0.0, 0.0] }',
    '{ kind = "disk", center = [20.0], radius = 3.0 }',
])
def test_trigger_dimension_must_match_the_world(tmp_path, trigger):
    text = edit('{ kind = "halfplane", point = [20.0, 0.0], normal = [1.0, 0.0] }', trigger)
    with pytest.raises(ScenarioError, match="groups"):
        load_scenario(write(tmp_path, text))


# ---------------------------------------------------------------- --robots on a random placement

def _random_start(path: Path, count: int, seed: int) -> np.ndarray:
    scenario = load_scenario(path, robots=count, seed=seed)
    assert scenario.robots.count == count and scenario.robots.leader == count - 1
    assert scenario.groups[0].slots == tuple(range(count))
    positions = initial_positions(scenario)
    assert positions.shape == (count, 2)
    assert start_problem(scenario, positions) is None      # connected, no overlap
    gaps = np.linalg.norm(positions[:, None] - positions[None], axis=2)[np.triu_indices(count, 1)]
    assert gaps.min() >= scenario.sensing.robot_diameter
    return positions


@pytest.mark.parametrize("count", [2, 7, 25])
def test_robots_override_on_random_placement(tmp_path, count):
    path = write(tmp_path, RANDOM)
    a = _random_start(path, count, seed=1)
    b = _random_start(path, count, seed=1)
    c = _random_start(path, count, seed=2)
    assert np.array_equal(a, b), "one seed must give one start"
    assert not np.array_equal(a, c), "another seed must give another start"


def test_random_placement_without_override_uses_count(tmp_path):
    scenario = load_scenario(write(tmp_path, RANDOM))
    assert initial_positions(scenario).shape == (5, 2)


def test_random_placement_needs_a_count(tmp_path):
    with pytest.raises(ScenarioError, match="robots.count"):
        load_scenario(write(tmp_path, edit("count = 5\n", "", RANDOM)))
