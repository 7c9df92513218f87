"""`make demo-cluster` (root): a fault campaign on a Dask cluster of hosts, one worker killed
mid-campaign, the report checked against the same seeds run one after another here.

    python -m deploy.cluster_demo [--runs 40] [--workers 3] [--kill-after 20] [--cut-link] [--seed 4000] [--steps 60]

Hosts are network namespaces on our own bridge (deploy/netns.py): "sched" holds the Dask
scheduler and the caller (`swarm faults --cluster`), w1..wN each a `dask worker --resources
swarm=1 --nthreads 1`, whose runs start their world and robots as children on that host. Once
--kill-after runs are done (half of them), every process of w2 is killed (the host dies, its run
with it); with --cut-link its cable is pulled instead (the host lives on, unheard).
Prints both wall times and their ratio, runs lost, runs retried and where, the scheduler's
overhead per run; exit 1 if a verdict differs, a run is lost, or anything is left behind.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from deploy.netns import SUBNET, Hosts, ip, leftovers
from quietswarm.cluster.processes import scheduler_argv, worker_argv
from quietswarm.processes.supervisor import processes_mentioning

ROOT = Path(__file__).resolve().parent.parent
SWARM = [sys.executable, "-m", "quietswarm.cli"]
SCENARIO = ROOT / "scenarios" / "open_field.toml"
PORT = 8786
WORKER_TTL_S = 15
ROW = re.compile(r"run\s+\d+/\d+\s+seed\s+(\d+)\s+steps\s+\d+.*violations\s+(\d+)\s+(ok|FAIL)")


def verdicts(report: str) -> dict[int, tuple[int, str]]:
    """seed -> (violations, ok or FAIL), from `swarm faults` rows."""
    return {int(m[1]): (int(m[2]), m[3]) for m in ROW.finditer(report)}


def _campaign_argv(args, report: Path) -> list[str]:
    return [*SWARM, "faults", str(SCENARIO), "--runs", str(args.runs), "--seed", str(args.seed),
            "--steps", str(args.steps), "--report", str(report)]


def on_cluster(args, out: Path) -> dict:
    """The campaign on the hosts' cluster, w2 killed after --kill-after runs; what it printed."""
    workers = [f"w{i}" for i in range(1, args.workers + 1)]
    with Hosts(["sched", *workers]) as hosts:
        address = f"tcp://{hosts['sched'].address}:{PORT}"
        started: list[subprocess.Popen] = []

        def start(host: str, argv: list[str], log: str, **kw) -> subprocess.Popen:
            kw.setdefault("stdout", open(out / f"{log}.log", "w"))
            started.append(subprocess.Popen(hosts[host].command(argv), cwd=out, stdin=subprocess.DEVNULL,
                                            stderr=kw.pop("stderr", subprocess.STDOUT), **kw))
            return started[-1]

        # a worker unheard for WORKER_TTL is lost (Dask's default, 5 minutes, is for long tasks)
        ttl = dict(os.environ, DASK_DISTRIBUTED__SCHEDULER__WORKER_TTL=f"{WORKER_TTL_S}s")
        start("sched", scheduler_argv(hosts["sched"].address, PORT), "scheduler", env=ttl)
        for w in workers:
            start(w, worker_argv(address, w, host=hosts[w].address), f"worker-{w}")
        waiter = [sys.executable, "-c", "import sys; from quietswarm.cluster.processes import wait_for_workers; "
                  f"wait_for_workers({address!r}, {len(workers)}, 90)"]
        subprocess.run(hosts["sched"].command(waiter), check=True, cwd=out)
        print(f"cluster: scheduler {address}, workers {', '.join(workers)}; load {os.getloadavg()[0]:.1f}",
              file=sys.stderr, flush=True)
        t0 = time.monotonic()
        caller = start("sched", [*_campaign_argv(args, out / "cluster-report.md"), "--cluster", address],
                       "cluster-stdout", stderr=subprocess.PIPE, text=True)
        killed_at, overhead = None, ""
        assert caller.stderr is not None
        for line in caller.stderr:
            sys.stderr.write("  " + line)
            if killed_at is None and line.startswith(f"swarm faults: {args.kill_after}/"):
                killed_at = time.monotonic() - t0
                if args.cut_link:       # the host lives on, unheard: the scheduler's TTL tells
                    hosts.link("w2", up=False)
                    what = "cut the link of host w2"
                else:
                    pids = [int(p) for p in ip("netns", "pids", hosts["w2"].netns, check=False).stdout.split()]
                    for pid in pids:
                        os.kill(pid, signal.SIGKILL)
                    what = f"killed host w2 ({len(pids)} processes: its worker and its run)"
                print(f"  ** {what} at {killed_at:.1f} s", file=sys.stderr, flush=True)
            if "scheduler overhead per run" in line:
                overhead = line.split("overhead per run", 1)[1].strip()
        status = caller.wait()
        wall = time.monotonic() - t0
        tag = hosts.tag
    left = leftovers(tag) + [str(p) for p in processes_mentioning(f"{SUBNET}.1:{PORT}")]
    return {"status": status, "wall": wall, "killed_at": killed_at, "overhead": overhead, "left": left,
            "report": (out / "cluster-stdout.log").read_text()}


