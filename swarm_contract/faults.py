"""Faults to inject, seeded and replayable: the `[faults]` table of a scenario and its CLI flags.

Network faults are injected by the world, in the application (this kernel has no netem): on
the scans it publishes and on the commands it receives. Whether a given message is dropped,
delayed, duplicated or reordered is a pure function of (seed, channel, slot, seq), not of the
order in which Zenoh threads happen to deliver things, so the same seed injects the same faults
on replay. Process faults (late, crashed, restarted, paused robots, a killed world) happen at
given steps. docs/faults.md says what each one does.
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass, fields
from typing import Any

from swarm_contract.specs import SpecError, check_keys, number


@dataclass(frozen=True)
class Delay:
    probability: float      # share of messages delayed
    min_s: float
    max_s: float            # a delay past the period makes a command stale


@dataclass(frozen=True)
class SlotAtStep:
    step: int
    slot: int


@dataclass(frozen=True)
class Pause:
    step: int
    slot: int
    resume_step: int


@dataclass(frozen=True)
class Late:
    step: int
    count: int              # robot processes that start only at this step


@dataclass(frozen=True)
class FaultSpec:
    drop_scan: float = 0.0
    drop_command: float = 0.0
    delay_scan: Delay | None = None
    delay_command: Delay | None = None
    duplicate: float = 0.0  # each scan and command, sent (or taken) twice
    reorder: float = 0.0    # held back past the next message of its slot
    slots: tuple[int, ...] | None = None     # network faults only for these slots (None: all)
    late: tuple[Late, ...] = ()
    crash: tuple[SlotAtStep, ...] = ()       # SIGKILL the process holding the slot
    restart: tuple[int, ...] = ()            # steps at which a fresh robot process starts
    pause: tuple[Pause, ...] = ()            # SIGSTOP at step, SIGCONT at resume_step
    kill_world: int | None = None            # the world SIGKILLs itself after this step

    @property
    def any_network(self) -> bool:
        return bool(self.drop_scan or self.drop_command or self.delay_scan or self.delay_command
                    or self.duplicate or self.reorder)

    @property
    def late_count(self) -> int:
        return sum(late.count for late in self.late)

    def to_dict(self) -> dict[str, Any]:
        import dataclasses
        return dataclasses.asdict(self)


NO_FAULTS = FaultSpec()
_PROBABILITIES = ("drop_scan", "drop_command", "duplicate", "reorder")


def _int(table: dict, key: str, path: str, lo: int = 0) -> int:
    value = table[key]
    if type(value) is not int or value < lo:
        raise SpecError(f"{path}.{key}: must be an integer >= {lo}, got {value!r}")
    return value


def _delay(table: Any, path: str) -> Delay:
    check_keys(table, path, {"max_s"}, {"probability", "min_s"})
    d = Delay(number(table, "probability", path, 0.0, 1.0) if "probability" in table else 1.0,
              number(table, "min_s", path, 0.0) if "min_s" in table else 0.0,
              number(table, "max_s", path, 0.0))
    if d.min_s > d.max_s:
        raise SpecError(f"{path}: min_s {d.min_s} > max_s {d.max_s}")
    return d


def _list(table: dict, key: str, path: str) -> list:
    value = table.get(key, [])
    if not isinstance(value, list):
        raise SpecError(f"{path}.{key}: must be a list of tables")
    return value


def parse_faults(table: Any, n_robots: int, path: str = "faults") -> FaultSpec:
    known = {f.name for f in fields(FaultSpec)}
    check_keys(table, path, set(), known)
    values: dict[str, Any] = {k: number(table, k, path, 0.0, 1.0) for k in _PROBABILITIES if k in table}
    for key in ("delay_scan", "delay_command"):
        if key in table:
            values[key] = _delay(table[key], f"{path}.{key}")

    def slot(item: dict, where: str) -> int:
        s = _int(item, "slot", where)
        if s >= n_robots:
            raise SpecError(f"{where}.slot: {s} is out of range [0, {n_robots - 1}]")
        return s

    if "slots" in table:
        raw = table["slots"]
        if not isinstance(raw, list) or not all(type(s) is int and 0 <= s < n_robots for s in raw):
            raise SpecError(f"{path}.slots: must be a list of slots in [0, {n_robots - 1}]")
        values["slots"] = tuple(raw)
    late: list[Late] = []
    for i, item in enumerate(_list(table, "late", path)):
        where = f"{path}.late[{i}]"
        check_keys(item, where, {"step", "count"})
        late.append(Late(_int(item, "step", where, 1), _int(item, "count", where, 1)))
    values["late"] = tuple(late)
    if sum(one.count for one in late) >= n_robots:
        raise SpecError(f"{path}.late: at least one robot must start on time")
    crash: list[SlotAtStep] = []
    for i, item in enumerate(_list(table, "crash", path)):
        where = f"{path}.crash[{i}]"
        check_keys(item, where, {"step", "slot"})
        crash.append(SlotAtStep(_int(item, "step", where, 1), slot(item, where)))
    values["crash"] = tuple(crash)
    raw = table.get("restart", [])
    if not isinstance(raw, list) or not all(type(s) is int and s >= 1 for s in raw):
        raise SpecError(f"{path}.restart: must be a list of steps >= 1")
    values["restart"] = tuple(raw)
    pause: list[Pause] = []
    for i, item in enumerate(_list(table, "pause", path)):
        where = f"{path}.pause[{i}]"
        check_keys(item, where, {"step", "slot", "resume_step"})
        p = Pause(_int(item, "step", where, 1), slot(item, where), _int(item, "resume_step", where, 1))
        if p.resume_step <= p.step:
            raise SpecError(f"{where}.resume_step: must come after step {p.step}")
        pause.append(p)
    values["pause"] = tuple(pause)
    if "kill_world" in table:
        values["kill_world"] = _int(table, "kill_world", path, 1)
    return FaultSpec(**values)


class FaultDice:
    """Seeded, order-free decisions: u(channel, slot, seq) is a fixed uniform number in [0, 1)."""

    def __init__(self, seed: int):
        self._key = struct.pack("<q", seed)

    def uniform(self, channel: str, slot: int, seq: int, draw: int = 0) -> float:
        digest = hashlib.blake2b(struct.pack("<qqq", slot, seq, draw) + channel.encode(),
                                 key=self._key, digest_size=8).digest()
        return int.from_bytes(digest, "little") / 2.0 ** 64
