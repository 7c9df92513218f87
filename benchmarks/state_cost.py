"""What the world's public state (world_server/public_state.py) costs its tick, at 300 robots.

    python -m benchmarks.state_cost                  # both parts, 300 robots
    python -m benchmarks.state_cost --no-swarm       # the in-process part only (a minute)

1. In process, on the world's own objects: scenarios/scale.toml at N robots (its seeded random
   start), a WorldCore and a StateOut on a real Zenoh router session. Timed, each the median of
   repeated calls: the tick (sense + move, what the world does every period anyway), the state
   on the loop with nobody listening (the mode tracker alone: a matching listener tells the
   world) and with one observer subscribed over loopback (the tracker and the hand-off to the
   state's thread), and that thread's work (encoding, the put), the message's size in bytes.
2. The real swarm: `swarm run scenarios/scale.toml --robots N` with no observer and with one (a
   bare subscriber to {prefix}/state in this process), alternated, `--repeat` pairs. From each
   record: the world's busy time per period, the state's own share of it (`state_s`), the
   commands applied in their own period and the latency p99.

Ratios are within one run of this script; the machine's load is printed with them.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from typing import Any
from pathlib import Path

import numpy as np

from benchmarks.common import time_calls

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "scale.toml"


def _load(n: int):
    from swarm_contract.scenario import load_scenario
    return load_scenario(SCENARIO, robots=n)


def in_process(n: int, budget_s: float) -> dict:

    from quietswarm.processes.ports import free_tcp_port
    from swarm_contract.keys import Keys
    from swarm_runtime.zenoh_session import ZenohArgs, open_session
    from world_server.ground_truth import WorldCore
    from world_server.period_timing import PeriodTiming
    from world_server.public_state import StateOut

    scenario = _load(n)
    core = WorldCore(scenario)
    rng = np.random.default_rng(3)
    steps = lambda: rng.uniform(-0.2, 0.2, core.positions.shape)       # (n, 2) small moves

    def tick():
        core.move(steps())
        return core.observe()
    obs = tick()
    timing = PeriodTiming(wait_s=0.05, latency_s=np.full(n, 0.004))
    applied, held = np.ones(n, bool), list(range(n))
    port = free_tcp_port()
    keys = Keys(f"bench{os.getpid()}")
    router = open_session(ZenohArgs("router", listen=(f"tcp/127.0.0.1:{port}",)))
    out = StateOut(scenario, keys, "realtime")
    out.declare(router)
    publisher = out.publisher
    assert publisher is not None        # declared just now
    k = iter(range(10**9))
    state = lambda: out.period(next(k), 1.0, core.positions, obs.pairs, applied, held, timing)

    def on_loop() -> float:
        """The loop's part with an observer (tracker, hand-off), once the thread took the last."""
        spent = []
        for _ in range(200):
            spent.append(state())
            deadline = time.monotonic() + 1.0
            while out._job is not None and time.monotonic() < deadline:
                time.sleep(0.0005)
        return statistics.median(spent)
    result: dict[str, Any] = {"n": n, "links": int(len(obs.pairs))}
    result["tick_s"] = statistics.median(time_calls(tick, budget_s=budget_s))
    result["state_alone_s"] = statistics.median(time_calls(state, budget_s=budget_s))
    client = open_session(ZenohArgs("client", connect=(f"tcp/127.0.0.1:{port}",)))
    received = []
    sub = client.declare_subscriber(keys.state, lambda s: received.append(len(s.payload.to_bytes())))
    deadline = time.monotonic() + 10
    while not out.listening and time.monotonic() < deadline:
        time.sleep(0.05)
    result["state_observed_s"] = on_loop()
    from swarm_contract.state import TIMING_KEYS, pack_state as pack
    modes0 = out.tracker.modes
    result["thread_s"] = statistics.median(time_calls(lambda: publisher.put(pack(
        "r", 1, 1.0, core.positions, obs.pairs, applied, np.ones(n, bool), modes0,
        timing.latency_s, timing.state_times(TIMING_KEYS), 0)), budget_s=budget_s))
    deadline = time.monotonic() + 5
    while not received and time.monotonic() < deadline:
        time.sleep(0.05)
    from swarm_contract.state import pack_state
    modes = out.tracker.modes
    result["encode_s"] = statistics.median(time_calls(
        lambda: pack_state("r", 1, 1.0, core.positions, obs.pairs, applied, np.ones(n, bool), modes,
                           timing.latency_s, timing.state_times(TIMING_KEYS), 0), budget_s=budget_s))
    result["modes_s"] = statistics.median(time_calls(lambda: out.tracker.update(core.positions),
                                                     budget_s=budget_s))
    result["bytes"] = int(statistics.median(received)) if received else None
    sub.undeclare()
    client.close()
    out.undeclare()
    publisher.undeclare()
    router.close()
    return result


