"""Zenoh key expressions of a quietswarm run, built in this one place only.

Every run lives under one prefix (default ``quietswarm``), so several runs can share a router
without hearing each other. Robots address nothing but their own slot's keys: a per-robot
access-control list in the router (``qs/slot/3/cmd`` writable by robot 3 only) maps directly
onto this layout.

    {prefix}/world/alive            liveliness token of the world server
    {prefix}/robot/alive/{zid}      liveliness token of one robot process (its Zenoh session id)
    {prefix}/join                   queryable of the world: a robot asks, the world assigns a slot
    {prefix}/slot/{slot}/scan       world -> robot: that slot's private scan, once per period
    {prefix}/slot/{slot}/cmd        robot -> world: the motion command answering a scan
    {prefix}/ctl/stop               world -> everyone: the run is over
    {prefix}/state                  world -> observers: the run's public state (read-only tools)
"""

from __future__ import annotations

import re
from dataclasses import dataclass

DEFAULT_PREFIX = "quietswarm"
_SLOT_DIGITS = re.compile(r"0|[1-9][0-9]{0,8}")


@dataclass(frozen=True)
class Keys:
    prefix: str = DEFAULT_PREFIX

    def __post_init__(self) -> None:
        bad = set("*$?#") & set(self.prefix)
        if not self.prefix or bad or self.prefix.startswith("/") or self.prefix.endswith("/"):
            raise ValueError(f"key prefix {self.prefix!r}: must be a plain key like 'quietswarm' "
                             "(no wildcards, no leading or trailing '/')")

    @property
    def world_alive(self) -> str:
        return f"{self.prefix}/world/alive"

    def robot_alive(self, zid: str) -> str:
        return f"{self.prefix}/robot/alive/{zid}"

    @property
    def robot_alive_all(self) -> str:
        return f"{self.prefix}/robot/alive/*"

    @property
    def join(self) -> str:
        return f"{self.prefix}/join"

    def scan(self, slot: int) -> str:
        return f"{self.prefix}/slot/{slot}/scan"

    def cmd(self, slot: int) -> str:
        return f"{self.prefix}/slot/{slot}/cmd"

    @property
    def cmd_all(self) -> str:
        return f"{self.prefix}/slot/*/cmd"

    @property
    def stop(self) -> str:
        return f"{self.prefix}/ctl/stop"

    @property
    def state(self) -> str:
        """The one public key of a run: what an observer (a live view) may read, and nothing else."""
        return f"{self.prefix}/state"

    def zid_of_robot_alive(self, key: str) -> str | None:
        """The robot's session id from one of its liveliness keys, or None if not one."""
        head = f"{self.prefix}/robot/alive/"
        if not key.startswith(head) or "/" in key[len(head):] or key == head:
            return None
        return key[len(head):]

    def slot_of_cmd(self, key: str) -> int | None:
        """The slot number in a command key, or None if the key is not a command key."""
        parts = key.split("/")
        head = self.prefix.split("/")
        if len(parts) != len(head) + 3 or parts[:len(head)] != head:
            return None
        digits = parts[-2]
        # ASCII digits, no leading zero: exactly one key per slot (an ACL on the key must hold)
        if parts[-3] != "slot" or parts[-1] != "cmd" or not _SLOT_DIGITS.fullmatch(digits):
            return None
        return int(digits)
