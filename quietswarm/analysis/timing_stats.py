"""Where a period's time goes, read from a record's ``timing`` entries (`swarm timing RECORD`).

The world writes one ``timing`` entry after every step k >= 1 (docs/record-format.md). From
them this module gives:

* ``timing_stats(record)`` -- the numbers, as a plain dict (seconds; for benchmarks and docs):
  percentiles of each world-tick phase (apply, move, sense, publish scans,
  public state, record), of the world's busy
  time per period (their sum), of the wait, of how late each deadline was met, of the
  scan-to-command latency (all slots pooled) and of the robots' own compute time; and counts:
  periods, overruns, deadline misses (and how many periods had any, the worst ones), the share
  of commands applied in their own period and the busy share of the period.
* ``format_timing(stats)`` -- that as a table in milliseconds. The figures of the same
  series are ``quietswarm.analysis.timing_plots``.

Definitions:

* A **deadline miss** is a slot-period, for a slot held by a process, whose command did not
  arrive within its own period: no command was applied in it (the body stood still; the step
  entry's ``applied`` is false), or it was applied but took its period or longer from the
  scan's publication to its arrival at the world (Δt, plus the scan's period's ``slip_s`` and
  the time its close was held for the host, ``held_s``). A
  slot is held from its ``join`` until its ``leave`` (by their ``t`` against the step's ``t``);
  a record with neither holds every slot throughout.
* An **overrun** is a period whose deadline had passed before the world was ready
  (``late_s > 0``, real time only; a lockstep run has none). ``woke_s`` is how long after the
  deadline the tick really began: an overrun, or the machine waking the world late.
* For a robot on the world's own clock (the same kernel: swarm_contract/clock_domain.py) a command's
  latency splits into the **scan out** (publication to the robot's callback, ``out_s``), the
  **robot compute** (callback to its put, ``compute_s``) and the **command back** (its put to
  the world's callback, ``back_s``). Free running, a robot also holds the newest scan until its
  own tick: that wait is the rest of the latency. A refused answer
  says the same against the close of its period: when the scan was heard and the answer sent.
* A **stretched period** is one whose deadline the answer window moved (``slip_s > 0``): the
  world was late itself, and gave the robots their window anyway. The **real-time factor** is
  scheduled time over scheduled time plus all the stretch and holds (1.0: real time was kept).
* **Host stalls** are the time some CPU was held by the host (``stall_s``,
  world_server/stallwatch.py); a period **held for the host** was kept open past its deadline
  for answers the host had delayed (``held_s``, world_server/host_stalls.py).
* The **applied share** is applied / (applied + missing): from the summary's
  ``commands_applied`` and ``commands_missing`` when the record has a summary, otherwise counted
  from the step entries the same way.
* The **busy share** is the world's busy time in a period over Δt.

Percentiles are numpy's default (linear interpolation between order statistics). Reads only
the record. Figures use matplotlib's object API on the Agg canvas, imported lazily, like
``quietswarm.analysis.plots``.
"""

from __future__ import annotations

import math

import numpy as np

from quietswarm.analysis.processes import slot_processes
from swarm_contract.record import Record
from world_server.clock import real_time_factor
from swarm_contract.errors import BadInput

PERCENTILES = (50, 90, 99)
STAT_KEYS = ("p50", "p90", "p99", "max", "mean")
PHASES = ("apply", "move", "sense", "publish", "state", "record")

# The table's rows: stats["distributions"] key -> label.
ROWS = (("apply", "world: apply commands"),
        ("move", "world: move"),
        ("sense", "world: sense"),
        ("publish", "world: publish scans"),
        ("state", "world: public state"),
        ("record", "world: write record"),
        ("busy", "world: busy (sum of above)"),
        ("tick_cpu", "  on its CPU: apply to sense"),
        ("publish_cpu", "  on its CPU: publish"),
        ("wait", "world: wait (idle)"),
        ("late", "late at deadline"),
        ("woke", "woke after deadline"),
        ("latency", "scan -> command latency"),
        ("out", "  of which: scan out"),
        ("compute", "  robot compute"),
        ("back", "  command back"),
        ("refused_late", "refused: late by"),
        ("refused_compute", "refused: robot compute"),
        ("refused_heard", "refused: scan heard at"),
        ("refused_sent", "refused: answer sent at"))


