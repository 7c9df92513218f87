"""Faults of the deployment itself, in real containers (podman, root):

    kill     a robot's container killed mid-run (`podman kill`), then one more replica
    pause    a robot's container frozen (`podman pause`, the cgroup freezer) for 3 s, another's
             for 13 s (past Zenoh's 10 s lease), then thawed
    world    the world's container killed mid-run: every robot must end by itself
    quota    one robot's container held to a small CPU share (`--cpu-quota` in a `--cpu-period`,
             as `--cpus` sets them): a late robot made real by the kernel's CPU quota

Each is a compose project of a world and identical robot replicas of one image (deploy/podman.py);
the record is checked with `swarm check`'s checker and every container removed at the end.

    python -m deploy.container_faults kill|pause|world [--out DIR]
    python -m deploy.container_faults quota [--quotas 0.05 0.01 0.005@1000 ...] [--markdown]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import Column, wait_for_quiet, load_note, print_table
from deploy.podman import Project, build_image
from deploy.study import add_study_args, finish, start
from deploy.records import first_applied_after, refused_by_slot, wait_for_step, world_time
from quietswarm import load_record
from quietswarm.analysis.invariants import check_record, format_report
from quietswarm.analysis.timing_stats import timing_stats
from swarm_contract.record import read_record

IMAGE = "localhost/quietswarm:test"
SCENARIO = "scenarios/open_field.toml"      # 6 robots, Δt = 50 ms
ROBOTS = 6
LEASE_S = 10.0                              # Zenoh's default lease


def _project(kind: str, out: Path, steps: int, join_timeout_s: float = 60.0) -> Project:
    return Project(f"qs-{kind}-{int(time.time()) % 100000}", IMAGE, out, SCENARIO, steps,
                   join_timeout_s, f"{kind}.qsrec")


def _ended(p: Project):
    def why() -> str | None:
        s = p.state(p.world())
        return None if s["Running"] else f"the world's container ended (status {s['ExitCode']})"
    return why


def _checked(p: Project) -> dict:
    record = read_record(p.record)
    report = check_record(record)
    return {"record": str(p.record), "ok": report.ok, "report": format_report(report),
            "summary": record.summary, "steps": len(record.steps) - 1}


def _finish(p: Project) -> dict:
    """Wait for the world's end and every robot's; every container's exit status."""
    world = p.wait(p.world(), timeout_s=120 + 3 * p.steps * 0.05)
    robots = {c: p.wait(c, timeout_s=30) for c in p.containers() if c != p.world()}
    return {"world_status": world, "robot_status": robots, "running_after": p.running()}


def _slot_of(record_path: Path, hostname: str) -> list[int]:
    return [int(j["slot"]) for j in read_record(record_path).joins if j.get("host") == hostname]


def kill(out: Path) -> dict:
    """Robot 3's container killed at step 60; once the world saw it leave, the dead container is
    removed and compose brings the replicas back to six: a new container, a new hostname.
    (Left in place, `up --scale` would start the dead container again instead: one more
    process of the same replica, which rejoins as well.)"""
    with _project("kill", out, steps=300) as p:
        p.up(ROBOTS)
        wait_for_step(p.record, 60, 120, _ended(p))
        victim = p.robot(3)
        victim_host = p.hostname(victim)
        slot = _slot_of(p.record, victim_host)
        p.podman_kill(victim)
        t_kill = world_time(p.record)
        deadline = time.monotonic() + 15
        while not read_record(p.record).events.get("leave") and time.monotonic() < deadline:
            time.sleep(0.2)
        p.podman("rm", victim)
        before = set(p.containers())
        p.up(ROBOTS)
        newcomer = sorted(set(p.containers()) - before)
        newcomer_host = p.hostname(newcomer[0]) if newcomer else ""
        end = _finish(p)
        r = {**_checked(p), **end, "victim": victim, "victim_slot": slot, "t_kill": t_kill,
             "newcomer": newcomer,
             "leaves": read_record(p.record).events.get("leave", []),
             "newcomer_slot": _slot_of(p.record, newcomer_host)}
        if r["newcomer_slot"]:
            join_t = [float(j["t"]) for j in read_record(p.record).joins if j.get("host") == newcomer_host]
            r["vacant_s"] = join_t[0] - t_kill
    return r


