"""A free TCP port for a world to listen on, chosen where no outgoing connection can take it.

`bind(("127.0.0.1", 0))` hands out a port from the kernel's ephemeral range, and the port is
free again the moment the probe socket closes. Until Zenoh binds it, any outgoing connection
on the machine may be given it as its own source port; a robot already connecting to it may
even be given it, and connect to itself. Below the ephemeral range the kernel hands out no
port on its own, so only a process that binds that very port could take it.
"""

from __future__ import annotations

import random
import socket

EPHEMERAL_RANGE_FILE = "/proc/sys/net/ipv4/ip_local_port_range"
LOWEST = 10000          # above the ports services are usually given
TRIES = 50


def ephemeral_range(path: str = EPHEMERAL_RANGE_FILE) -> tuple[int, int]:
    """The kernel's range for outgoing connections' ports (Linux's default where unreadable)."""
    try:
        with open(path) as f:
            low, high = (int(x) for x in f.read().split()[:2])
        return low, high
    except (OSError, ValueError):
        return 32768, 60999


def candidate_ports(rng: random.Random, low: int, high: int) -> list[int]:
    """`TRIES` ports to try: below the ephemeral range [low, high] where there is room, else
    above it; none at all where neither side has a thousand ports (bind(0) then)."""
    for start, end in ((LOWEST, low - 1), (high + 1, 65535)):
        if end - start >= 1000:
            return [rng.randint(start, end) for _ in range(TRIES)]
    return []


def _bindable(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def free_tcp_port(rng: random.Random | None = None) -> int:
    """A port on loopback that nothing is bound to now, outside the ephemeral range."""
    rng = rng or random.Random()      # not the scenario's: the port is in no record
    for port in candidate_ports(rng, *ephemeral_range()):
        if _bindable(port):
            return port
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