class NoTimingError(BadInput):
    """The record holds no ``timing`` entry (written by an older world, or cut before step 1)."""


def _distribution(values) -> dict:
    """n, p50, p90, p99, max, mean of the finite values (seconds); None for each when empty."""
    a = np.asarray(values, dtype=float).ravel()
    a = a[np.isfinite(a)]
    if not len(a):
        return {"n": 0, **{k: None for k in STAT_KEYS}}
    p = np.percentile(a, PERCENTILES)
    return {"n": int(len(a)), "p50": float(p[0]), "p90": float(p[1]), "p99": float(p[2]),
            "max": float(a.max()), "mean": float(a.mean())}


def _per_slot(values, n: int) -> np.ndarray:
    """A per-slot list with None where there is nothing, as n floats with NaN for None."""
    out = np.full(n, np.nan)
    for i, v in enumerate(list(values or [])[:n]):
        if v is not None:
            out[i] = float(v)
    return out


def _held(record: Record, step_t: np.ndarray) -> np.ndarray:
    """(T, n) bool: whether each slot had a process when each timed step was recorded."""
    n = record.n_robots
    events = [(float(e["t"]), int(e["slot"]), True) for e in record.joins
              if e.get("t") is not None and e.get("slot") is not None]
    events += [(float(e["t"]), int(e["slot"]), False) for e in record.events.get("leave", [])
               if e.get("t") is not None and e.get("slot") is not None]
    if not events:
        return np.ones((len(step_t), n), dtype=bool)
    events.sort(key=lambda e: e[0])
    held = np.zeros((len(step_t), n), dtype=bool)
    state = np.zeros(n, dtype=bool)
    order = np.argsort(step_t, kind="stable")
    j = 0
    for row in order:
        while j < len(events) and not events[j][0] > step_t[row]:
            _, slot, joined = events[j]
            if 0 <= slot < n:
                state[slot] = joined
            j += 1
        held[row] = state
    return held


def _refused(timing: list[dict]) -> dict:
    """The answers refused as stale, pooled: how long after their period closed each came, the
    robot's own compute time on it (large: the robot was late; small: the way was), and, for
    robots on the world's clock, when the robot heard the scan and sent its answer, both
    against the close (sent before it, < 0: the way back lost the answer)."""
    def number(x):
        return float(x) if type(x) in (int, float) else math.nan
    rows = [[number(x) for x in r[2:6]] + [math.nan] * (6 - len(r))
            for e in timing for r in _rows(e.get("refused"))
            if isinstance(r, (list, tuple)) and len(r) in (4, 6)
            and all(type(x) in (int, float) for x in r[2:4])]
    table = np.array(rows, dtype=float).reshape(-1, 4)
    return {"refused_late": table[:, 0], "refused_compute": table[:, 1],
            "refused_heard": table[:, 2], "refused_sent": table[:, 3]}


def _rows(value) -> list:
    """A record's list of rows, or nothing if it holds anything else (never trusted)."""
    return value if isinstance(value, list) else []