def pause(out: Path, short_s: float = 3.0, long_s: float = LEASE_S + 3.0) -> dict:
    """Robot 2 frozen for `short_s` from step 60, robot 4 for `long_s` from step 160."""
    steps = 160 + int((long_s + 15.0) / 0.05)
    with _project("pause", out, steps=steps) as p:
        p.up(ROBOTS)
        paused: dict[str, dict[str, Any]] = {}
        for container, step, length in ((p.robot(2), 60, short_s), (p.robot(4), 160, long_s)):
            wait_for_step(p.record, step, 120, _ended(p))
            host = p.hostname(container)
            p.podman("pause", container)
            t0 = world_time(p.record)
            time.sleep(length)
            p.podman("unpause", container)
            paused[container] = {"host": host, "paused_s": length, "t_pause": t0, "t_thaw": world_time(p.record)}
        end = _finish(p)
        record = read_record(p.record)
        refused = refused_by_slot(p.record)
        for container, info in paused.items():
            slots = _slot_of(p.record, info["host"])
            info.update(slots=slots,
                        refused=sum(refused.get(s, 0) for s in slots),
                        leaves=[e for e in record.events.get("leave", []) if e.get("host") == info["host"]],
                        back_s=first_applied_after(p.record, {slots[-1]}, info["t_thaw"])[slots[-1]],
                        said=p.logs(container).strip().splitlines()[-6:])
        r = {**_checked(p), **end, "paused": paused, "refused_by_slot": refused}
    return r


def world_killed(out: Path, join_timeout_s: float = 10.0) -> dict:
    """The world's container killed at step 60; how each robot ended, and when."""
    with _project("world", out, steps=400, join_timeout_s=join_timeout_s) as p:
        p.up_world_first(ROBOTS)
        wait_for_step(p.record, 60, 120, _ended(p))
        t0 = time.monotonic()
        p.podman_kill(p.world())
        robots = [c for c in p.containers() if c != p.world()]
        ended: dict[str, tuple[int | None, float]] = {}
        deadline = t0 + join_timeout_s + 30
        while len(ended) < len(robots) and time.monotonic() < deadline:
            for c in robots:
                if c not in ended and not p.state(c)["Running"]:
                    ended[c] = (p.state(c)["ExitCode"], time.monotonic() - t0)
            time.sleep(0.2)
        record = read_record(p.record)
        r = {"record": str(p.record), "robots": ended, "join_timeout_s": join_timeout_s,
             "running_after": p.running(), "summary": record.summary,
             "last_step": int(record.steps[-1]["step"]), "truncated": record.truncated,
             "ok": check_record(record).ok, "report": format_report(check_record(record))}
    return r


def parse_quota(text: str) -> tuple[float, int]:
    """CPUS or CPUS@PERIOD_MS: the share of a core, and the quota's period (default 100 ms, the
    kernel's; a quota under 1 ms is refused, so a smaller share needs a longer period)."""
    cpus, _, period = text.partition("@")
    return float(cpus), int(period or 100)


