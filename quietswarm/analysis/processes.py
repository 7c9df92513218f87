"""A slot's process as the tools name it: its pid and its host, from the record's join and
leave events. A pid is unique on one host only: in containers or pods every robot may be pid 1,
and only the pair tells processes apart (the host is the pod's name on Kubernetes)."""

from __future__ import annotations

from swarm_contract.event_words import process_label
from swarm_contract.record import Record


def slot_processes(record: Record) -> dict[int, list[str]]:
    """Each slot's processes, in the order they joined (a slot vacated and taken again has more
    than one)."""
    out: dict[int, list[str]] = {}
    for join in sorted(record.joins, key=lambda j: float(j.get("t") or 0.0)):
        if isinstance(join.get("slot"), int):
            labels = out.setdefault(join["slot"], [])
            label = process_label(join)
            if label not in labels:
                labels.append(label)
    return out


def processes_line(record: Record) -> str:
    """One line: how many robot processes joined, on how many hosts, and the world's."""
    processes = {(j.get("host"), j.get("pid")) for j in record.joins}
    hosts = {host for host, _ in processes}
    world = process_label({"pid": record.header.get("world_pid"), "host": record.header.get("world_host")})
    return (f"robot processes: {len(processes)} ({len(record.joins)} joins) on {len(hosts)} "
            f"host{'s' if len(hosts) != 1 else ''}; the world {world}")
