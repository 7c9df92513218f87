"""The bare floor's clients forked as our robots are (quietswarm/processes/spawner.py): this
process imports what a bare client needs (zenoh, msgpack, the client itself), opens no Zenoh
session and starts no thread, then forks one child per request; each child runs
`benchmarks.bare_client.main`. A client then costs a fork, not an interpreter (17 MB and ~90 ms
of CPU each), so the floor runs at 1,000 and 2,000 clients beside our robots.

    python -m benchmarks.bare_fork PARENT_PID

Protocol, one line each way: it reads a client's arguments (a JSON list) and prints
``{"pid": N}``; at end of input it exits, and its children die with it (PR_SET_PDEATHSIG: each
child asks for SIGKILL when its parent, this process, dies). Children are reaped by the kernel
(SIGCHLD ignored); a benchmark tells a dead one by /proc (benchmarks.procs._Grandchild).
"""

import gc
import json
import os
import signal
import sys

import msgpack  # noqa: F401  (imported once here, shared by every child)
import zenoh  # noqa: F401

import swarm_runtime.zenoh_threads  # noqa: F401
from benchmarks import bare_client
from swarm_runtime.parent_death import die_with_parent


def _child(argv: list[str]) -> None:
    code = 1
    try:
        t_start = bare_client.time.monotonic()
        signal.signal(signal.SIGCHLD, signal.SIG_DFL)
        devnull = os.open(os.devnull, os.O_RDONLY)
        os.dup2(devnull, 0)         # the protocol's pipes are the forker's, not the client's
        os.close(devnull)
        os.dup2(2, 1)
        code = bare_client.main([*argv, "--parent-pid", str(os.getppid())], t_start)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:
        import traceback
        traceback.print_exc()
    finally:
        os._exit(code)


def main() -> int:
    if not die_with_parent(int(sys.argv[1]), signal.SIGKILL):
        return 4
    signal.signal(signal.SIGCHLD, signal.SIG_IGN)
    gc.freeze()         # the children's collections leave the shared pages alone
    for line in sys.stdin:
        argv = json.loads(line)
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:
            _child(argv)
        sys.stdout.write(json.dumps({"pid": pid}) + "\n")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