def timing_series(record: Record) -> dict:
    """Per timed step (one row per ``timing`` entry, in step order), seconds:
    ``step`` (T,), each phase, ``busy``, ``wait``, ``late``, ``woke``, ``slip``, ``hold``,
    ``stall`` (T,);
    ``latency``, ``compute``, ``out``, ``back`` (T, n, NaN where no command or no shared clock);
    ``applied``, ``held``, ``late_command``, ``miss`` (T, n bool); the refused answers pooled,
    ``refused_late``, ``refused_compute``, ``refused_heard``, ``refused_sent``."""
    timing = sorted(record.events.get("timing", []), key=lambda e: int(e["step"]))
    if not timing:
        raise NoTimingError("the record has no timing entries (written by a world that did not "
                            "time its periods, or cut short before step 1)")
    n = record.n_robots
    dt = float(record.header["dt"])
    steps_by_number = {int(s["step"]): s for s in record.steps}
    number = np.array([int(e["step"]) for e in timing], dtype=int)
    phase = {p: np.array([float(e.get(f"{p}_s") or 0.0) for e in timing]) for p in PHASES}
    latency = np.array([_per_slot(e.get("latency_s"), n) for e in timing]).reshape(-1, n)
    compute = np.array([_per_slot(e.get("compute_s"), n) for e in timing]).reshape(-1, n)
    # On the world's clock only (swarm_contract/clock_domain.py): where a command's latency went.
    out = np.array([_per_slot(e.get("out_s"), n) for e in timing]).reshape(-1, n)
    back = np.array([_per_slot(e.get("back_s"), n) for e in timing]).reshape(-1, n)
    applied = np.zeros((len(timing), n), dtype=bool)
    step_t = np.full(len(timing), np.inf)
    for row, k in enumerate(number):
        step = steps_by_number.get(int(k))
        if step is not None:
            flags = list(step.get("applied") or [])[:n]
            applied[row, :len(flags)] = np.array(flags, dtype=bool)
            step_t[row] = float(step.get("t", np.inf))
        else:                       # a timing entry without its step: trust the latencies
            applied[row] = np.isfinite(latency[row])
    held = _held(record, step_t) | applied          # a slot that answered was held
    slip, hold, stall = (np.array([float(e.get(key) or 0.0) for e in timing])
                         for key in ("slip_s", "held_s", "stall_s"))
    # the loop thread's own CPU (records before these fields: NaN, so no distribution)
    tick_cpu, publish_cpu = (np.array([float(e[key]) if type(e.get(key)) in (int, float) else np.nan
                                       for e in timing]) for key in ("tick_cpu_s", "publish_cpu_s"))
    # Step k's commands answer scan k - 1, whose period the answer window may have stretched
    # and whose close (step k) may have been held for the host.
    slip_of = dict(zip(number.tolist(), slip.tolist()))
    own_period = dt + hold + np.array([slip_of.get(k - 1, 0.0) for k in number.tolist()])
    late_command = applied & (latency >= own_period[:, None])      # NaN >= x is False
    miss = held & (~applied | late_command)
    return {"step": number, **phase, "busy": sum(phase[p] for p in PHASES),
            "wait": np.array([float(e.get("wait_s") or 0.0) for e in timing]),
            "late": np.array([float(e.get("late_s") or 0.0) for e in timing]),
            "woke": np.array([float(e.get("woke_s") or 0.0) for e in timing]),
            "slip": slip, "hold": hold, "stall": stall,
            "tick_cpu": tick_cpu, "publish_cpu": publish_cpu,
            **_refused(timing),
            "latency": latency, "compute": compute, "applied": applied, "held": held,
            "out": out, "back": back,
            "late_command": late_command, "miss": miss}


def timing_stats(record: Record) -> dict:
    """The numbers of `swarm timing` (times in seconds, shares in 0..1); see the module doc.

    Raises NoTimingError if the record has no timing entries."""
    s = timing_series(record)
    h = record.header
    dt = float(h["dt"])
    dists = {key: _distribution(s[key]) for key in (*PHASES, "busy", "tick_cpu", "publish_cpu",
                                                    "wait", "late", "woke",
                                                    "latency", "compute", "out", "back",
                                                    "refused_late", "refused_compute",
                                                    "refused_heard", "refused_sent")}
    timed_held = s["held"]
    no_command = int((timed_held & ~s["applied"]).sum())
    late_commands = int((timed_held & s["late_command"]).sum())
    summary = record.summary or {}
    if "commands_applied" in summary and "commands_missing" in summary:
        applied, missing, source = (int(summary["commands_applied"]),
                                    int(summary["commands_missing"]), "summary")
    else:
        steps = [st for st in record.steps if int(st["step"]) >= 1]
        applied = missing = 0
        if steps:
            flags = np.array([list(st.get("applied") or [False] * record.n_robots)
                              for st in steps], dtype=bool).reshape(len(steps), -1)
            t = np.array([float(st.get("t", np.inf)) for st in steps])
            held = _held(record, t) | flags
            applied, missing = int(flags.sum()), int((held & ~flags).sum())
        source = "steps"
    total = applied + missing
    busy_share = s["busy"] / dt
    return {"mode": h.get("mode"), "dt_s": dt, "n_robots": record.n_robots,
            "truncated": bool(record.truncated),
            "periods": int(len(s["step"])),
            "first_step": int(s["step"][0]), "last_step": int(s["step"][-1]),
            "distributions": dists,
            "overruns": int((s["late"] > 0).sum()),
            "overruns_summary": (int(summary["overruns"]) if "overruns" in summary else None),
            "stretch": _stretch(s["slip"], s["hold"], dt, h.get("timing", {}).get("answer_window")),
            "host": {**{k: h.get("timing", {}).get(k) for k in ("host_stalls", "stall_watch")},
                     "stalled_s": float(s["stall"].sum()), "periods": int((s["stall"] > 0).sum()),
                     "max_s": float(s["stall"].max()), "held_s": float(s["hold"].sum()),
                     "held_periods": int((s["hold"] > 0).sum())},
            "refused_on_our_clock": int(np.isfinite(s["refused_sent"]).sum()),
            "refused_sent_in_time": int((s["refused_sent"] < 0).sum()),
            "slot_periods": int(timed_held.sum()),
            "deadline_misses": no_command + late_commands,
            "miss_periods": _miss_periods(s),
            "worst_slots": _worst_slots(s, slot_processes(record)),
            "misses_no_command": no_command,
            "misses_late": late_commands,
            "commands_applied": applied, "commands_missing": missing,
            "commands_stale": (int(summary["commands_stale"]) if "commands_stale" in summary
                               else None),
            "applied_share": applied / total if total else None,
            "applied_share_source": source,
            "cpu": _cpu(summary.get("cpu") or {}),
            "busy_share": {"mean": float(busy_share.mean()),
                           "p99": float(np.percentile(busy_share, 99)),
                           "max": float(busy_share.max())}}


