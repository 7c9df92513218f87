"""The bare Zenoh floor: one router, N client processes, N private messages per period.

    python -m benchmarks.bare_floor                          # N = 50 100 200 300, 100 and 20 ms
    python -m benchmarks.bare_floor --sizes 100 --periods-ms 100 --count 50
    python -m benchmarks.bare_floor --spawn-rate 50          # stagger start-up: 50 clients / s

What the real system does minus all its work: this process opens a Zenoh session in router mode
on tcp loopback and, every period, publishes to each client k a private scan-sized message on
``bench/slot/{k}/scan`` (msgpack, --points 2-D points, the wire's scan fields), on absolute
deadlines ``t0 + s * period`` (time.monotonic; the schedule never slips). N client processes
(benchmarks.bare_client, forked from benchmarks.bare_fork as our robots are from the spawner,
with a robot's Zenoh plumbing; one Zenoh client session each, all in one process group killed
at the end) decode it and answer at once on ``bench/slot/{k}/cmd`` with a
command-sized message echoing the sequence number. The router's subscriber stamps each answer
(time.monotonic in its callback, i.e. when the world's code would see it).

Join (per N, clients spawned as fast as possible unless --spawn-rate):
  spawn        seconds to start all N processes (Popen loop)
  join all     spawn of the first to the last client joined; a client has joined when the
               router's scan publisher for its slot matches (Zenoh matching status, via a
               matching listener) and its hello has reached the router's command subscriber
  p50/p90      per-client join time, from its own spawn
  py / imp / open / decl   medians of the client's phases (its own monotonic stamps):
               interpreter start (spawn to main module), imports (zenoh, msgpack and any
               --client-import), zenoh.open,
               declare + wait for its command publisher to match + subscribe
  idle cpu     CPU of all N idle clients (% of one core; the machine has os.cpu_count() cores)
  uss          median private memory (USS) of one client after the runs, MB
  gone         seconds from killpg(SIGKILL) of the clients until every router publisher
               has lost its match

Per period (after --warmup periods that are not counted, --count counted periods):
  in-period    share of answers that reached the router before the next period's publication
  missing      answers that never arrived (waited max(1 s, 3 periods) after the last period)
  lat p50..max latency from the publication (put) of a client's scan to its answer's arrival
  all-in p50/max   per period, from the start of the publication to the last answer
The router loop:
  pub ms       median time to publish all N messages (msgpack encode + put each)
  on cpu / runnable   of that, the main thread's time on a CPU and waiting for one
               (/proc/thread-self/schedstat): runnable >> on cpu means CPU contention
  overruns     periods whose publication ended after the next deadline; `late` is how long
               after its deadline a publication started (p99, max)
  cpu          router (this process) and clients, % of one core; client cpu/answer = the
               clients' CPU per answer; others = the rest of the machine (/proc/stat busy minus
               ours: other users' jobs, kernel threads, part of loopback softirq)

Knobs for experiments (defaults = what quietswarm does): --client-nice, --fleet-session
(clients in one session of their own: one scheduler autogroup), --router-handler fifo (answers
queue inside Zenoh, drained after each publication, arrival = the router's reception
timestamp), --express, --client-import MODULE (start-up cost of heavier imports),
--spawn-rate R (stagger the start-up), --client-env NAME=VALUE (e.g. ZENOH_RUNTIME), --switch-interval.

Timing on a shared machine is only as good as the machine is quiet: the tables note the load
average and the `others` column shows what else ran.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

from benchmarks.bare_star import Fleet, Router, _payloads
from benchmarks.common import (load_note, log, machine_cpu_seconds, median, memory_mb, percentiles,
                               print_table, self_cpu_seconds, sleep_until, wait_for_quiet)
from benchmarks.procs import ProcessGroup, exit_on_sigterm
from quietswarm.processes.ports import free_tcp_port

SIZES = (50, 100, 200, 300)
PERIODS_MS = (100.0, 20.0)
NAN = math.nan


def run_periods(router: Router, fleet: Fleet, period_s: float, count: int, warmup: int,
                points: int, seq_base: int) -> dict:
    import msgpack
    pack = msgpack.packb
    n, pubs = fleet.n, fleet.pubs
    total = warmup + count
    pts, fixes = _payloads(n, points)
    router.duplicates = 0
    router.base = seq_base
    router.arrivals = [[NAN] * n for _ in range(total)]
    puts = [[NAN] * n for _ in range(total)]
    pub_start = [NAN] * total
    pub_end = [NAN] * total
    drain_ms = []
    poll = router.poll
    stat = open("/proc/thread-self/schedstat", "rb", buffering=0)   # this (main) thread only
    run_ns, wait_ns = [0] * total, [0] * total

    def sched() -> tuple[int, int]:
        stat.seek(0)
        f = stat.read().split()
        return int(f[0]), int(f[1])
    cpu_r0, cpu_c0, cpu_m0 = self_cpu_seconds(), fleet.clients_cpu(), machine_cpu_seconds()
    t0 = time.monotonic() + 0.05
    t_wall0 = t0
    for s in range(total):
        deadline = t0 + s * period_s
        sleep_until(deadline)
        row = puts[s]
        seq = seq_base + s
        r0, w0 = sched()
        pub_start[s] = time.monotonic()
        t_s = pub_start[s] - t0
        for k in range(n):
            payload = pack({"v": 1, "type": "scan", "slot": k, "seq": seq, "t_s": t_s,
                            "points": pts[k], "fix": fixes[k]})
            row[k] = time.monotonic()
            pubs[k].put(payload)
        pub_end[s] = time.monotonic()
        r1, w1 = sched()
        run_ns[s], wait_ns[s] = r1 - r0, w1 - w0
        if router.handler != "callback":
            poll()     # the world's pattern: take the commands on the loop's own thread
            drain_ms.append((time.monotonic() - pub_end[s]) * 1e3)
    t_end = time.monotonic()
    stat.close()
    cpu_r1, cpu_c1, cpu_m1 = self_cpu_seconds(), fleet.clients_cpu(), machine_cpu_seconds()
    grace = max(1.0, 3 * period_s)
    time.sleep(grace)
    poll()
    book, router.arrivals = router.arrivals, None
    duration = t_end - t_wall0

    lat, all_in, within, missing = [], [], 0, 0
    for s in range(warmup, total):
        next_pub = pub_start[s + 1] if s + 1 < total else max(t0 + (s + 1) * period_s, pub_end[s])
        last = -math.inf
        for k in range(n):
            a = book[s][k]
            if a != a:
                missing += 1
                last = math.inf
                continue
            lat.append((a - puts[s][k]) * 1e3)
            if a < next_pub:
                within += 1
            last = max(last, a)
        all_in.append((last - pub_start[s]) * 1e3)
    counted = slice(warmup, total)
    overruns = sum(1 for s in range(warmup, total) if pub_end[s] > t0 + (s + 1) * period_s)
    late = [(pub_start[s] - (t0 + s * period_s)) * 1e3 for s in range(warmup, total)]
    p50, p90, p99, pmax = percentiles(lat, (50, 90, 99, 100))
    a50, amax = percentiles(all_in, (50, 100))
    expected = n * count
    return {
        "n": n, "period_ms": period_s * 1e3, "periods": count, "answers": expected - missing,
        "in_period": within / expected, "missing": missing, "duplicates": router.duplicates,
        "lat_p50_ms": p50, "lat_p90_ms": p90, "lat_p99_ms": p99, "lat_max_ms": pmax,
        "all_in_p50_ms": a50, "all_in_max_ms": amax,
        "pub_ms": median([(e - b) * 1e3 for b, e in zip(pub_start[counted], pub_end[counted])]),
        "pub_max_ms": max((e - b) * 1e3 for b, e in zip(pub_start[counted], pub_end[counted])),
        "pub_run_ms": median([run_ns[s] / 1e6 for s in range(warmup, total)]),
        "pub_wait_ms": median([wait_ns[s] / 1e6 for s in range(warmup, total)]),
        "overruns": overruns, "late_max_ms": max(late), "late_p50_ms": percentiles(late, (50,))[0],
        "late_p99_ms": percentiles(late, (99,))[0],
        "drain_ms": median(drain_ms) if drain_ms else NAN, "handler": router.handler,
        "router_cpu_pct": 100 * (cpu_r1 - cpu_r0) / duration,
        "clients_cpu_pct": 100 * (cpu_c1 - cpu_c0) / duration,
        "cpu_per_answer_ms": 1e3 * (cpu_c1 - cpu_c0) / max(1, n * total),
        "machine_cpu_pct": 100 * (cpu_m1 - cpu_m0) / duration,
        "others_cpu_pct": max(0.0, 100 * ((cpu_m1 - cpu_m0) - (cpu_r1 - cpu_r0)
                                          - (cpu_c1 - cpu_c0)) / duration),
        "payload_bytes": len(pack({"v": 1, "type": "scan", "slot": n - 1, "seq": seq_base, "t_s": 0.1,
                                   "points": pts[-1], "fix": fixes[-1]})),
    }


def measure_size(router: Router, n: int, *, periods_ms=PERIODS_MS, count: int = 100, warmup: int = 5,
                 points: int = 10, spawn_rate: float = 0.0, join_timeout_s: float = 180.0,
                 express: bool = False, seq_base: int = 0, client_nice: int = 0,
                 client_env: dict[str, str] | None = None,
                 fleet_session: bool = False, client_imports: tuple[str, ...] = (),
                 retries: int = 0, busy_others_pct: float = 25.0) -> tuple[dict, list[dict]]:
    """Spawn N clients, measure the join, run each period, tear down. Returns (join, per period)."""
    with ProcessGroup(f"bare-floor-{n}", new_session=fleet_session) as group:
        fleet = Fleet(router, n, group, express)
        try:
            router.hello.clear()
            t0, spawn_s = fleet.spawn(spawn_rate, express, client_nice, client_env, tuple(client_imports))
            joined = fleet.wait_joined(join_timeout_s)
            at = [fleet.joined_at(k) for k in range(n)]
            ok = [k for k in range(n) if at[k] == at[k]]
            join: dict = {"n": n, "joined": joined, "spawn_s": spawn_s,
                    "join_all_s": (max(at[k] for k in ok) - t0) if ok else NAN,
                    "spawn_rate": spawn_rate or None, "client_nice": client_nice,
                    "fleet_session": fleet_session, "client_imports": ",".join(client_imports) or None}
            per = [at[k] - fleet.spawned_at[k] for k in ok]
            join["join_p50_s"], join["join_p90_s"] = percentiles(per, (50, 90))
            phases = {"py_s": ("t_start", None), "imp_s": ("t_imported", "t_start"),
                      "open_s": ("t_open", "t_imported"), "decl_s": ("t_ready", "t_open")}
            for col, (end, start) in phases.items():
                vals = []
                for k in ok:
                    msg = router.hello[k][1]
                    begin = fleet.spawned_at[k] if start is None else msg[start]
                    vals.append(msg[end] - begin)
                join[col] = median(vals)
            log(f"bare floor N = {n}: {joined}/{n} joined in {join['join_all_s']:.2f} s")
            if joined < n:
                log(f"only {joined}/{n} clients joined within {join_timeout_s} s; measuring those")
            c0, t = fleet.clients_cpu(), time.monotonic()
            time.sleep(1.0)
            join["idle_cpu_pct"] = 100 * (fleet.clients_cpu() - c0) / (time.monotonic() - t)
            results: list[dict] = []
            runs = 0
            for period_ms in periods_ms:
                best = None
                for attempt in range(1 + retries):
                    r = run_periods(router, fleet, period_ms / 1e3, count, warmup, points,
                                    seq_base + runs * (count + warmup + 10))
                    runs += 1
                    r["joined"], r["attempts"] = joined, attempt + 1
                    log(f"  period {period_ms:g} ms: in-period {100 * r['in_period']:.1f} %, "
                        f"p99 {r['lat_p99_ms']:.2f} ms, overruns {r['overruns']}, "
                        f"others {r['others_cpu_pct']:.0f} % cpu")
                    if best is None or r["others_cpu_pct"] < best["others_cpu_pct"]:
                        best = r
                    if r["others_cpu_pct"] <= busy_others_pct:
                        break
                    if attempt < retries:
                        log(f"  others used {r['others_cpu_pct']:.0f} % cpu meanwhile: again")
                assert best is not None         # one attempt at least
                results.append(best)
            uss = []
            for p in fleet.procs:
                try:
                    uss.append(memory_mb(p.pid)["uss_mb"])
                except OSError:
                    pass
            join["uss_mb"] = median(uss)
        finally:
            join_gone = fleet.teardown()
    join["gone_s"] = join_gone
    return join, results


def rows(sizes=SIZES, periods_ms=PERIODS_MS, *, count: int = 100, warmup: int = 5, points: int = 10,
         spawn_rate: float = 0.0, join_timeout_s: float = 180.0, express: bool = False,
         client_nice: int = 0, client_env: dict[str, str] | None = None,
         handler: str = "callback", fleet_session: bool = False,
         client_imports: tuple[str, ...] = (), wait_quiet_s: float = 0.0,
         retries: int = 0) -> list[dict]:
    """One dict per (N, period): the per-period measures, with the N's join measures merged in
    (join columns prefixed ``join_`` where they would clash)."""
    router = Router(free_tcp_port(), express, handler)
    out = []
    try:
        for i, n in enumerate(sizes):
            if wait_quiet_s > 0:    # before the clients start: they are busy themselves
                wait_for_quiet(wait_quiet_s)
            join, per = measure_size(router, n, periods_ms=periods_ms, count=count, warmup=warmup,
                                     points=points, spawn_rate=spawn_rate,
                                     join_timeout_s=join_timeout_s, express=express,
                                     seq_base=i * 100_000, client_nice=client_nice,
                                     client_env=client_env, fleet_session=fleet_session,
                                     client_imports=client_imports, retries=retries)
            for r in per:
                out.append({**{k: v for k, v in join.items() if k not in r}, **r})
            if not per:
                out.append(join)
    finally:
        router.close()
    return out


JOIN_COLUMNS = [("n", "N", "d"), ("joined", "joined", "d"), ("spawn_s", "spawn s", ".2f"),
                ("join_all_s", "join all s", ".2f"), ("join_p50_s", "p50 s", ".2f"),
                ("join_p90_s", "p90 s", ".2f"), ("py_s", "py s", ".3f"), ("imp_s", "imp s", ".3f"),
                ("open_s", "open s", ".3f"), ("decl_s", "decl s", ".3f"),
                ("idle_cpu_pct", "idle cpu %", ".1f"), ("uss_mb", "uss MB", ".1f"),
                ("gone_s", "gone s", ".2f")]
PERIOD_COLUMNS = [("n", "N", "d"), ("period_ms", "period ms", ".0f"), ("in_period", "in-period", ".2%"),
                  ("missing", "missing", "d"), ("lat_p50_ms", "lat p50", ".2f"),
                  ("lat_p90_ms", "p90", ".2f"), ("lat_p99_ms", "p99", ".2f"), ("lat_max_ms", "max", ".2f"),
                  ("all_in_p50_ms", "all-in p50", ".2f"), ("all_in_max_ms", "all-in max", ".2f")]
LOOP_COLUMNS = [("n", "N", "d"), ("period_ms", "period ms", ".0f"),
                ("pub_ms", "pub ms", ".2f"), ("pub_run_ms", "on cpu", ".2f"),
                ("pub_wait_ms", "runnable", ".2f"), ("overruns", "overruns", "d"),
                ("late_p99_ms", "late p99", ".2f"), ("late_max_ms", "late max", ".2f"),
                ("router_cpu_pct", "router cpu %", ".0f"), ("clients_cpu_pct", "clients cpu %", ".0f"),
                ("cpu_per_answer_ms", "client cpu/answer ms", ".2f"),
                ("others_cpu_pct", "others cpu %", ".0f"), ("attempts", "runs", "d")]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.bare_floor", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", type=int, nargs="+", default=list(SIZES), help="client counts N")
    p.add_argument("--periods-ms", type=float, nargs="+", default=list(PERIODS_MS))
    p.add_argument("--count", type=int, default=100, help="counted periods per configuration")
    p.add_argument("--warmup", type=int, default=5, help="periods run first and not counted")
    p.add_argument("--points", type=int, default=10, help="2-D points per scan message")
    p.add_argument("--spawn-rate", type=float, default=0.0,
                   help="clients started per second (0: as fast as Popen goes)")
    p.add_argument("--join-timeout", type=float, default=180.0)
    p.add_argument("--express", action="store_true", help="express publishers (no batching)")
    p.add_argument("--client-nice", type=int, default=0,
                   help="start the clients with this niceness (the router keeps 0)")
    p.add_argument("--client-env", action="append", default=[], metavar="NAME=VALUE",
                   help="environment of the clients, e.g. ZENOH_RUNTIME=... (repeatable)")
    p.add_argument("--router-handler", choices=("callback", "fifo"), default="callback",
                   help="router's command subscriber: a Python callback per answer (as the world "
                        "server does) or a Zenoh FIFO drained after each publication")
    p.add_argument("--fleet-session", action="store_true",
                   help="start the clients in one session of their own (benchmarks.spawner): one "
                        "scheduler autogroup for the whole fleet, another for this router")
    p.add_argument("--client-import", action="append", default=[], metavar="MODULE",
                   help="clients import MODULE first (e.g. numpy, robot_agent.robot_process): start-up cost")
    p.add_argument("--switch-interval", type=float,
                   help="sys.setswitchinterval of this (router) process, seconds (default 0.005)")
    p.add_argument("--wait-quiet", type=float, default=0.0, metavar="S",
                   help="before each N, wait up to S seconds for the machine to be idle (shared machines)")
    p.add_argument("--retries", type=int, default=0,
                   help="run a period configuration again (up to this many times) when the rest "
                        "of the machine used more than 25 %% of a core meanwhile; the quietest run "
                        "is kept (column attempts)")
    p.add_argument("--markdown", action="store_true")
    a = p.parse_args(argv)
    exit_on_sigterm()
    if a.switch_interval:
        sys.setswitchinterval(a.switch_interval)
    env = dict(item.split("=", 1) for item in a.client_env)
    result = rows(a.sizes, a.periods_ms, count=a.count, warmup=a.warmup, points=a.points,
                  spawn_rate=a.spawn_rate, join_timeout_s=a.join_timeout, express=a.express,
                  client_nice=a.client_nice, client_env=env or None, handler=a.router_handler,
                  fleet_session=a.fleet_session, client_imports=tuple(a.client_import),
                  wait_quiet_s=a.wait_quiet, retries=a.retries)
    joins = [r for i, r in enumerate(result) if i == 0 or r["n"] != result[i - 1]["n"]]
    cores = os.cpu_count()
    setup = ", ".join(f"{k} {v}" for k, v in (("client nice", a.client_nice),
                                                 ("fleet session", a.fleet_session),
                                                 ("router handler", a.router_handler), ("express", a.express),
                                                 ("spawn rate", a.spawn_rate or "max"),
                                                 ("client imports", ",".join(a.client_import) or "-"))
                      ) + f"; {load_note()}"
    print_table(f"Bare floor: join of N client processes ({cores} cores)", joins, JOIN_COLUMNS, a.markdown,
                notes=[setup])
    payload = result[0].get("payload_bytes") if result else None
    print_table(f"Bare floor: one private message per client per period ({payload} B scans, "
                f"{a.count} periods after {a.warmup} warm-up)", result, PERIOD_COLUMNS, a.markdown,
                notes=["latencies in ms, from each scan's put to its answer's arrival at the router."])
    print_table("Bare floor: the router loop and CPU", result, LOOP_COLUMNS, a.markdown,
                notes=["pub ms = on cpu + runnable (+ blocked): the main thread's own schedstat during "
                       "the publication; cpu in % of one core; others = the rest of the machine."])
    return 0


if __name__ == "__main__":
    sys.exit(main())
