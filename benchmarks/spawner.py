"""A spawner in a session of its own: its children share one Linux scheduler autogroup.

Started by ``benchmarks.common.ProcessGroup(new_session=True)`` (never by hand). With
``kernel.sched_autogroup_enabled`` (the default of most distributions), CFS first shares the
CPU between sessions' autogroups, then between threads inside one. Children of this process
are in a new session, so N of them together weigh as much as the benchmark's own session (the
router), instead of N times as much.

Protocol on stdin/stdout, one JSON line each: it first prints ``{"pgid": P}`` (the process
group of its children, held open by a waiting process); then for each line ``{"argv": [...], "env":
{...}, "cwd": "..."}`` it starts the command in that group and prints ``{"pid": N}``. On end of
input it kills the group, reaps every child and exits. It asks Linux to SIGKILL it when its
parent dies, and gives each child the same request about itself (children that support
``--parent-pid`` do it themselves).
"""

import ctypes
import json
import os
import signal
import subprocess
import sys


def main() -> int:
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)   # PR_SET_PDEATHSIG
    parent = int(sys.argv[1]) if len(sys.argv) > 1 else None
    if parent is not None and os.getppid() != parent:
        return 4
    holder = subprocess.Popen([sys.executable, "-S", "-c", "import ctypes, signal; ctypes.CDLL("
                               "'libc.so.6').prctl(1, signal.SIGKILL); signal.pause()"],
                              stdin=subprocess.DEVNULL,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, process_group=0)
    pgid = holder.pid
    children = [holder]
    out = sys.stdout
    out.write(json.dumps({"pgid": pgid}) + "\n")
    out.flush()
    try:
        for line in sys.stdin:
            req = json.loads(line)
            proc = subprocess.Popen(req["argv"], cwd=req.get("cwd"), env=req.get("env"),
                                    stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                    stderr=sys.stderr, process_group=pgid)
            children.append(proc)
            out.write(json.dumps({"pid": proc.pid}) + "\n")
            out.flush()
    finally:
        try:
            os.killpg(pgid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        for proc in children:
            proc.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
