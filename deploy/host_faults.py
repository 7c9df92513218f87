"""Faults between hosts (netem is absent here; `ip link`, the bridge and tbf are enough):

    cut      robot host h1's cable pulled for 2 s mid-run, then plugged back
    squeeze  h1's link limited by tbf to a rate from step 20 to 30 steps before the end (one run
             per rate)
    router   h1's router killed mid-run (SIGKILL), started again 2 s later

Each is one run on hosts (deploy/hosts.py); the record is checked with `swarm check`'s checker,
and the measures say what the record shows: h1's robots against the others before, during and
after the fault, and when each of h1's robots applied a command again.

    python -m deploy.host_faults cut [--mode routed|direct] [--robots 40] [--out DIR]
    python -m deploy.host_faults squeeze [--rates 4mbit 1mbit 500kbit ...]
    python -m deploy.host_faults router
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.common import Column, wait_for_quiet, load_note, print_table
from deploy.hosts import Deployment, Layout
from deploy.study import add_study_args, finish, start
from deploy.records import first_applied_after, window_measures
from quietswarm import load_record

FAULT_STEP = 60         # the fault comes after this step is recorded
OUTAGE_S = 2.0
SQUEEZE_STEP = 20
LIFT_BEFORE_END = 30     # steps


def _layout(mode: str, robots: int, steps: int) -> Layout:
    return Layout(robots, 2, mode == "routed", dt_s=0.1, steps=steps)


def _cable_bytes(d: Deployment, host: str) -> int:
    """Bytes both ways through a host's cable so far."""
    out = subprocess.run(["ip", "-n", d.hosts.switch, "-s", "-j", "link", "show", d.hosts[host].cable],
                         capture_output=True, text=True, check=True).stdout
    stats = json.loads(out)[0]["stats64"]
    return int(stats["rx"]["bytes"]) + int(stats["tx"]["bytes"])


def _result(d: Deployment, status: int, exits: dict, t_fault: float, t_back: float) -> dict:
    path = d.record
    m = d.measures()
    h1 = d.slots_of()["h1"]
    run = load_record(path)
    back = first_applied_after(path, h1, t_back)
    return {**m, "world_status": status, "exits": {k: sorted(set(v.values())) for k, v in exits.items()},
            "h1_slots": sorted(h1), "t_fault": t_fault, "t_back": t_back,
            "before": window_measures(path, h1, t_fault - 3.0, t_fault),
            "during": window_measures(path, h1, t_fault + 0.25, t_back),
            "after": window_measures(path, h1, t_back + 5.0, float(run.t_s[-1])),
            "back_s": back, "all_back": all(v is not None for v in back.values()),
            # the gap as the record shows it: steps in which none of h1's robots moved by command
            "gap_steps": int((~run.applied[1:][:, sorted(h1)].any(axis=1)).sum()),
            "leaves": len(run.leaves["slot"]), "rejoins": len(run.joins["slot"]) - run.n_robots}


def cut(mode: str = "routed", robots: int = 40, steps: int = 200, out: Path | None = None) -> dict:
    """h1's cable pulled for OUTAGE_S at FAULT_STEP, then plugged back."""
    out = out or Path(tempfile.mkdtemp(prefix="qs-cut-"))
    with Deployment(_layout(mode, robots, steps), out / f"cut-{mode}.qsrec", out / f"cut-{mode}-logs") as d:
        d.start()
        t_fault = d.wait_for_step(FAULT_STEP, timeout_s=120)
        d.hosts.link("h1", up=False)
        time.sleep(OUTAGE_S)
        d.hosts.link("h1", up=True)
        t_back = d.world_time()
        status = d.wait()
        exits = d.stop()
    return _result(d, status, exits, t_fault, t_back)


def router_restart(robots: int = 40, steps: int = 200, out: Path | None = None) -> dict:
    """h1's router SIGKILLed at FAULT_STEP, started again OUTAGE_S later."""
    out = out or Path(tempfile.mkdtemp(prefix="qs-router-"))
    with Deployment(_layout("routed", robots, steps), out / "router.qsrec", out / "router-logs") as d:
        d.start()
        t_fault = d.wait_for_step(FAULT_STEP, timeout_s=120)
        d.kill_router("h1")
        time.sleep(OUTAGE_S)
        d.start_router("h1")
        t_back = d.world_time()
        status = d.wait()
        exits = d.stop()
    return _result(d, status, exits, t_fault, t_back)


