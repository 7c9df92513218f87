"""How much the machine itself stalls: the floor under every real-time figure of the report.

    python -m benchmarks.noise [--seconds 10] [--sleep-ms 5] [--markdown]

One thread sleeps ``--sleep-ms`` again and again and measures by how much each sleep overshoots
(time.perf_counter), first with the machine otherwise idle, then with both cores kept busy by
two low-priority (nice 19) spinning processes, so that a vCPU never halts. On bare metal a
5 ms sleep overshoots by tens of microseconds; on a virtual machine whose host deschedules
its vCPUs, some overshoot by tens of milliseconds. Such a stall of the world or of a robot
costs that period's commands whatever our code does: a target of 99.9 % of commands applied
in their period cannot be met on a machine that stalls for 50 ms every few seconds.

Also reported: the steal time the kernel saw (/proc/stat) during each phase.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

from benchmarks.common import PYTHON, percentiles, print_table

SPINNER = "import os; os.nice(19)\nwhile True: pass"


def _steal_ticks() -> int:
    with open("/proc/stat") as f:
        return int(f.readline().split()[8])


def overshoots(seconds: float, sleep_s: float) -> list[float]:
    """Seconds by which each ``time.sleep(sleep_s)`` overran, for ``seconds`` of wall time."""
    out = []
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        t = time.perf_counter()
        time.sleep(sleep_s)
        out.append(time.perf_counter() - t - sleep_s)
    return out


def measure(label: str, seconds: float, sleep_s: float) -> dict:
    steal0 = _steal_ticks()
    late = overshoots(seconds, sleep_s)
    steal_s = (_steal_ticks() - steal0) / 100.0     # USER_HZ is 100 on Linux
    p50, p99, p999 = percentiles(late, (50, 99, 99.9))
    return {"phase": label, "sleeps": len(late), "p50": 1e3 * p50, "p99": 1e3 * p99,
            "p999": 1e3 * p999, "max": 1e3 * max(late),
            "over10": sum(x > 0.010 for x in late) / seconds,
            "over20": sum(x > 0.020 for x in late) / seconds,
            "steal": 100 * steal_s / seconds}


def rows(seconds: float, sleep_s: float) -> list[dict]:
    out = [measure("idle", seconds, sleep_s)]
    spinners = [subprocess.Popen([PYTHON, "-c", SPINNER]) for _ in range(2)]
    try:
        time.sleep(0.5)
        out.append(measure("cores busy (2 x nice 19)", seconds, sleep_s))
    finally:
        for proc in spinners:
            proc.kill()
            proc.wait()
    return out


COLUMNS = [("phase", "phase", ""), ("sleeps", "sleeps", "d"), ("p50", "over p50 ms", ".2f"),
           ("p99", "p99", ".2f"), ("p999", "p99.9", ".1f"), ("max", "max", ".1f"),
           ("over10", "> 10 ms per s", ".2f"), ("over20", "> 20 ms per s", ".2f"),
           ("steal", "steal % of a core", ".1f")]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.noise", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seconds", type=float, default=10.0, help="per phase")
    p.add_argument("--sleep-ms", type=float, default=5.0)
    p.add_argument("--markdown", action="store_true")
    a = p.parse_args(argv)
    print_table(f"Machine noise: overshoot of a {a.sleep_ms:g} ms sleep, {a.seconds:g} s per phase",
                rows(a.seconds, a.sleep_ms / 1000), COLUMNS, a.markdown,
                notes=["over = how much later than asked the sleeping thread ran again; "
                       "> 10 / 20 ms per s: how often a thread stalled that long."])
    return 0


if __name__ == "__main__":
    sys.exit(main())
