"""A swarm on several hosts: the world's host and robot hosts, network namespaces on one machine.

Each robot host runs its robots (one spawner, as `swarm run` does) and, routed, a `swarm router`
that they connect to over the host's loopback; the router connects to the world, so the world
holds one connection per host. Direct, every robot connects to the world itself. Nothing goes
over the machine's own network: the hosts are joined by our own bridge (deploy/netns.py).

    python -m deploy.hosts [--sizes 100 200] [--modes routed direct] [--steps 300] [--dt 0.1]
                           [--robot-hosts 2] [--secure DIR] [--out DIR] [--markdown]

prints, per (mode, N): applied in their own period, latency p50 / p99, the world's CPU during
the run, the world's connections, join time (first to last join); every record checked.
`make demo-hosts` runs it. Faults between hosts: deploy/host_faults.py.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from benchmarks.common import Column, wait_for_quiet, cpu_seconds, load_note, machine_cpu_seconds, print_table
from deploy.netns import SUBNET, Host, Hosts
from deploy.study import add_study_args, start
from deploy.records import wait_for_step, world_time
from quietswarm.analysis.invariants import check_record, format_report
from quietswarm.analysis.timing_stats import timing_stats
from quietswarm.processes.supervisor import RobotFleet
from swarm_contract.record import read_record

ROOT = Path(__file__).resolve().parent.parent
SWARM = [sys.executable, "-m", "quietswarm.cli"]
SCALE = ROOT / "scenarios" / "scale.toml"
PORT = 7447
WORLD_ADDRESS = f"{SUBNET}.1"        # the world is the first host (deploy/netns.py)


@dataclass
class Layout:
    robots: int
    robot_hosts: int = 2
    routed: bool = True
    dt_s: float = 0.1
    steps: int = 300
    scenario: Path = SCALE
    join_timeout_s: float = 60.0        # each robot's (`swarm robot --join-timeout`)
    # The locked bus (docs/security.md): DIR passed as `--secure DIR` to world, routers, robots.
    secure: Path | None = None

    @property
    def mode(self) -> str:
        return ("routed" if self.routed else "direct") + (", locked" if self.secure else "")

    def host_names(self) -> list[str]:
        return ["world"] + [f"h{i}" for i in range(1, self.robot_hosts + 1)]

    def share(self, i: int) -> int:
        """Robots on robot host i (1-based): as even as the count allows."""
        base, extra = divmod(self.robots, self.robot_hosts)
        return base + (1 if i <= extra else 0)

    def secure_args(self) -> list[str]:
        return ["--secure", str(self.secure)] if self.secure else []

    def scheme(self) -> str:
        return "tls" if self.secure else "tcp"


@dataclass
class Deployment:
    """One run on hosts; `with` makes the hosts and removes every trace of them."""
    layout: Layout
    record: Path
    logs: Path
    world_args: list[str] = field(default_factory=list)
    hosts: Hosts = field(init=False)                # made by `with`
    world: subprocess.Popen | None = None
    routers: dict[str, subprocess.Popen] = field(default_factory=dict)
    fleets: dict[str, RobotFleet] = field(default_factory=dict)
    cpu_samples: list[tuple[float, float]] = field(default_factory=list)   # (unix time, world CPU s)
    busy_samples: list[tuple[float, float]] = field(default_factory=list)  # (unix time, machine busy s)
    _sampling: threading.Event = field(default_factory=threading.Event)

    def __enter__(self) -> Deployment:
        self.logs.mkdir(parents=True, exist_ok=True)
        self.hosts = Hosts(self.layout.host_names()).__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self._sampling.set()
        try:
            self.stop()
        finally:
            self.hosts.__exit__(*exc)

    # ------------------------------------------------------------ the pieces
    @property
    def world_host(self) -> Host:
        return self.hosts["world"]

    def world_endpoint(self) -> str:
        return f"{self.layout.scheme()}/{self.world_host.address}:{PORT}"

    def robot_endpoint(self, host: str) -> str:
        if self.layout.routed:      # the host's own router, on loopback (locked or not)
            return f"tcp/127.0.0.1:{PORT}"
        return self.world_endpoint()

    def _log(self, name: str):
        return open(self.logs / f"{name}.log", "a")

    def start_world(self) -> None:
        L = self.layout
        self.record.unlink(missing_ok=True)
        argv = [*SWARM, "world", str(L.scenario), "--robots", str(L.robots), "--dt", str(L.dt_s),
                "--steps", str(L.steps), "--listen", self.world_endpoint(), "--record", str(self.record),
                "--quiet", *L.secure_args(), *self.world_args]
        self.world = subprocess.Popen(self.world_host.command(argv), cwd=ROOT, stdin=subprocess.DEVNULL,
                                      stdout=self._log("world"), stderr=subprocess.STDOUT,
                                      start_new_session=True)
        self._wait_for_line("world", "world: waiting for", self.world)

    # The world and each router in a session of its own, as the robots' spawners are: with the
    # kernel's scheduler autogroups, each is then weighed as one group (as on a machine of its
    # own), not lumped with the others and with this script.
    def start_router(self, host: str) -> None:
        argv = [*SWARM, "router", "--listen", f"tcp/127.0.0.1:{PORT}", "--connect", self.world_endpoint(),
                *self.layout.secure_args()]
        self.routers[host] = subprocess.Popen(self.hosts[host].command(argv), cwd=ROOT,
                                              stdin=subprocess.DEVNULL, stdout=self._log(f"router-{host}"),
                                              stderr=subprocess.STDOUT, start_new_session=True)
        self._wait_for_line(f"router-{host}", "router: listening", self.routers[host])

    def kill_router(self, host: str) -> None:
        router = self.routers.pop(host)
        router.kill()
        router.wait(timeout=10)

    def start_robots(self, host: str, count: int) -> None:
        argv = ["--connect", self.robot_endpoint(host), "--join-timeout", str(self.layout.join_timeout_s),
                *self.layout.secure_args()]
        fleet = RobotFleet(argv, lambda pid: f"{host} pid {pid}", out=self._log(f"robots-{host}"),
                           launcher=self.hosts[host].command([]))
        fleet.start(count)
        self.fleets[host] = fleet

    def start(self) -> None:
        """World, then each robot host's router (routed) and robots; CPU sampled from here on."""
        self.start_world()
        threading.Thread(target=self._sample, daemon=True).start()
        for i, host in enumerate(self.layout.host_names()[1:], start=1):
            if self.layout.routed:
                self.start_router(host)
            self.start_robots(host, self.layout.share(i))

    def _wait_for_line(self, name: str, text: str, proc: subprocess.Popen, timeout_s: float = 30.0) -> None:
        path = self.logs / f"{name}.log"
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if text in path.read_text():
                return
            if proc.poll() is not None:
                raise RuntimeError(f"{name} ended with status {proc.returncode}: {path.read_text()[-800:]}")
            time.sleep(0.05)
        raise RuntimeError(f"{name}: no '{text}' within {timeout_s:g} s ({path})")

    def _sample(self) -> None:
        while not self._sampling.wait(0.5):
            try:
                cpu = cpu_seconds(self._world().pid)
            except OSError:        # the world has ended
                return
            now = time.time()
            self.cpu_samples.append((now, cpu))
            self.busy_samples.append((now, machine_cpu_seconds()))

    def world_connections(self) -> int:
        """Established TCP connections on the world's port, seen from the world's host."""
        out = subprocess.run(["ip", "netns", "exec", self.world_host.netns, "ss", "-Htn", "state",
                              "established", f"( sport = :{PORT} )"], capture_output=True, text=True).stdout
        return len([line for line in out.splitlines() if line.strip()])

    def outside_connections(self, host: str) -> int:
        """Established TCP connections of a host to other hosts (loopback not counted)."""
        out = subprocess.run(["ip", "netns", "exec", self.hosts[host].netns, "ss", "-Htn", "state",
                              "established"], capture_output=True, text=True).stdout
        return len([line for line in out.splitlines() if line.split() and
                    not line.split()[-1].startswith("127.") and not line.split()[-1].startswith("[::1]")])

    def wait_for_step(self, step: int, timeout_s: float) -> float:
        """Wait until the record holds `step`; the world's clock (record t) then."""
        def ended():
            return None if self.world.poll() is None else f"the world ended (status {self.world.returncode})"
        return wait_for_step(self.record, step, timeout_s, ended)

    def world_time(self) -> float:
        return world_time(self.record)

    def _world(self) -> subprocess.Popen:
        assert self.world is not None, "the deployment is not started"
        return self.world

    def wait(self) -> int:
        """Until the world ends (the run's own length, and some); its exit status."""
        timeout = 120 + 3 * self.layout.steps * self.layout.dt_s
        try:
            return self._world().wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"the world did not end within {timeout:g} s") from None

    def stop(self) -> dict[str, dict[int, int]]:
        """Robots leave on the world's stop (else escalated), routers on SIGTERM; the exits."""
        exits = {host: fleet.stop(grace_s=10.0) for host, fleet in self.fleets.items()}
        for host, router in self.routers.items():
            if router.poll() is None:
                router.terminate()
            try:
                exits[f"router-{host}"] = {router.pid: router.wait(timeout=10)}
            except subprocess.TimeoutExpired:
                router.kill()
                exits[f"router-{host}"] = {router.pid: router.wait()}
        self.fleets.clear()
        self.routers.clear()
        if self.world is not None and self.world.poll() is None:
            self.world.kill()
            self.world.wait()
        return exits

    # ------------------------------------------------------------ what a run measured
    def slots_of(self, record=None) -> dict[str, set[int]]:
        """Robot host -> the slots its robots joined (the join's `host` is the hostname)."""
        record = record or read_record(self.record)
        out: dict[str, set[int]] = {h: set() for h in self.layout.host_names()[1:]}
        for join in record.joins:
            out.setdefault(str(join.get("host")), set()).add(int(join["slot"]))
        return out

    def _rate(self, samples, start: float, end: float) -> float | None:
        inside = [(t, v) for t, v in samples if start <= t <= end]
        if len(inside) < 2:
            return None
        (t0, v0), (t1, v1) = inside[0], inside[-1]
        return (v1 - v0) / (t1 - t0)

    def measures(self) -> dict:
        record = read_record(self.record)
        report = check_record(record)
        stats = timing_stats(record)
        lat = stats["distributions"]["latency"]
        joins = [float(j["t"]) for j in record.joins]
        started = float(record.header["t_zero_unix"])
        # The run itself: from step 10 (past the start's transient) to the last step.
        steps_t = [float(s["t"]) for s in record.steps]
        window = (started + steps_t[min(10, len(steps_t) - 1)], started + steps_t[-1])
        world_cpu = self._rate(self.cpu_samples, *window)
        busy = self._rate(self.busy_samples, *window)
        return {"mode": self.layout.mode, "n": self.layout.robots, "ok": report.ok,
                "report": format_report(report), "steps": len(record.steps) - 1,
                "applied_share": stats["applied_share"],
                "latency_p50_ms": None if lat["p50"] is None else 1000 * lat["p50"],
                "latency_p99_ms": None if lat["p99"] is None else 1000 * lat["p99"],
                "world_cpu_pct": None if world_cpu is None else 100 * world_cpu,
                "machine_busy_pct": None if busy is None else 100 * busy,
                "join_s": (max(joins) - min(joins)) if joins else None,
                "real_time_factor": stats["stretch"]["real_time_factor"],
                "record": str(self.record)}


