"""Which processes read the same monotonic clock: those under one running kernel.

Linux gives every boot a random id. A robot sends its kernel's in its join request; when it
equals the world's, the robot's ``time.monotonic()`` readings in its commands are on the
world's own clock (processes, containers and network namespaces on one machine all share
CLOCK_MONOTONIC unless a time namespace is set up, which none of our deployments do), so a
command's latency splits into the scan's way out, the robot's own time and the way back. On
another machine the readings are of another clock and are not compared. Elsewhere than Linux
there is no id ("") and nothing is compared.
"""

from __future__ import annotations

_BOOT_ID = "/proc/sys/kernel/random/boot_id"


def boot_id() -> str:
    try:
        with open(_BOOT_ID, encoding="ascii") as f:
            return f.read().strip()
    except (OSError, UnicodeDecodeError):
        return ""


def same_clock(theirs: str, ours: str) -> bool:
    return bool(theirs) and theirs == ours
