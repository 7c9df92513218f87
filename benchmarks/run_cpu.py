"""Where the CPU of a real run goes: the world's threads, the robot processes, the machine.

    python -m benchmarks.run_cpu [--robots 300] [--dt 0.1] [--settle 7] [--seconds 6] [--repeat 2]

Starts `swarm run scenarios/scale.toml --robots N --dt D`, lets it settle (joins, the first
periods), then reads utime + stime from /proc over a window: the world's process by thread
(its main thread, its other Python threads such as zenoh-python's callback thread, Zenoh's
own runtime threads by name) and every robot process (the spawner's children, found by the
run's own key prefix on their command lines) and the world's stall watchers, beside the whole
machine's busy time. Cores =
CPU seconds per second of the window. CPU per answer = the robots' CPU / (N / Δt).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from benchmarks.common import PYTHON, ROOT, machine_cpu_seconds, print_table
from quietswarm.processes.supervisor import processes_mentioning

HZ = os.sysconf("SC_CLK_TCK")


def _cpu_s(stat_path: str) -> float:
    fields = open(stat_path).read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / HZ     # utime + stime


def _world_threads(pid: int) -> dict[str, float]:
    """CPU seconds so far of the world's threads, grouped: main, python, or Zenoh's names."""
    out: defaultdict[str, float] = defaultdict(float)
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            name = open(f"/proc/{pid}/task/{tid}/comm").read().strip()
            cpu = _cpu_s(f"/proc/{pid}/task/{tid}/stat")
        except OSError:
            continue
        group = "main thread" if tid == str(pid) else name.rstrip("0123456789-") or name
        out[group] += cpu
    return out


def _cpu_of(pids: list[int]) -> float:
    """CPU seconds so far of these processes (the robots and their spawner, or the watchers)."""
    total = 0.0
    for pid in pids:
        try:
            total += _cpu_s(f"/proc/{pid}/stat")
        except OSError:     # one that ended in the window counts up to its last reading
            pass
    return total


def measure(n: int, dt_s: float, settle_s: float, window_s: float) -> dict:
    prefix = f"cpu{os.getpid()}n{n}"     # the run's keys: how its robot processes are found
    with tempfile.TemporaryDirectory(prefix="run-cpu-") as tmp:
        run = subprocess.Popen([PYTHON, "-m", "quietswarm.cli", "run", "scenarios/scale.toml",
                                "--robots", str(n), "--dt", str(dt_s),
                                "--steps", str(int((settle_s + window_s + 5) / dt_s)), "--prefix", prefix,
                                "--record", str(Path(tmp) / "run.qsrec"), "--quiet"],
                               cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            time.sleep(settle_s)
            robots = [p for p in processes_mentioning(prefix) if p != run.pid]   # and the spawner
            # this world's watchers, one per CPU: their last argument is the world's pid
            watchers = sorted(set(processes_mentioning("world_server.stallwatch"))
                              & set(processes_mentioning(f"\0{run.pid}\0")))
            w0, r0, m0, t0 = _world_threads(run.pid), _cpu_of(robots), machine_cpu_seconds(), time.monotonic()
            s0 = _cpu_of(watchers)
            time.sleep(window_s)
            w1, r1, m1, t1 = _world_threads(run.pid), _cpu_of(robots), machine_cpu_seconds(), time.monotonic()
            s1 = _cpu_of(watchers)
        finally:
            run.wait(timeout=120)
    span = t1 - t0
    world = {group: (w1[group] - w0.get(group, 0.0)) / span for group in w1}
    row = {"n": n, "dt_ms": dt_s * 1e3, "world": sum(world.values()),
           "world_main": world.get("main thread", 0.0), "world_python": world.get("python", 0.0),
           "world_zenoh": sum(v for k, v in world.items() if k not in ("main thread", "python")),
           "robots": (r1 - r0) / span, "machine": (m1 - m0) / span, "processes": len(robots),
           "watchers": (s1 - s0) / span, "watcher_count": len(watchers)}
    row["per_answer_ms"] = 1e3 * row["robots"] / (n / dt_s)
    return row


COLUMNS = [("n", "N", "d"), ("dt_ms", "Δt ms", ".0f"), ("world", "world cores", ".2f"),
           ("world_main", "main thread", ".2f"), ("world_python", "other Python threads", ".2f"),
           ("world_zenoh", "Zenoh threads", ".2f"), ("robots", "robots cores", ".2f"),
           ("per_answer_ms", "robot CPU per answer ms", ".3f"), ("watchers", "stall watchers cores", ".3f"),
           ("watcher_count", "watchers", "d"), ("machine", "machine cores", ".2f"),
           ("processes", "robot processes", "d")]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.run_cpu", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robots", type=int, nargs="+", default=[300])
    p.add_argument("--dt", type=float, default=0.1)
    p.add_argument("--settle", type=float, default=7.0, help="seconds before the window")
    p.add_argument("--seconds", type=float, default=6.0, help="the measured window")
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--markdown", action="store_true")
    a = p.parse_args(argv)
    rows = [measure(n, a.dt, a.settle, a.seconds) for n in a.robots for _ in range(a.repeat)]
    print_table("CPU of a real run (scenarios/scale.toml), cores = CPU seconds per second", rows,
                COLUMNS, a.markdown,
                notes=["world = the `swarm run` process (world server and supervisor); robots = "
                       "the forked robot processes and their spawner; stall watchers = the "
                       "world's host-stall watchers (world_server/stallwatch.py), all together; "
                       "machine = /proc/stat busy, everything."])
    return 0


if __name__ == "__main__":
    sys.exit(main())
