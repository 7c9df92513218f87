"""Memory of one process: a bare Zenoh client and a real robot process, with and without numpy.

    python -m benchmarks.memory
    python -m benchmarks.memory --instances 5 --markdown

This process opens a Zenoh router on tcp loopback (no world: nobody answers a robot's join, so
a robot idles in its join loop, session open, liveliness token declared). For each kind below,
--instances processes are started at once (fork+exec, one process group, killed at the end),
each is measured once it is ready and has settled for --settle seconds, and the median is
printed. USS = Private_Clean + Private_Dirty of /proc/PID/smaps_rollup (what the process adds
to the machine: the cost of one more robot); PSS shares the shared pages out; RSS counts shared
library pages in full. MB = 10^6 bytes.

Kinds:
  python                 the venv's interpreter alone (site imports only), sleeping
  import numpy           python + ``import numpy`` (what numpy would add to a robot)
  import zenoh+msgpack   python + the bare client's imports, no session
  bare client            benchmarks.bare_client: session open, one publisher, one subscriber
  bare client + numpy    the same with ``--import numpy``
  import robot_agent     python + robot_agent.cli and robot_agent.robot_process (the robot's imports)
  robot (idle)           ``python -m robot_agent --connect ...`` (a robot started by hand,
                         or in a container): session, liveliness token, join loop
  robot (forked)         the same robot forked by ``quietswarm.processes.spawner`` (what `swarm run`
                         starts): it shares the spawner's imported pages until it writes them
  robot + numpy          the same robot with ``import numpy`` first (what numpy would add)
  robot via swarm CLI    ``python -m quietswarm.cli robot ...`` (= ``swarm robot``): the same
                         robot behind the full CLI's imports

Column `start cpu s`: CPU the process used from exec until measured (start-up plus --settle
idle): what a start-up storm of N such processes costs, N x this / cores. `ready s`: from the
spawn of the --instances processes (together) until all were ready.
Column `numpy`: whether numpy's core extension is mapped into the process (/proc/PID/maps).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.common import (PYTHON, cpu_seconds, load_note, log, median, memory_mb, print_table,
                               thread_count, zenoh_config)
from benchmarks.procs import ProcessGroup, exit_on_sigterm
from quietswarm.processes.ports import free_tcp_port

PREFIX = "benchmem"
_SLEEP_AFTER_READY = "import sys, time; open(sys.argv[1], 'w').close(); time.sleep(1e6)"


def _import_only(modules: str) -> list[str]:
    return [PYTHON, "-c", f"{modules}; {_SLEEP_AFTER_READY}" if modules else _SLEEP_AFTER_READY]


def _forked_child(pid: int) -> int:
    """The robot a quietswarm.processes.spawner (started with count 1) forked: what is measured."""
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            kids = f.read().split()
        if kids:
            return int(kids[0])
        time.sleep(0.02)
    raise RuntimeError(f"spawner {pid} forked no robot")


def kinds(endpoint: str) -> list[tuple[str, str, object]]:
    """(name, how ready is seen, argv builder(index, ready_file, parent pid)); the name of a forked kind
    ends in "(forked)" and its measured process is the one its command forks."""
    robot = ["--connect", endpoint, "--prefix", PREFIX, "--join-timeout", "3600"]
    robot_np = ("import numpy, sys; from robot_agent.cli import main; "
                f"sys.exit(main([{', '.join(repr(a) for a in robot)}]))")
    client = [PYTHON, "-m", "benchmarks.bare_client", "--connect", endpoint, "--prefix", PREFIX]
    return [
        ("python", "file", lambda i, f, parent: [*_import_only(""), f]),
        ("import numpy", "file", lambda i, f, parent: [*_import_only("import numpy"), f]),
        ("import zenoh+msgpack", "file", lambda i, f, parent: [*_import_only("import zenoh, msgpack"), f]),
        ("bare client", "hello", lambda i, f, parent: [*client, "--slot", str(i)]),
        ("bare client + numpy", "hello", lambda i, f, parent: [*client, "--slot", str(100 + i), "--import", "numpy"]),
        ("import robot_agent", "file",
         lambda i, f, parent: [*_import_only("import robot_agent.cli, robot_agent.robot_process"), f]),
        ("robot (idle)", "token", lambda i, f, parent: [PYTHON, "-m", "robot_agent", *robot]),
        ("robot (forked)", "token",
         lambda i, f, parent: [PYTHON, "-m", "quietswarm.processes.spawner", str(parent), "1", *robot]),
        ("robot + numpy", "token", lambda i, f, parent: [PYTHON, "-c", robot_np]),
        ("robot via swarm CLI", "token", lambda i, f, parent: [PYTHON, "-m", "quietswarm.cli", "robot", *robot]),
    ]


class _Watch:
    """Router-side evidence that a client is up: hellos on PREFIX/slot/*/cmd, robot tokens."""

    def __init__(self, session) -> None:
        import msgpack
        self.hello_pids: set[int] = set()
        self.tokens = 0
        self._held = [
            session.declare_subscriber(f"{PREFIX}/slot/*/cmd", self._on_cmd),
            session.liveliness().declare_subscriber(f"{PREFIX}/robot/alive/*", self._on_token),
        ]
        self._unpack = msgpack.unpackb

    def _on_cmd(self, sample) -> None:
        try:
            msg = self._unpack(sample.payload.to_bytes())
            if msg.get("seq") == -1:
                self.hello_pids.add(int(msg["pid"]))
        except Exception:
            pass

    def _on_token(self, sample) -> None:
        if str(sample.kind).endswith("PUT"):
            self.tokens += 1