def sequential(args, out: Path) -> dict:
    t0 = time.monotonic()
    with open(out / "sequential-stdout.log", "w") as log:
        status = subprocess.run(_campaign_argv(args, out / "sequential-report.md"), cwd=ROOT, stdout=log,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL).returncode
    return {"status": status, "wall": time.monotonic() - t0, "report": (out / "sequential-stdout.log").read_text()}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m deploy.cluster_demo", description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=40)
    p.add_argument("--workers", type=int, default=3)
    p.add_argument("--kill-after", type=int, help="kill host w2 once this many runs are done (default: half)")
    p.add_argument("--cut-link", action="store_true",
                   help="pull host w2's cable instead of killing it (seen after the worker TTL)")
    p.add_argument("--seed", type=int, default=4000)
    p.add_argument("--steps", type=int, default=60)
    p.add_argument("--out", type=Path, help="keep logs and reports here (default: a temporary folder)")
    args = p.parse_args(argv)
    if os.geteuid() != 0:
        p.error("needs root (network namespaces)")
    args.kill_after = args.runs // 2 if args.kill_after is None else args.kill_after
    if args.workers < 2 or not 0 < args.kill_after < args.runs:
        p.error("--workers at least 2 (w2 is killed), --kill-after between 0 and --runs")
    out = args.out or Path(tempfile.mkdtemp(prefix="qs-cluster-"))
    out.mkdir(parents=True, exist_ok=True)
    load0 = os.getloadavg()[0]
    spread = on_cluster(args, out)
    here = sequential(args, out)
    theirs, ours = verdicts(spread["report"]), verdicts(here["report"])
    lost = args.runs - len(theirs)
    differ = sorted(s for s in ours if theirs.get(s) != ours[s])
    retried = re.findall(r"seed (\d+): lost on (.+); done on (.+)", spread["report"])
    ratio = spread["wall"] / here["wall"]
    seeds = f"{args.seed}..{args.seed + args.runs - 1}"
    print(f"\n{args.runs} runs of {SCENARIO.name} ({args.steps} steps), seeds {seeds}; "
          f"load {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end ({os.cpu_count()} CPUs)")
    print("| measure | figure | target |\n| --- | ---: | ---: |")
    killed = f"one {'cut off' if args.cut_link else 'killed'} at {spread['killed_at'] or 0:.0f} s"
    print(f"| wall, {args.workers} workers ({killed}) | {spread['wall']:.1f} s | |")
    print(f"| wall, one after another | {here['wall']:.1f} s | |")
    print(f"| ratio | {ratio:.2f} | <= 0.6 |")
    print(f"| runs lost | {lost} | 0 |")
    print(f"| runs retried | {len(retried)} | |")
    print(f"| verdicts differing from the sequential run | {len(differ)} | 0 |")
    print(f"| failed runs (cluster; sequential) | {sum(v[1] == 'FAIL' for v in theirs.values())}; "
          f"{sum(v[1] == 'FAIL' for v in ours.values())} | 0 |")
    print(f"| scheduler overhead per run | {spread['overhead'] or 'not printed'} | <= 1 s |")
    print(f"| namespaces and processes left | {len(spread['left'])} | 0 |")
    for seed, where, done in retried:
        print(f"retried: seed {seed}, lost on {where}, done on {done}")
    print(f"logs and reports: {out}")
    ok = (not lost and not differ and not spread["left"] and spread["status"] == 0 and here["status"] == 0
          and spread["killed_at"] is not None)
    print("demo-cluster: " + ("OK" if ok else f"FAILED (differing seeds {differ}, left {spread['left']})"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