def _stretch(slip: np.ndarray, hold: np.ndarray, dt: float, answer_window: float | None) -> dict:
    """The periods the answer window stretched (world_server/clock.py): how many, by how much in
    all, and the real-time factor left (scheduled time over scheduled plus stretch and holds)."""
    total = float(slip.sum())
    return {"answer_window": answer_window, "periods": int(np.count_nonzero(slip > 0)),
            "total_s": total, "max_s": float(slip.max()) if len(slip) else 0.0,
            "real_time_factor": real_time_factor(len(slip) * dt, total + float(hold.sum()))}


def _miss_periods(series: dict, worst: int = 3) -> dict:
    """How the deadline misses fall over the periods: in how many periods any slot missed,
    and the worst periods as (step, misses, slots held). A stalled machine shows a few periods where many
    slots miss at once; a steadily overloaded one, misses spread over most periods."""
    per_period = series["miss"].sum(axis=1)
    held = series["held"].sum(axis=1)
    order = np.argsort(-per_period, kind="stable")[:worst]
    return {"periods": int(np.count_nonzero(per_period)),
            "worst": [(int(series["step"][i]), int(per_period[i]), int(held[i]))
                      for i in order if per_period[i] > 0]}


def _worst_slots(series: dict, processes: dict[int, list[str]], worst: int = 3) -> list[tuple]:
    """The slots that missed most, as (slot, misses, periods held, its processes: pid on host)."""
    misses, held = series["miss"].sum(axis=0), series["held"].sum(axis=0)
    order = np.argsort(-misses, kind="stable")[:worst]
    return [(int(i), int(misses[i]), int(held[i]), processes.get(int(i), [])) for i in order if misses[i] > 0]


def _ms(value: float | None) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    ms = value * 1e3
    return f"{ms:.3f}" if abs(ms) < 10 else f"{ms:.2f}" if abs(ms) < 100 else f"{ms:.1f}"


def _pct(part: float | None) -> str:
    return "-" if part is None else f"{100 * part:.2f} %"


def _cpu(cpu: dict) -> dict | None:
    """The robots' CPU per answer and the machine's cores the run took (the summary's `cpu`),
    or None for an older record or one whose robots are not all on the world's machine."""
    if not cpu.get("robots") or not cpu.get("answers") or not cpu.get("wall_s"):
        return None
    wall, robots_s, world_s = float(cpu["wall_s"]), float(cpu["robots_cpu_s"]), float(cpu["world_cpu_s"])
    # the answers of the robots measured, if some of the held were not (another machine)
    answers = cpu["answers"] * cpu["robots"] / max(cpu["robots"], cpu.get("held") or cpu["robots"])
    return {"per_answer_s": robots_s / answers, "robots": int(cpu["robots"]), "robots_cores": robots_s / wall,
            "world_cores": world_s / wall, "wall_s": wall}


def _cpu_lines(cpu: dict | None) -> list[str]:
    if cpu is None:
        return []
    return [f"CPU per answer (robots):       {_ms(cpu['per_answer_s'])} ms, {cpu['robots']} robot processes "
            f"({cpu['robots_cores']:.2f} cores; the world {cpu['world_cores']:.2f} cores, over "
            f"{cpu['wall_s']:.1f} s)"]