def _has_numpy(pid: int) -> bool:
    with open(f"/proc/{pid}/maps") as f:
        return "_multiarray_umath" in f.read()


def measure_kind(name, ready, build, watch: _Watch, instances: int, settle_s: float,
                 timeout_s: float = 60.0) -> dict:
    with tempfile.TemporaryDirectory(prefix="bench-mem-") as tmp, \
            ProcessGroup(f"mem-{name.split()[0]}") as group:
        tokens0 = watch.tokens
        files = [Path(tmp) / f"ready-{i}" for i in range(instances)]
        t0 = time.monotonic()
        procs = [group.spawn(build(i, str(files[i]), group.parent_pid)) for i in range(instances)]

        def is_ready() -> bool:
            if ready == "file":
                return all(f.exists() for f in files)
            if ready == "hello":
                return all(p.pid in watch.hello_pids for p in procs)
            return watch.tokens - tokens0 >= instances

        deadline = time.monotonic() + timeout_s
        while not is_ready():
            dead = [p for p in procs if p.poll() is not None]
            if dead or time.monotonic() > deadline:
                raise RuntimeError(f"{name}: {'a process exited' if dead else 'not ready in time'}; "
                                   f"log {group.log_path}:\n{group.log_tail()}")
            time.sleep(0.02)
        ready_s = time.monotonic() - t0
        time.sleep(settle_s)
        pids = [_forked_child(p.pid) if name.endswith("(forked)") else p.pid for p in procs]
        mems = [memory_mb(pid) for pid in pids]
        threads = [thread_count(pid) for pid in pids]
        numpy = [_has_numpy(pid) for pid in pids]
        cpu = [cpu_seconds(pid) for pid in pids]
    return {"kind": name, "instances": instances,
            "uss_mb": median(m["uss_mb"] for m in mems), "pss_mb": median(m["pss_mb"] for m in mems),
            "rss_mb": median(m["rss_mb"] for m in mems), "threads": int(median(threads)),
            "numpy": "yes" if all(numpy) else ("no" if not any(numpy) else "some"),
            "ready_s": ready_s, "cpu_s": median(cpu)}


def rows(instances: int = 3, settle_s: float = 1.0) -> list[dict]:
    """One dict per kind: median USS, PSS, RSS (MB), threads, and seconds until all were ready."""
    import zenoh
    port = free_tcp_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    session = zenoh.open(zenoh_config("router", listen=[endpoint]))
    out = []
    try:
        watch = _Watch(session)
        for name, ready, build in kinds(endpoint):
            log(f"memory: {name}")
            out.append(measure_kind(name, ready, build, watch, instances, settle_s))
        del watch
    finally:
        import threading
        t = threading.Thread(target=session.close, daemon=True)   # close() can block
        t.start()
        t.join(timeout=5.0)
    base = {r["kind"]: r["uss_mb"] for r in out}
    for r in out:
        r["uss_x300_mb"] = r["uss_mb"] * 300
        r["uss_over_python_mb"] = r["uss_mb"] - base.get("python", 0.0)
    return out


COLUMNS = [("kind", "process", ""), ("uss_mb", "USS MB", ".1f"), ("pss_mb", "PSS MB", ".1f"),
           ("rss_mb", "RSS MB", ".1f"), ("uss_over_python_mb", "USS - python", ".1f"),
           ("uss_x300_mb", "USS x 300", ".0f"), ("threads", "threads", "d"), ("cpu_s", "start cpu s", ".3f"),
           ("ready_s", "ready s", ".2f"), ("numpy", "numpy", "")]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.memory", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--instances", type=int, default=3, help="processes of each kind (median)")
    p.add_argument("--settle", type=float, default=1.0, help="seconds between ready and measuring")
    p.add_argument("--markdown", action="store_true")
    a = p.parse_args(argv)
    exit_on_sigterm()
    result = rows(a.instances, a.settle)
    print_table(f"Memory per process (median of {a.instances}; MB = 10^6 bytes)", result, COLUMNS,
                a.markdown, notes=["USS = Private_Clean + Private_Dirty (smaps_rollup): the memory one "
                                   "more such process adds; x 300 = 300 robots.",
                                   "robot processes are idle in their join loop (no world answers).",
                                   f"start cpu s and ready s depend on load: {load_note()}"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
