"""Shared pieces of the benchmarks: timing, percentiles, tables, /proc readers, child processes.

Child processes (now in ``benchmarks.procs``): every benchmark starts its children through ``ProcessGroup``: one process
group of their own (a waiting holder process leads the group, so children that die early never
leave later ``setpgid`` calls without a group), all killed at once with ``killpg(SIGKILL)`` on the
way out, on error, on Ctrl-C and on SIGTERM (``exit_on_sigterm``). Children are started with
fork+exec (``subprocess.Popen``), so no Zenoh session is ever copied into a child.
"""

from __future__ import annotations

import math
import os
import statistics
import sys
import time
from pathlib import Path
from collections.abc import Callable, Iterable, Sequence

ROOT = Path(__file__).resolve().parents[1]
PYTHON = sys.executable
_CLK_TCK = os.sysconf("SC_CLK_TCK")
_PAGE = os.sysconf("SC_PAGE_SIZE")


# ---------------------------------------------------------------- statistics and timing

def percentiles(values: Iterable[float], qs: Sequence[float] = (50, 90, 99)) -> list[float]:
    """Percentiles (linear interpolation) of the finite values; nan for each if there are none."""
    xs = sorted(v for v in values if v is not None and math.isfinite(v))
    if not xs:
        return [math.nan] * len(qs)
    out = []
    for q in qs:
        pos = (len(xs) - 1) * q / 100.0
        lo = math.floor(pos)
        hi = min(lo + 1, len(xs) - 1)
        out.append(xs[lo] + (xs[hi] - xs[lo]) * (pos - lo))
    return out


def median(values: Iterable[float]) -> float:
    xs = [v for v in values if math.isfinite(v)]
    return statistics.median(xs) if xs else math.nan


def time_calls(fn: Callable[[], object], *, warmup: int = 2, min_reps: int = 5,
               max_reps: int = 100, budget_s: float = 1.0) -> list[float]:
    """Durations (seconds, time.perf_counter) of repeated calls of fn after `warmup` calls.

    Repeats at least min_reps and at most max_reps times, and stops early once budget_s of
    timed calls has been spent (never before min_reps)."""
    for _ in range(warmup):
        fn()
    times: list[float] = []
    spent = 0.0
    while len(times) < max_reps and (len(times) < min_reps or spent < budget_s):
        t = time.perf_counter()
        fn()
        dt = time.perf_counter() - t
        times.append(dt)
        spent += dt
    return times


# ---------------------------------------------------------------- tables

Column = tuple[str, str, str]   # (row key, header, format spec such as ".2f" or "d" or "")


def _cell(value, spec: str) -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and math.isnan(value):
        return "-"
    if spec and isinstance(value, (int, float)) and not isinstance(value, bool):
        try:
            return format(value, spec)
        except ValueError:
            return str(value)
    return str(value)


def format_table(rows: Sequence[dict], columns: Sequence[Column], markdown: bool = False) -> str:
    """A fixed-width text table (or a Markdown table) of the given columns of rows."""
    head = [h for _, h, _ in columns]
    body = [[_cell(r.get(k), spec) for k, _, spec in columns] for r in rows]
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "|".join(" ---: " for _ in head) + "|"]
        lines += ["| " + " | ".join(cells) + " |" for cells in body]
        return "\n".join(lines)
    widths = [max(len(h), *(len(c[i]) for c in body)) if body else len(h) for i, h in enumerate(head)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(head, widths)),
             "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.rjust(w) for c, w in zip(cells, widths)) for cells in body]
    return "\n".join(lines)


def print_table(title: str, rows: Sequence[dict], columns: Sequence[Column],
                markdown: bool = False, notes: Sequence[str] = ()) -> None:
    print(f"\n### {title}\n" if markdown else f"\n{title}")
    print(format_table(rows, columns, markdown))
    for note in notes:
        print(f"\n{note}" if markdown else f"  {note}")
    sys.stdout.flush()


