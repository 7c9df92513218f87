"""Zenoh key expressions of a quietswarm run, built in this one place only.

Every run lives under one prefix (default ``quietswarm``), so several runs can share a router
without hearing each other. Robots address nothing but their own slot's keys, so a per-robot
access-control list in the router maps directly onto this layout (docs/security.md).

    {prefix}/world/alive            liveliness token of the world server
    {prefix}/robot/alive/{id}       liveliness token of one robot process: its Zenoh session id,
                                    or on the locked bus its tenancy's user (slot-{slot}-{tenancy})
    {prefix}/join                   queryable of the world: a robot asks, the world assigns a slot
    {prefix}/join/newcomer.H        the same for robot host H's own newcomer (locked bus, --hosts)
    {prefix}/slot/{slot}/scan       world -> robot: that slot's private scan, once per period
    {prefix}/slot/{slot}/cmd        robot -> world: the motion command answering a scan
    {prefix}/ctl/stop               world -> everyone: the run is over
    {prefix}/state                  world -> observers: the run's public state (read-only tools)
    {prefix}/bus/table              world -> robot hosts' routers: the locked bus's users of the run

On the locked bus (`--secure`) a slot's scan and command keys also name its tenancy, the n-th
time the slot was given out: {prefix}/slot/{slot}/{tenancy}/scan and .../cmd. Each tenancy has
its own credential, allowed on its own keys only, so a credential stops working for a slot the
moment the slot is given to someone else.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from swarm_contract.errors import BadInput
from swarm_contract.secure_dir import NEWCOMER_USER

DEFAULT_PREFIX = "quietswarm"
_SLOT_DIGITS = re.compile(r"0|[1-9][0-9]{0,8}")


@dataclass(frozen=True)
class Keys:
    prefix: str = DEFAULT_PREFIX

    def __post_init__(self) -> None:
        bad = set("*$?#") & set(self.prefix)
        if not self.prefix or bad or self.prefix.startswith("/") or self.prefix.endswith("/"):
            raise BadInput(f"key prefix {self.prefix!r}: must be a plain key like 'quietswarm' "
                           "(no wildcards, no leading or trailing '/')")

    @property
    def world_alive(self) -> str:
        return f"{self.prefix}/world/alive"

    def robot_alive(self, identity: str) -> str:
        return f"{self.prefix}/robot/alive/{identity}"

    @property
    def robot_alive_all(self) -> str:
        return f"{self.prefix}/robot/alive/*"

    @property
    def join(self) -> str:
        return f"{self.prefix}/join"

    def join_as(self, user: str) -> str:
        """Where a newcomer asks: the shared newcomer at `join`, a robot host's own newcomer
        (`swarm secure init --hosts`) at a key only its user may query, so the world knows the host."""
        return self.join if user in ("", NEWCOMER_USER) else f"{self.prefix}/join/{user}"

    def _slot(self, slot: int, tenancy: int | None) -> str:
        return f"{self.prefix}/slot/{slot}" + ("" if tenancy is None else f"/{tenancy}")

    def scan(self, slot: int, tenancy: int | None = None) -> str:
        return f"{self._slot(slot, tenancy)}/scan"

    def cmd(self, slot: int, tenancy: int | None = None) -> str:
        return f"{self._slot(slot, tenancy)}/cmd"

    @property
    def cmd_all(self) -> str:
        return f"{self.prefix}/slot/*/cmd"

    @property
    def cmd_all_tenancies(self) -> str:
        """Every command key of the locked bus (the world's own session is not filtered)."""
        return f"{self.prefix}/slot/*/*/cmd"

    @property
    def stop(self) -> str:
        return f"{self.prefix}/ctl/stop"

    @property
    def bus_table(self) -> str:
        """Locked bus: the queryable a robot host's router asks for the run's table of users."""
        return f"{self.prefix}/bus/table"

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
        """The slot number in a command key (with or without its tenancy), or None if the key
        is not a command key."""
        parts = key.split("/")
        head = self.prefix.split("/")
        if parts[:len(head)] != head or parts[-1:] != ["cmd"]:
            return None
        middle = parts[len(head):-1]
        # ASCII digits, no leading zero: exactly one key per slot (an ACL on the key must hold)
        if len(middle) not in (2, 3) or middle[0] != "slot" or not all(
                _SLOT_DIGITS.fullmatch(digits) for digits in middle[1:]):
            return None
        return int(middle[1])

    @staticmethod
    def tenancy_user(slot: int, tenancy: int) -> str:
        """The user name of one tenancy of a slot on the locked bus (its token's id too)."""
        return f"slot-{slot}-{tenancy}"