def run_layout(layout: Layout, out_dir: Path, world_args: Sequence[str] = ()) -> dict:
    """One run on hosts, start to end: its measures, the world's connections mid-run, and the
    exit status of every process (robots 0, routers 0 on SIGTERM, the world 0)."""
    name = f"hosts-{layout.mode.replace(', ', '-')}-{layout.robots}"
    with Deployment(layout, out_dir / f"{name}.qsrec", out_dir / f"{name}-logs", list(world_args)) as d:
        d.start()
        d.wait_for_step(20, timeout_s=layout.join_timeout_s + 60)
        connections = d.world_connections()
        leaving = {h: d.outside_connections(h) for h in layout.host_names()[1:]}
        status = d.wait()
        exits = d.stop()
    result = d.measures()
    result.update(world_status=status, connections=connections, leaving=leaving,
                  exits={k: sorted(set(v.values())) for k, v in exits.items()})
    return result


def make_material(folder: Path) -> Path:
    """The locked bus's material for a run on hosts: the world's certificate names its address."""
    subprocess.run([*SWARM, "secure", "init", str(folder), "--host", WORLD_ADDRESS], cwd=ROOT,
                   check=True, capture_output=True)
    return folder


COLUMNS: list[Column] = [
    ("mode", "mode", ""), ("n", "robots", "d"), ("connections", "world's connections", "d"),
    ("applied_pct", "applied in period %", ".2f"), ("latency_p50_ms", "latency p50 ms", ".1f"),
    ("latency_p99_ms", "latency p99 ms", ".1f"), ("world_cpu_pct", "world CPU % of a core", ".0f"),
    ("machine_busy_pct", "machine busy % of a core", ".0f"), ("join_s", "join s", ".2f"),
    ("real_time_factor", "real-time factor", ".3f"), ("load", "load avg at start", ".1f"),
    ("verdict", "swarm check", ""),
]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m deploy.hosts", description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[100, 200])
    p.add_argument("--modes", nargs="+", choices=("routed", "direct"), default=["routed", "direct"])
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--dt", type=float, default=0.1)
    p.add_argument("--robot-hosts", type=int, default=2)
    p.add_argument("--secure", type=Path, nargs="?", const=Path(), metavar="DIR",
                   help="the locked bus (docs/security.md): DIR from `swarm secure init DIR "
                        f"--host {WORLD_ADDRESS}`, or none to make it for the run")
    add_study_args(p)
    args = p.parse_args(argv)
    if args.robot_hosts < 2:
        p.error("--robot-hosts: at least 2")
    if os.geteuid() != 0:
        p.error("needs root (network namespaces)")
    out = start(args, "qs-hosts-")
    if args.secure is not None:
        if args.secure == Path():
            args.secure = make_material(out / "secure")
    rows, failed = [], False
    for n in args.sizes:
        for mode in args.modes:
            layout = Layout(n, args.robot_hosts, mode == "routed", args.dt, args.steps, secure=args.secure)
            wait_for_quiet(args.quiet_wait)     # other work on this machine skews a row
            load = os.getloadavg()[0]
            r = run_layout(layout, out)
            r["load"] = load
            r["applied_pct"] = None if r["applied_share"] is None else 100 * r["applied_share"]
            r["verdict"] = "OK" if r["ok"] else "FAILED"
            bad_exits = {k: v for k, v in r["exits"].items() if v != [0]}
            if not r["ok"] or r["world_status"] != 0 or bad_exits:
                failed = True
                print(f"{mode} N = {n}: world status {r['world_status']}, exits {bad_exits}\n{r['report']}",
                      file=sys.stderr)
            print(f"{mode} N = {n}: {r['record']}: {r['verdict']}", file=sys.stderr, flush=True)
            rows.append(r)
    print_table(f"{args.robot_hosts} robot hosts, Δt = {args.dt * 1000:g} ms, {args.steps} steps "
                f"({load_note()} at the end)", rows, COLUMNS, args.markdown)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
