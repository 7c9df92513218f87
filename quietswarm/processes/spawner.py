"""The robot spawner: a small process, in a session of its own, that forks robot processes.

It imports the robot's code (Zenoh, msgpack, the steering; no numpy) once and opens no Zenoh
session, then forks one child per robot; each child opens its own session and runs
`robot_agent.cli` exactly as `python -m robot_agent` would. A robot started this way costs
a fork (a few ms of CPU) instead of an interpreter start and its imports (~90 ms of CPU), which
is what lets hundreds of robots join within seconds on two cores. The rule that matters for
Zenoh holds: no session, and no thread, exists in this process when it forks.

Why a process of its own, not the world: forking the world (numpy, Zenoh's threads, a big heap)
is slow and would fork a live session. Why a session of its own: with the kernel's scheduler
autogroups (on by default), CPU is shared first between sessions, so hundreds of robots in
their own session weigh as much as the world, not hundreds of times as much.

Protocol, one line each way: it prints `pid N` for every robot it starts and `exit N CODE` when
one ends (CODE as subprocess reports it: negative for a signal); it reads `spawn` (start one
more) and, at end of input, waits for its children. The robots' output goes to this process's
stderr, each line starting with `[pid]`. One thread only: forking from a threaded process
could hand a child a lock that some other thread held.

    python -m quietswarm.processes.spawner PARENT_PID COUNT [--remove-at-end DIR] ROBOT_ARG...

`--remove-at-end DIR`: a folder of the run's (the locked bus's material made for the run) that
the spawner removes once its robots are gone: it outlives a world killed outright.
"""

import contextlib
import gc
import io
import os
import selectors
import shutil
import signal
import sys
import traceback

# Imported here, once, for every child: main itself imports the agent only when it runs.
import robot_agent.robot_process  # noqa: F401
from robot_agent.cli import parse_args, run_from_args
from swarm_runtime.parent_death import die_with_parent
from swarm_runtime.process_title import set_title, spawner_title


def _parsed_once(robot_args: list[str]):
    """The robots' command line, parsed here once for every child: a process's first argparse
    costs 7-9 ms of CPU (2 ms in a child of a warmed parent), as much again as the rest of a
    robot's join, and 1,000 robots join at once. Every child gets the same arguments, and its
    --parent-pid is this process. A line that does not parse is left to each child, which then
    fails as `python -m robot_agent` would."""
    try:
        with contextlib.redirect_stderr(io.StringIO()):     # each child will say it, as before
            return parse_args([*robot_args, "--parent-pid", str(os.getpid())])
    except SystemExit:
        return None


def _run_child(robot_args: list[str], closing: list[int], parsed=None) -> None:
    """In the forked child: become a plain robot process, run it, never return."""
    code = 1
    try:
        for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGCHLD):
            signal.signal(sig, signal.SIG_DFL)
        signal.set_wakeup_fd(-1)
        for fd in closing:
            os.close(fd)
        devnull = os.open(os.devnull, os.O_RDONLY)
        os.dup2(devnull, 0)
        os.close(devnull)
        os.dup2(2, 1)          # robots print to our stderr, as the supervisor expects
        if parsed is None:
            parsed = parse_args([*robot_args, "--parent-pid", str(os.getppid())])
        code = run_from_args(parsed)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:      # a robot's crash must not run the spawner's code after fork
        traceback.print_exc()
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)


def main(argv: list[str]) -> int:
    parent, count, robot_args = int(argv[0]), int(argv[1]), argv[2:]
    remove_at_end = None
    if robot_args[:1] == ["--remove-at-end"]:
        remove_at_end, robot_args = robot_args[1], robot_args[2:]
    if not die_with_parent(parent, signal.SIGTERM):
        return 4
    if "--secure" in robot_args:
        # A locked robot checks its CA's dates with `cryptography` (90 ms to import): once here,
        # shared by every child, instead of once per robot.
        import cryptography.x509  # noqa: F401

    parsed = _parsed_once(robot_args)
    set_title(spawner_title(parsed.prefix if parsed is not None else None))  # children keep it until robots
    # The imported code is shared with every child until written. A collection in a child
    # writes to each object it walks, so the pages of everything imported would be copied into
    # every robot; frozen here, the children's collections leave them alone.
    gc.freeze()
    children: set[int] = set()
    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_r, False)
    os.set_blocking(wake_w, False)
    signal.set_wakeup_fd(wake_w)       # SIGCHLD wakes the select below
    signal.signal(signal.SIGCHLD, lambda *_: None)

    def say(line: str) -> None:
        # The supervisor may be gone (killed, say by --kill-world): its end of the pipe is then
        # closed, and the children must still be reaped and ended, not left to a crash here.
        try:
            sys.stdout.write(line + "\n")
            sys.stdout.flush()
        except (BrokenPipeError, ValueError):
            sys.stdout = open(os.devnull, "w")

    def spawn() -> None:
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:
            _run_child(robot_args, [wake_r, wake_w], parsed)
        children.add(pid)
        say(f"pid {pid}")

    def reap() -> None:
        while children:
            try:
                pid, status = os.waitpid(-1, os.WNOHANG)
            except ChildProcessError:
                return
            if pid == 0:
                return
            children.discard(pid)
            say(f"exit {pid} {os.waitstatus_to_exitcode(status)}")

    def forward(signum, _frame) -> None:     # the supervisor's escalation reaches the robots
        for pid in list(children):
            try:
                os.kill(pid, signum)
                # A robot stopped by a pause fault would hold the signal until continued, and
                # if the supervisor is what died, nobody else will ever continue it.
                os.kill(pid, signal.SIGCONT)
            except ProcessLookupError:
                pass

    signal.signal(signal.SIGTERM, forward)
    signal.signal(signal.SIGINT, forward)
    for _ in range(count):
        spawn()
    selector = selectors.DefaultSelector()
    selector.register(wake_r, selectors.EVENT_READ)
    stdin_open, pending = True, b""
    try:
        selector.register(0, selectors.EVENT_READ)
    except PermissionError:     # stdin is a file or /dev/null: no spawn requests can come
        stdin_open = False
    while stdin_open or children:
        for key, _ in selector.select(timeout=1.0):
            if key.fd == wake_r:
                try:
                    while os.read(wake_r, 512):
                        pass
                except BlockingIOError:
                    pass
            else:
                chunk = os.read(0, 4096)
                if not chunk:
                    selector.unregister(0)
                    stdin_open = False
                *lines, pending = (pending + chunk).split(b"\n")
                for line in lines:
                    if line.strip() == b"spawn":
                        spawn()
        reap()
    if remove_at_end is not None:
        shutil.rmtree(remove_at_end, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
