"""What the run cost in CPU: the robots' processes on this machine and the world's own, from
/proc, between the first scan and the end (joins and the rehearsal before it are left out).

The world reads each held slot's process (a tenant on the world's clock is on this machine:
swarm_contract/clock_domain.py) once as the run starts and once as it ends; the summary's `cpu`
then says how much CPU the robots spent per answer. A robot on another machine, or one that
came or went meanwhile, is not counted (`robots` says how many were).
"""

from __future__ import annotations

import os
import time

from world_server.slots import Tenant

_TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


def process_cpu_s(pid: int) -> float | None:
    """User + system CPU of every thread of `pid` so far, or None if it is gone."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            fields = f.read().rsplit(b")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) * _TICK_S     # utime, stime (fields 14, 15)


class RunCpu:
    def __init__(self) -> None:
        self._robots: dict[int, float] = {}     # pid -> CPU at the start
        self._world = 0.0
        self._t0 = 0.0

    def begin(self, tenants: dict[int, Tenant]) -> None:
        self._t0, self._world = time.monotonic(), process_cpu_s(os.getpid()) or 0.0
        for tenant in tenants.values():
            if tenant.same_clock and (cpu := process_cpu_s(tenant.pid)) is not None:
                self._robots[tenant.pid] = cpu

    def end(self, tenants: dict[int, Tenant], answers: int) -> dict:
        """The summary's `cpu`: the robots' and the world's CPU seconds over `wall_s`, and
        `answers` (the commands the world received: applied, stale, duplicate)."""
        if not self._t0:
            return {}
        robots, spent = 0, 0.0
        for tenant in tenants.values():
            before = self._robots.get(tenant.pid)
            if before is not None and (now := process_cpu_s(tenant.pid)) is not None:
                robots, spent = robots + 1, spent + now - before
        return {"wall_s": time.monotonic() - self._t0, "world_cpu_s": (process_cpu_s(os.getpid()) or 0.0) - self._world,
                "robots": robots, "robots_cpu_s": spent, "answers": answers, "held": len(tenants)}
