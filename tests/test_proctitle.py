"""Process titles: ps, top and pgrep tell the world, the spawner and each robot's slot apart."""

from __future__ import annotations

import os
import subprocess
import time

from swarm_contract.scenario import load_scenario
from swarm_runtime.process_title import robot_title, short_name, spawner_title, world_title
from tests.helpers import ROOT, wait_until

OPEN_FIELD = ROOT / "scenarios" / "open_field.toml"


def test_the_titles_name_the_role_the_slot_and_the_run():
    assert robot_title("demo") == "quietswarm robot run demo"
    assert robot_title("demo", 12) == "quietswarm robot slot 12 run demo"
    assert robot_title("demo", 12, 1) == "quietswarm robot slot 12 t1 run demo"
    assert world_title("open_field", "demo") == "quietswarm world open_field run demo"
    assert spawner_title("demo") == "quietswarm spawner run demo"
    assert spawner_title(None) == "quietswarm spawner"


def test_the_kernels_short_name_fits_its_15_characters():
    assert short_name(robot_title("demo", 12, 1)) == "qs robot 12"
    assert short_name(robot_title("demo", 1234567)) == "qs robot 123456"     # cut, not refused
    assert short_name(robot_title("demo")) == "qs robot"
    assert short_name(world_title("a_very_long_scenario_name", "demo")) == "qs world"
    assert short_name(spawner_title("demo")) == "qs spawner"


def _ps() -> dict[int, tuple[int, str, str]]:
    """pid -> (parent pid, short name, title), as ps shows them (-ww: lines of any width)."""
    out = subprocess.run(["ps", "-ww", "-eo", "pid=,ppid=,comm=,args="], capture_output=True, text=True,
                         check=True).stdout
    table = {}
    for line in out.splitlines():
        pid, ppid, rest = line.split(None, 2)
        comm, _, args = rest.partition(" ") if not rest.startswith("qs ") else _split_qs(rest)
        table[int(pid)] = (int(ppid), comm, args.strip())
    return table


def _split_qs(rest: str) -> tuple[str, str, str]:
    """`qs robot 12   quietswarm robot ...`: the short name holds spaces, the title starts at `quietswarm`."""
    comm, sep, args = rest.partition("quietswarm")
    return comm.strip(), sep, sep + args


def test_ps_and_pgrep_find_a_runs_processes_by_title(tmp_path, procs):
    prefix = f"titles-{os.getpid()}-{time.monotonic_ns()}"
    n = load_scenario(OPEN_FIELD).robots.count
    run = procs.start(["run", str(OPEN_FIELD), "--steps", "100000", "--dt", "0.05", "--quiet",
                       "--record", str(tmp_path / "titles.qsrec"), "--prefix", prefix])

    def seated() -> dict[int, str] | None:
        robots = {pid: args for pid, (_, _, args) in _ps().items()
                  if args.startswith("quietswarm robot slot ") and args.endswith(f" run {prefix}")}
        return robots if len(robots) == n else None
    robots = wait_until(seated, 60, f"{n} robots titled with their slots")
    table = _ps()
    assert table[run.pid][2] == f"quietswarm world open_field run {prefix}"
    assert table[run.pid][1] == "qs world"
    spawners = [pid for pid, (ppid, _, args) in table.items()
                if ppid == run.pid and args == f"quietswarm spawner run {prefix}"]
    assert len(spawners) == 1
    assert sorted(robots.values()) == sorted(f"quietswarm robot slot {s} run {prefix}" for s in range(n))
    assert all(table[pid][0] == spawners[0] for pid in robots)
    # pgrep finds one slot's process, and every process of the run
    found = subprocess.run(["pgrep", "-f", f"quietswarm robot slot 3 run {prefix}$"],
                           capture_output=True, text=True).stdout.split()
    assert [int(p) for p in found] == [pid for pid, args in robots.items() if " slot 3 " in args]
    everyone = {int(p) for p in subprocess.run(["pgrep", "-f", f"run {prefix}$"], capture_output=True,
                                               text=True).stdout.split()}
    assert everyone == {run.pid, spawners[0], *robots}
    assert run.poll() is None, run.stderr.read().decode()[-2000:] if run.stderr else ""