def format_timing(stats: dict) -> str:
    """A fixed-width table of ``timing_stats``: milliseconds, then the counts."""
    dt = stats["dt_s"]
    head = (f"{stats['periods']} periods (steps {stats['first_step']}..{stats['last_step']}), "
            f"{stats['n_robots']} robots, {stats['mode'] or 'unknown'} mode, dt = {_ms(dt)} ms"
            + (" (record cut short)" if stats.get("truncated") else ""))
    label_w = max(len(label) for _, label in ROWS) + 2
    cols = ("n",) + STAT_KEYS
    lines = [head, "", f"{'(ms)':<{label_w}}" + "".join(f"{c:>10}" for c in cols)]
    for key, label in ROWS:
        d = stats["distributions"][key]
        if key == "state" and not d["max"]:     # a record from a world without a public state
            continue
        lines.append(f"{label:<{label_w}}{d['n']:>10}" + "".join(f"{_ms(d[k]):>10}"
                                                               for k in STAT_KEYS))
    held = stats["slot_periods"]
    misses = stats["deadline_misses"]
    overruns = stats["overruns"]
    summary_overruns = stats.get("overruns_summary")
    busy = stats["busy_share"]
    applied_share = stats["applied_share"]
    stretch = stats["stretch"]
    window = stretch["answer_window"]
    lines += ["",
              f"overruns (late > 0):           {overruns} of {stats['periods']} periods"
              + (f"  (summary: {summary_overruns})" if summary_overruns not in (None, overruns)
                 else ""),
              f"stretched periods:             {stretch['periods']} of {stats['periods']}, "
              f"{_ms(stretch['total_s'])} ms in all (max {_ms(stretch['max_s'])}); real-time "
              f"factor {stretch['real_time_factor']:.3f}"
              + (f" (answer window {window:g} of dt)" if window else
                 " (strict wall clock)" if window == 0 and stats["mode"] == "realtime" else
                 f" (no answer window in {stats['mode']} runs)" if window == 0 else ""),
              *_host_lines(stats["host"], stats["periods"]),
              f"deadline misses:               {misses} of {held} slot-periods"
              f" ({_pct(misses / held if held else None)}): {stats['misses_no_command']} with no "
              f"command applied, {stats['misses_late']} applied with latency >= its period",
              f"periods with a miss:           {stats['miss_periods']['periods']} of {stats['periods']}"
              + ("; worst: " + ", ".join(f"step {k} ({m} of {held} held)"
                                         for k, m, held in stats["miss_periods"]["worst"])
                 if stats["miss_periods"]["worst"] else ""),
              *(["slots missing most:            " + "; ".join(
                  f"slot {k} ({', '.join(who) or 'no process'}) {m} of {held}" for k, m, held, who in worst)]
                if (worst := stats.get("worst_slots")) else []),
              *([f"refused, on the world's clock: {stats['refused_on_our_clock']}, of which "
                 f"{stats['refused_sent_in_time']} were sent before their period closed (lost "
                 "on the way back)"] if stats.get("refused_on_our_clock") else []),
              f"applied in their own period:   {_pct(applied_share)}  ({stats['commands_applied']}"
              f" applied, {stats['commands_missing']} missing"
              + (f", {stats['commands_stale']} refused as stale"
                 if stats.get("commands_stale") is not None else "")
              + f"; from the {stats['applied_share_source']})",
              f"busy share of the period:      mean {_pct(busy['mean'])}, p99 {_pct(busy['p99'])},"
              f" max {_pct(busy['max'])}",
              *_cpu_lines(stats.get("cpu"))]
    return "\n".join(lines)


def _host_lines(host: dict, periods: int) -> list[str]:
    if host.get("stall_watch") is None:     # not watched (lockstep, "off", an older record)
        return []
    given = (f"; held open for the host: {host['held_periods']} periods, {_ms(host['held_s'])} ms"
             if host.get("host_stalls") == "give-back" else " (recorded only)")
    return [f"host stalls:                   {_ms(host['stalled_s'])} ms in {host['periods']} of "
            f"{periods} periods (max {_ms(host['max_s'])}; watch {host['stall_watch']})" + given]
