"""A process's title in ps, top and pgrep: what a process of the run is, not `python -m ...`.

    quietswarm world NAME run PREFIX          the world server (NAME: its scenario's; PREFIX: the run's key prefix)
    quietswarm spawner run PREFIX             the process that forks the robots of `swarm run`
    quietswarm robot run PREFIX               a robot before it has a slot
    quietswarm robot slot 12 t1 run PREFIX    a robot in slot 12 (t1: its tenancy, on the locked bus only)

`pgrep -f 'quietswarm robot slot 12 '` finds slot 12, `pgrep -f 'run PREFIX$'` every process of
a run (and processes_mentioning(PREFIX), which reads command lines, still finds them). The
title rewrites the command line that ps shows (setproctitle, from PyPI) and the 15-character
name that top and plain pgrep show (PR_SET_NAME); without setproctitle only that name is set.
"""

from __future__ import annotations

import ctypes

_PR_SET_NAME = 15
_COMM_MAX = 15       # the kernel's TASK_COMM_LEN, less the terminating NUL


def world_title(name: str, prefix: str) -> str:
    return f"quietswarm world {name} run {prefix}"


def spawner_title(prefix: str | None) -> str:
    return "quietswarm spawner" + ("" if prefix is None else f" run {prefix}")


def robot_title(prefix: str, slot: int | None = None, tenancy: int | None = None) -> str:
    seat = "" if slot is None else f"slot {slot} " + ("" if tenancy is None else f"t{tenancy} ")
    return f"quietswarm robot {seat}run {prefix}"


def short_name(title: str) -> str:
    """The kernel's name for the process, from its title: `qs robot 12`, `qs world`, `qs spawner`."""
    words = title.split()[1:]           # without "quietswarm"
    if words[:2] == ["robot", "slot"] and len(words) > 2:
        return f"qs robot {words[2]}"[:_COMM_MAX]
    return f"qs {words[0]}"[:_COMM_MAX] if words else "quietswarm"


def set_title(title: str) -> None:
    """This process's title from now on (every thread keeps its own name: only the main one's
    is set)."""
    try:
        import setproctitle
    except ImportError:         # an install without it: the kernel's name alone
        pass
    else:
        setproctitle.setproctitle(title)
    try:
        ctypes.CDLL(None).prctl(_PR_SET_NAME, short_name(title).encode(), 0, 0, 0)
    except (OSError, AttributeError):   # not Linux
        pass
