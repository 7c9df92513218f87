"""`swarm robot --fleet`: a robot that stays up between runs and joins the next world.

A replica of a long-lived fleet (a Kubernetes Deployment, say) must not end when a run does:
a container that keeps exiting is restarted, then held back (CrashLoopBackOff). So each life of
the robot (robot_process.run_robot: join, answer, end) is followed by another, whatever its
outcome: the run is over, no world answered, every slot was held, the world refused us. Between
lives it waits, longer the longer nothing has come of it (up to IDLE_MAX_S), and says why when
that changes: an idle robot costs a TCP connect a second or so and a few log lines a join
timeout. It ends only on SIGINT or SIGTERM, with status 0.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable

from robot_agent.robot_process import EXIT_NO_SLOT, EXIT_NO_WORLD, EXIT_OK, EXIT_REFUSED, RobotOptions, run_robot

# The wait before the next life: short after a run (the next world may already be starting),
# growing while nothing answers; a refused credential is tried again rarely (a rotated Secret
# reaches a mounted file within a minute or so).
IDLE_FIRST_S, IDLE_MAX_S, REFUSED_WAIT_S = 0.5, 5.0, 30.0
WHY = {EXIT_OK: "the run is over", EXIT_NO_SLOT: "every slot is held",
       EXIT_NO_WORLD: "no world answered", EXIT_REFUSED: "the world refused this robot's session"}


def next_wait(status: int, idle_s: float) -> float:
    """Seconds to wait before the next life, given the last one's status and the wait before it."""
    if status == EXIT_REFUSED:
        return REFUSED_WAIT_S
    if status == EXIT_OK:
        return IDLE_FIRST_S
    return min(IDLE_MAX_S, max(IDLE_FIRST_S, 2 * idle_s))


def run_fleet(options: RobotOptions, life: Callable[[RobotOptions], int] = run_robot) -> int:
    """Lives of a robot, one after another, until SIGINT or SIGTERM: then status 0."""
    stop = threading.Event()

    def interrupt(*_args) -> None:
        stop.set()
        raise KeyboardInterrupt

    def log(message: str) -> None:
        sys.stderr.write(f"robot fleet (pid {os.getpid()}): {message}\n")
        sys.stderr.flush()

    wait_s, said = 0.0, None
    while True:
        # run_robot turns SIGTERM into KeyboardInterrupt and, inside a run, ends with status 0
        # on it: `stop` tells that end from the run's own.
        signal.signal(signal.SIGINT, interrupt)
        try:
            status = life(options)
            signal.signal(signal.SIGTERM, interrupt)
            if stop.is_set():
                break
            wait_s = next_wait(status, wait_s)
            why = WHY.get(status, f"status {status}")
            if why != said or status == EXIT_OK:
                log(f"{why}; waiting for the next world")
                said = why
            if stop.wait(wait_s):
                break
        except KeyboardInterrupt:
            break
    log("stopped")
    return EXIT_OK
