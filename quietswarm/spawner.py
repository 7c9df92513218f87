"""The robot spawner: a small process, in a session of its own, that starts robot processes.

Why a separate process: forking the world (numpy, Zenoh's threads, a big heap) costs ~80 ms a
child, so 300 robots would take half a minute to start; this process is small, so each fork is
quick. Why a session of its own: with the kernel's scheduler autogroups (on by default), CPU is
shared first between sessions, so hundreds of robots in their own session weigh as much as the
world, not hundreds of times as much, and the world's clock keeps its period under load.

Protocol, one line each way: it prints `pid N` for every robot it starts and `exit N CODE` when
one ends; it reads `spawn` (start one more) and, at end of input, waits for its children. The
robots' output goes to this process's stderr, each line starting with `[pid]`.
Imports stay minimal on purpose: this process must stay small.
"""

import ctypes
import os
import signal
import subprocess
import sys
import threading


def main(argv: list[str]) -> int:
    parent, count, robot_argv = int(argv[0]), int(argv[1]), argv[2:]
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    if os.getppid() != parent:
        return 4

    lock = threading.Lock()
    children: list[subprocess.Popen] = []

    def say(line: str) -> None:
        with lock:
            sys.stdout.write(line + "\n")
            sys.stdout.flush()

    def spawn() -> None:
        proc = subprocess.Popen([*robot_argv, "--parent-pid", str(os.getpid())],
                                stdin=subprocess.DEVNULL, stdout=sys.stderr, stderr=sys.stderr)
        children.append(proc)
        say(f"pid {proc.pid}")
        threading.Thread(target=lambda: say(f"exit {proc.pid} {proc.wait()}"), daemon=True).start()

    def forward(signum, _frame) -> None:     # the supervisor's escalation reaches the robots
        for proc in children:
            if proc.poll() is None:
                try:
                    proc.send_signal(signum)
                except ProcessLookupError:
                    pass

    signal.signal(signal.SIGTERM, forward)
    signal.signal(signal.SIGINT, forward)
    for _ in range(count):
        spawn()
    for line in sys.stdin:
        if line.strip() == "spawn":
            spawn()
    for proc in children:
        proc.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
