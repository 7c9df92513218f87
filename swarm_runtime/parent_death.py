"""Die with the parent: what every child process of a run asks Linux for first.

The robots, the spawner and the world's stall watchers are started by a process that may be
killed outright (SIGKILL leaves it no time to end its children), and none of them may outlive it.
"""

from __future__ import annotations

import ctypes
import os

_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int, signum: int) -> bool:
    """Ask Linux to send us `signum` when our parent dies (PR_SET_PDEATHSIG: Linux and glibc
    only; elsewhere nothing is asked). False if the parent has died already, before the request
    could take effect: the caller should end at once."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signum)
    except (OSError, AttributeError):
        pass
    return os.getppid() == parent_pid