def _observer(prefix: str, port: int, stop: threading.Event, counts: list) -> None:
    """A bare subscriber to the state key, connecting until the world is up."""
    from swarm_contract.keys import Keys
    from swarm_runtime.zenoh_session import ZenohArgs, open_session
    while not stop.is_set():
        try:
            session = open_session(ZenohArgs("client", connect=(f"tcp/127.0.0.1:{port}",)))
        except ConnectionError:
            stop.wait(0.2)
            continue
        sub = session.declare_subscriber(Keys(prefix).state, lambda s: counts.append(1))
        stop.wait()
        sub.undeclare()
        session.close()
        return


def swarm_run(n: int, dt: float, steps: int, observed: bool, tmp: Path) -> dict:
    from quietswarm.analysis.timing_stats import timing_series, timing_stats
    from quietswarm.processes.ports import free_tcp_port
    from swarm_contract.record import read_record
    port, prefix = free_tcp_port(), f"bench{os.getpid()}"
    record = tmp / f"s{n}-{'obs' if observed else 'none'}.qsrec"
    record.unlink(missing_ok=True)
    stop = threading.Event()
    counts: list[int] = []
    watcher = threading.Thread(target=_observer, args=(prefix, port, stop, counts), daemon=True)
    if observed:
        watcher.start()
    load = os.getloadavg()[0]
    try:
        done = subprocess.run(
            [sys.executable, "-m", "quietswarm.cli", "run", str(SCENARIO), "--robots", str(n),
             "--dt", str(dt), "--steps", str(steps), "--record", str(record), "--quiet",
             "--prefix", prefix, "--listen", f"tcp/127.0.0.1:{port}"],
            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
            timeout=300 + 3 * steps * dt)
    finally:
        stop.set()
    if done.returncode != 0:
        raise RuntimeError(f"swarm run failed ({done.returncode}): {done.stderr.strip()[-400:]}")
    rec = read_record(record)
    s, stats = timing_series(rec), timing_stats(rec)
    pct = lambda a, q: float(np.percentile(a, q))
    return {"observed": observed, "messages": len(counts), "load": load,
            "busy_p50_s": pct(s["busy"], 50), "busy_p99_s": pct(s["busy"], 99),
            "state_p50_s": pct(s["state"], 50), "state_p99_s": pct(s["state"], 99),
            "state_share": float(s["state"].sum() / s["busy"].sum()),
            "applied_share": stats["applied_share"],
            "latency_p99_s": stats["distributions"]["latency"]["p99"]}


def _ms(x) -> str:
    return "-" if x is None else f"{1e3 * x:.3f} ms"


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--robots", type=int, default=300)
    p.add_argument("--dt", type=float, default=0.1)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--repeat", type=int, default=2, help="pairs of real runs (none, observed)")
    p.add_argument("--budget", type=float, default=2.0, help="seconds per in-process timing")
    p.add_argument("--no-swarm", action="store_true", help="the in-process part only")
    a = p.parse_args(argv)
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at the start")
    r = in_process(a.robots, a.budget)
    tick = r["tick_s"]
    print(f"\nin process, {r['n']} robots, {r['links']} links (medians):")
    print("| what | time | / tick |\n| --- | --: | --: |")
    for key, label in (("tick_s", "tick: sense + move"),
                       ("state_alone_s", "state, nobody listening (the mode tracker)"),
                       ("state_observed_s", "state on the loop, one observer (modes + hand-off)"),
                       ("thread_s", "state on its own thread: encode + put"),
                       ("modes_s", "  of which: the mode tracker"), ("encode_s", "  of which: encoding")):
        print(f"| {label} | {_ms(r[key])} | {r[key] / tick:.3f} |")
    print(f"| state message | {r['bytes']} bytes | |")
    if a.no_swarm:
        return 0
    print(f"\nthe real swarm: swarm run scenarios/scale.toml --robots {a.robots} --dt {a.dt} "
          f"--steps {a.steps}, alternated (medians over periods)")
    print("| observer | state messages heard | load at start | world busy p50 | p99 | state p50 | p99 | "
          "state / busy | applied in own period | latency p99 |\n"
          "| --- | --: | --: | --: | --: | --: | --: | --: | --: | --: |")
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(a.repeat):
            for observed in (False, True):
                x = swarm_run(a.robots, a.dt, a.steps, observed, Path(tmp))
                print(f"| {'one' if observed else 'none'} | {x['messages']} | {x['load']:.2f} | "
                      f"{_ms(x['busy_p50_s'])} | {_ms(x['busy_p99_s'])} | {_ms(x['state_p50_s'])} | "
                      f"{_ms(x['state_p99_s'])} | {100 * x['state_share']:.1f} % | "
                      f"{100 * x['applied_share']:.2f} % | {_ms(x['latency_p99_s'])} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