def quota(out: Path, cpus: float, period_ms: int = 100, steps: int = 400) -> dict:
    """Five replicas as they are and one held to `cpus` of a core in every `period_ms`:
    per-slot applied share, refused answers, latency, and the links."""
    period_us = period_ms * 1000
    with _project(f"quota{int(cpus * 1000)}-{period_ms}", out, steps=steps) as p:
        p.up(ROBOTS - 1)
        slow = p.robot_like("slow", "--cpu-period", str(period_us), "--cpu-quota", str(int(cpus * period_us)))
        slow_host = p.hostname(slow)
        end = _finish(p)
        slots = _slot_of(p.record, slow_host)
        r = {**_checked(p), **end, "cpus": cpus, "period_ms": period_ms}
        if not slots or r["steps"] < 1:     # too slow to join before the world gave up
            return {**r, "ok": r["ok"] and r["steps"] < 1, "joined": False}
        run = load_record(p.record)
        stats = timing_stats(read_record(p.record))
        slot = slots[0]
        own = run.timing["latency"][:, slot]
        own = own[np.isfinite(own)]
        compute = run.timing["compute"][:, slot]
        compute = compute[np.isfinite(compute)]
        others = [s for s in range(run.n_robots) if s != slot]
        joins = {int(j["slot"]): float(j["t"]) for j in read_record(p.record).joins}
        r.update(joined=True, slot=slot, join_after_s=joins[slot] - min(joins.values()),
                 slow_pct=100 * float(run.applied[1:, slot].mean()),
                 others_pct=100 * float(run.applied[1:][:, others].mean()),
                 slow_refused=refused_by_slot(p.record).get(slot, 0),
                 slow_p50_ms=1000 * float(np.percentile(own, 50)) if own.size else None,
                 slow_p99_ms=1000 * float(np.percentile(own, 99)) if own.size else None,
                 slow_compute_ms=1000 * float(np.median(compute)) if compute.size else None,
                 all_p50_ms=1000 * stats["distributions"]["latency"]["p50"],
                 links_min=int(run.link_counts.min()), links_max=int(run.link_counts.max()))
    return r


def verdict(r: dict) -> list[str]:
    wrong = [] if r["ok"] else [r["report"]]
    if r.get("running_after"):
        wrong.append(f"still running: {r['running_after']}")
    return wrong


QUOTA_COLUMNS: list[Column] = [
    ("cpus", "CPU share", "g"), ("period_ms", "quota period ms", "d"),
    ("join_after_s", "its join after the first s", ".1f"), ("slow_pct", "its applied %", ".1f"),
    ("others_pct", "others' applied %", ".1f"),
    ("slow_refused", "its answers refused as stale", "d"), ("slow_p50_ms", "its latency p50 ms", ".1f"),
    ("slow_p99_ms", "its latency p99 ms", ".1f"), ("slow_compute_ms", "its compute p50 ms", ".2f"),
    ("all_p50_ms", "everyone's p50 ms", ".1f"),
    ("links_min", "links min", "d"), ("verdict", "swarm check", ""),
]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m deploy.container_faults", description=__doc__.splitlines()[0])
    p.add_argument("fault", choices=("kill", "pause", "world", "quota"))
    p.add_argument("--quotas", type=parse_quota, nargs="+", metavar="CPUS[@PERIOD_MS]",
                   default=[(0.05, 100), (0.01, 100), (0.005, 1000), (0.002, 1000)])
    add_study_args(p)
    args = p.parse_args(argv)
    out = start(args, "qs-containers-")
    print(f"image {IMAGE}: ready in {build_image(IMAGE):.1f} s", file=sys.stderr)
    if args.fault == "quota":
        rows, wrong = [], []
        for cpus, period_ms in args.quotas:
            wait_for_quiet(args.quiet_wait)     # other work on this machine skews a row
            r = quota(out, cpus, period_ms)
            r["verdict"] = ("OK" if r["ok"] else "FAILED") if r["joined"] else "did not join: no run"
            wrong += verdict(r) if r["joined"] else []      # too slow to join is a finding, not a fault
            rows.append(r)
        print_table(f"one of {ROBOTS} robot containers held to a CPU share ({SCENARIO}, Δt = 50 ms; "
                    f"{load_note()} at the end)", rows, QUOTA_COLUMNS, args.markdown)
    else:
        r = {"kill": kill, "pause": pause, "world": world_killed}[args.fault](out)
        for key, value in r.items():
            if key not in ("report", "summary"):
                print(f"{key}: {value}")
        wrong = verdict(r)
    return finish(wrong)


if __name__ == "__main__":
    sys.exit(main())