def squeeze(rate: str, mode: str = "routed", robots: int = 40, steps: int = 200,
            out: Path | None = None) -> dict:
    """h1's link limited to `rate` (tbf, both ways) from SQUEEZE_STEP to LIFT_BEFORE_END steps
    before the end; h1's traffic before the squeeze beside it."""
    out = out or Path(tempfile.mkdtemp(prefix="qs-squeeze-"))
    name = f"squeeze-{mode}-{rate}"
    with Deployment(_layout(mode, robots, steps), out / f"{name}.qsrec", out / f"{name}-logs") as d:
        d.start()
        d.wait_for_step(5, timeout_s=120)
        b0, t0 = _cable_bytes(d, "h1"), time.monotonic()
        t_fault = d.wait_for_step(SQUEEZE_STEP, timeout_s=60)
        demand = (_cable_bytes(d, "h1") - b0) * 8 / (time.monotonic() - t0)
        d.hosts.squeeze("h1", rate)
        # Lifted 3 s before the end: after a hard squeeze TCP's retransmission timer has backed
        # off, and a stop still queued when the world closes (3 s after it) would be lost.
        t_back = d.wait_for_step(steps - LIFT_BEFORE_END, timeout_s=3 * steps * 0.1 + 60)
        d.hosts.squeeze("h1", None)
        status = d.wait()
        exits = d.stop()
    r = _result(d, status, exits, t_fault, t_back)
    r.update(rate=rate, demand_kbit_s=demand / 1000)
    return r


def verdict(r: dict) -> list[str]:
    """What a fault run must show whatever the fault: a checked record, every process ended
    well, every one of h1's robots applying commands again once the fault is over."""
    wrong = []
    if not r["ok"]:
        wrong.append(r["report"])
    if r["world_status"] != 0:
        wrong.append(f"the world's status {r['world_status']}")
    wrong += [f"{k}: exit statuses {v}" for k, v in r["exits"].items() if v != [0]]
    return wrong


SQUEEZE_COLUMNS: list[Column] = [
    ("rate", "h1's link", ""), ("demand_kbit_s", "h1's traffic before kbit/s", ".0f"),
    ("h1_pct", "h1 applied %", ".1f"), ("others_pct", "h2 applied %", ".1f"),
    ("links_min", "links min", "d"), ("verdict", "swarm check", ""),
]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m deploy.host_faults", description=__doc__.splitlines()[0])
    p.add_argument("fault", choices=("cut", "squeeze", "router"))
    p.add_argument("--mode", choices=("routed", "direct"), default="routed")
    p.add_argument("--robots", type=int, default=40)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--rates", nargs="+", default=["4mbit", "2mbit", "1mbit", "500kbit", "250kbit"])
    add_study_args(p)
    args = p.parse_args(argv)
    out = start(args, "qs-faults-")
    if args.fault == "squeeze":
        rows, wrong = [], []
        for rate in args.rates:
            wait_for_quiet(args.quiet_wait)     # other work on this machine skews a row
            r = squeeze(rate, args.mode, args.robots, args.steps, out)
            r.update(h1_pct=100 * (r["during"]["share"] or 0), others_pct=100 * (r["during"]["others_share"] or 0),
                     links_min=load_record(r["record"]).link_counts.min(),
                     verdict="OK" if r["ok"] else "FAILED")
            wrong += verdict(r)
            rows.append(r)
        print_table(f"h1's link squeezed by tbf from step {SQUEEZE_STEP} ({args.mode}, {args.robots} robots "
                    f"on 2 hosts, Δt = 100 ms; {load_note()} at the end)", rows, SQUEEZE_COLUMNS, args.markdown)
    else:
        r = cut(args.mode, args.robots, args.steps, out) if args.fault == "cut" else \
            router_restart(args.robots, args.steps, out)
        wrong = verdict(r) + ([] if r["all_back"] else ["some of h1's robots never applied again"])
        for key in ("record", "h1_slots", "before", "during", "after", "gap_steps", "leaves", "rejoins"):
            print(f"{key}: {r[key]}")
        back = [v for v in r["back_s"].values() if v is not None]
        print(f"h1's robots applying again: {len(back)} of {len(r['back_s'])}, "
              f"{min(back, default=float('nan')):.2f}-{max(back, default=float('nan')):.2f} s after the fault ended")
    return finish(wrong)


if __name__ == "__main__":
    sys.exit(main())
