"""The CLI's error policy: our own bad-input errors (BadInput), a connection that failed and a
path that cannot be used are one line and exit 2; anything else is a bug and shows whole."""

from __future__ import annotations

import subprocess
import sys

import pytest

import quietswarm.commands.plot as plot_command
from quietswarm.cli import EXIT_USAGE, main
from tests.helpers import ROOT

OPEN_FIELD = str(ROOT / "scenarios" / "open_field.toml")


def _one_line(capsys, *words: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("swarm "), err
    for word in words:
        assert word in err, err
    return err


@pytest.mark.parametrize("flag, value", [("--crash", "x@5"), ("--pause", "2@50"), ("--late", "3"),
                                         ("--delay-scan", "0.2:a:b"), ("--fault-slots", "1,x")])
def test_a_malformed_fault_flag_is_one_line(capsys, tmp_path, flag, value):
    assert main(["run", OPEN_FIELD, flag, value, "--record", str(tmp_path / "x.qsrec")]) == EXIT_USAGE
    _one_line(capsys, flag)
    assert not (tmp_path / "x.qsrec").exists()


def test_a_bad_key_prefix_is_one_line(capsys, tmp_path):
    assert main(["world", OPEN_FIELD, "--prefix", "runs/*", "--record", str(tmp_path / "x.qsrec")]) == EXIT_USAGE
    _one_line(capsys, "key prefix")


def test_a_bad_value_of_a_study_tool_is_one_line(capsys, tmp_path):
    assert main(["check", str(tmp_path / "x.qsrec"), "--stall-periods", "0"]) == EXIT_USAGE
    _one_line(capsys, "--stall-periods")


@pytest.mark.parametrize("flag, value", [("--crash", "2@50"), ("--pause", "2@50-80"), ("--late", "3@20"),
                                         ("--restart", "40")])
def test_swarm_world_refuses_robot_process_faults(capsys, tmp_path, flag, value):
    record = tmp_path / "w.qsrec"
    assert main(["world", OPEN_FIELD, flag, value, "--record", str(record)]) == EXIT_USAGE
    _one_line(capsys, flag, "`swarm run`")
    assert not record.exists()


def test_swarm_world_refuses_the_scenarios_own_robot_process_faults(capsys, tmp_path):
    scenario = tmp_path / "crashing.toml"
    scenario.write_text((ROOT / "scenarios" / "open_field.toml").read_text()
                        + "\n[faults]\ncrash = [{step = 5, slot = 1}]\n")
    assert main(["world", str(scenario), "--record", str(tmp_path / "w.qsrec")]) == EXIT_USAGE
    _one_line(capsys, str(scenario), "faults.crash", "`swarm run`")


def test_a_connection_error_is_one_line(capsys, monkeypatch):
    def unreachable(*args, **kwargs):
        raise ConnectionError("tcp/127.0.0.1:1: no router there")
    monkeypatch.setattr(plot_command, "plot_record", unreachable)
    assert main(["plot", "any.qsrec"]) == EXIT_USAGE
    _one_line(capsys, "no router there")


@pytest.mark.parametrize("bug", [ValueError("a bug deep in a run"), KeyError("state"), TypeError("oops")])
def test_a_bug_is_not_turned_into_a_one_line_error(monkeypatch, bug):
    def broken(*args, **kwargs):
        raise bug
    monkeypatch.setattr(plot_command, "plot_record", broken)
    with pytest.raises(type(bug)):
        main(["plot", "any.qsrec"])


def test_a_bug_shows_its_traceback_from_the_command_line():
    program = ("import quietswarm.commands.plot as p, sys\n"
               "def broken(*a, **k): raise ValueError('a bug deep in a run')\n"
               "p.plot_record = broken\n"
               "from quietswarm.cli import main\n"
               "sys.exit(main(['plot', 'any.qsrec']))\n")
    done = subprocess.run([sys.executable, "-c", program], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 1, done.stderr
    assert "Traceback (most recent call last)" in done.stderr and "in broken" in done.stderr
    assert "ValueError: a bug deep in a run" in done.stderr
