"""Process faults, carried out by the supervisor at given steps of a run on this machine:
late robots, crashed (SIGKILL), restarted and paused (SIGSTOP / SIGCONT) robot processes.

They run as a step hook on the world loop's thread, right after a step is recorded, and each
is recorded as a `fault` event. What the world then sees (a liveliness token going, a fresh
process joining the vacant slot) it records by itself as `leave` and `join`.
"""

from __future__ import annotations

import os
import signal

from quietswarm.processes.supervisor import RobotFleet
from swarm_contract.faults import FaultSpec


class ProcessFaults:
    def __init__(self, spec: FaultSpec, fleet: RobotFleet, world):
        self.spec = spec
        self.fleet = fleet
        self.world = world
        self._paused: dict[int, int] = {}    # slot -> pid stopped

    def _event(self, step: int, kind: str, **detail) -> None:
        self.world.record_event({"type": "fault", "kind": kind, "step": step,
                                 "t": self.world.now(), **detail})

    def _pid_of(self, slot: int) -> int | None:
        tenant = self.world.slots.tenants().get(slot)
        return tenant.pid if tenant is not None else None

    def _signal(self, pid: int, sig: int) -> bool:
        try:
            os.kill(pid, sig)
            return True
        except ProcessLookupError:
            return False

    def __call__(self, step: int) -> None:
        spec = self.spec
        for late in spec.late:
            if late.step == step:
                for _ in range(late.count):
                    self._event(step, "late_start", pid=self.fleet.spawn())
        for crash in spec.crash:
            if crash.step == step:
                pid = self._pid_of(crash.slot)
                done = pid is not None and self._signal(pid, signal.SIGKILL)
                self._event(step, "crash", slot=crash.slot, pid=pid, done=done)
        for restart_step in spec.restart:
            if restart_step == step:
                self._event(step, "restart", pid=self.fleet.spawn())
        for pause in spec.pause:
            if pause.step == step:
                pid = self._pid_of(pause.slot)
                done = pid is not None and self._signal(pid, signal.SIGSTOP)
                if done and pid is not None:
                    self._paused[pause.slot] = pid
                self._event(step, "pause", slot=pause.slot, pid=pid, done=done)
            if pause.resume_step == step and pause.slot in self._paused:
                pid = self._paused.pop(pause.slot)
                self._event(step, "resume", slot=pause.slot, pid=pid, done=self._signal(pid, signal.SIGCONT))

    def release(self) -> None:
        """Continue anything still stopped, so shutdown signals can be handled."""
        for pid in self._paused.values():
            self._signal(pid, signal.SIGCONT)
        self._paused.clear()
