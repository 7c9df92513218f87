"""The real-time arm's fault options (benchmarks/autonomous_realtime.py): the `[faults]` table it
writes into every map's scenario is one the scenario loader takes, and bad flags say what is wrong."""

from __future__ import annotations

import pytest

from benchmarks.autonomous_realtime import fault_table
from quietswarm.maps.generator import corridor_map
from swarm_contract.scenario import parse_scenario


def test_no_flags_no_faults():
    assert fault_table(0.0, "") == {}


def test_the_flags_make_a_faults_table_the_loader_takes():
    faults = fault_table(0.2, "0.3:0.02:0.06")
    assert faults == {"drop_command": 0.2, "delay_command": {"probability": 0.3, "min_s": 0.02, "max_s": 0.06}}
    raw = corridor_map("bend", 0).scenario_dict("autonomous_corners")
    raw["faults"] = faults
    s = parse_scenario(raw)
    assert s.faults.drop_command == 0.2 and s.faults.delay_command.max_s == 0.06


def test_a_malformed_delay_names_the_flag():
    with pytest.raises(SystemExit, match="--delay-command: want P:MIN:MAX"):
        fault_table(0.0, "0.3:0.02")