def log(message: str) -> None:
    """Progress on stderr (tables go to stdout)."""
    print(f"[bench {time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


# ---------------------------------------------------------------- /proc readers

def smaps_rollup(pid: int) -> dict[str, int]:
    """/proc/PID/smaps_rollup as {field: kB}."""
    out: dict[str, int] = {}
    with open(f"/proc/{pid}/smaps_rollup") as f:
        for line in f:
            parts = line.split()
            if len(parts) >= 3 and parts[0].endswith(":") and parts[-1] == "kB":
                out[parts[0][:-1]] = int(parts[1])
    return out


def memory_mb(pid: int) -> dict[str, float]:
    """USS (Private_Clean + Private_Dirty), PSS and RSS of a process, MB (10^6 bytes)."""
    s = smaps_rollup(pid)
    kb = 1024 / 1e6
    return {"uss_mb": (s.get("Private_Clean", 0) + s.get("Private_Dirty", 0)) * kb,
            "pss_mb": s.get("Pss", 0) * kb, "rss_mb": s.get("Rss", 0) * kb}


def uss_mb(pids: Iterable[int]) -> list[float]:
    """USS of each process still there (one that ended between listing and reading is left out)."""
    out = []
    for pid in pids:
        try:
            out.append(memory_mb(pid)["uss_mb"])
        except OSError:
            pass
    return out


def _parent(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return int(f.read().rsplit(")", 1)[1].split()[1])
    except OSError:
        return -1


def robot_pids(prefix: str, run_pid: int) -> list[int]:
    """The robot processes of a `swarm run --prefix PREFIX`: not the run itself, nor the spawner
    that forked them (a child of the run: its memory is not a robot's)."""
    from quietswarm.processes.supervisor import processes_mentioning
    return [p for p in processes_mentioning(prefix) if p != run_pid and _parent(p) != run_pid]


def cpu_seconds(pid: int) -> float:
    """CPU time of a process so far, all its threads, seconds (nanosecond resolution).

    Sums the run time in /proc/PID/task/*/schedstat (the clock-tick counters of /proc/PID/stat
    are too coarse to sum over hundreds of processes); falls back to /proc/PID/stat. Threads
    that have already exited are not counted (Zenoh's threads live as long as the session)."""
    total, found = 0, False
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except OSError:
        tasks = []
    for tid in tasks:
        try:
            with open(f"/proc/{pid}/task/{tid}/schedstat") as f:
                total += int(f.read().split()[0])
                found = True
        except (OSError, ValueError, IndexError):
            pass
    if found:
        return total / 1e9
    with open(f"/proc/{pid}/stat") as f:
        stat = f.read()
    fields = stat[stat.rindex(")") + 2:].split()   # after "pid (comm) "
    return (int(fields[11]) + int(fields[12])) / _CLK_TCK   # utime, stime


def thread_count(pid: int) -> int:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("Threads:"):
                return int(line.split()[1])
    return 0


def machine_cpu_seconds() -> float:
    """Busy CPU seconds of this machine so far, all cores (/proc/stat: user, nice, system, irq,
    softirq; not idle, iowait, nor steal, the time a hypervisor gave to someone else)."""
    with open("/proc/stat") as f:
        fields = [int(x) for x in f.readline().split()[1:]]
    busy = sum(fields[:7]) - fields[3] - fields[4]    # user nice system idle iowait irq softirq
    return busy / _CLK_TCK


def load_note() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def wait_for_quiet(max_wait_s: float, busy_pct: float = 15.0, quiet_s: float = 5.0) -> float:
    """Wait (at most max_wait_s) until the machine's busy CPU has stayed below busy_pct (% of
    one core) for quiet_s seconds in a row, sampled every second. Returns the last busy figure."""
    deadline = time.monotonic() + max_wait_s
    said, quiet_since = False, None
    while True:
        b0, t0 = machine_cpu_seconds(), time.monotonic()
        time.sleep(1.0)
        now = time.monotonic()
        busy = 100 * (machine_cpu_seconds() - b0) / (now - t0)
        quiet_since = (quiet_since or t0) if busy < busy_pct else None
        if (quiet_since is not None and now - quiet_since >= quiet_s) or now >= deadline:
            if said:
                log(f"machine busy {busy:.0f} % of a core: going on")
            return busy
        if not said and quiet_since is None:
            log(f"machine busy {busy:.0f} % of a core: waiting up to {max_wait_s:.0f} s for "
                f"{quiet_s:.0f} s of quiet")
            said = True


def self_cpu_seconds() -> float:
    """CPU time of this process so far, all threads (Zenoh's included), seconds."""
    return time.process_time()


# ---------------------------------------------------------------- network

def zenoh_config(mode: str, *, listen: Sequence[str] = (), connect: Sequence[str] = ()):
    """The bare floor's config: Zenoh's defaults with multicast scouting off (a star), nothing
    else tuned (swarm_runtime.zenoh_session.STAR_DEFAULTS also turns shared memory off)."""
    import json

    import zenoh
    config = zenoh.Config()
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("mode", json.dumps(mode))
    if listen:
        config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return config


def wait_until(predicate: Callable[[], bool], timeout_s: float, poll_s: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout_s
    while True:
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(poll_s)


def sleep_until(t_monotonic: float) -> None:
    """Sleep until an absolute time.monotonic() deadline (no-op if it has passed)."""
    while True:
        left = t_monotonic - time.monotonic()
        if left <= 0:
            return
        time.sleep(left)
