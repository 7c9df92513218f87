"""`make demo-kube` (root): deploy/kubernetes/ under `podman kube play` on this machine.

The overlay (open, or locked with material made for the name `world`) is rendered offline by
`kubectl kustomize`, then as podman can play it (deploy/kube.py: the world's Job as its Pod;
the Service, whose name `world` the Pod's name gives on the podman network, and the
NetworkPolicies, which podman has no way to enforce, left out; the Secrets' files mounted
read-only from a folder, since podman 4.3 crashes on a secret volume). The fleet Deployment's N pods
and the world's pod start on a network of their own; a third of the way in, one robot pod is
deleted and a new pod of the fleet's template (what the Deployment's ReplicaSet would start;
podman has no controller) takes the free slot. The record is copied out of the volume
(`podman volume export`), checked, and must name a distinct host for every robot process; the
fleet's robots must still be up after the run and end with status 0 on SIGTERM. Pods, the
network, the Secrets and the volume are removed at the end, on failure too.

    python -m deploy.kube_demo [--overlay open|locked] [--steps N] [--record PATH]
"""

from __future__ import annotations

import argparse
import io
import os
import tarfile
import tempfile
import time
from pathlib import Path

import yaml

from deploy.kube import dump, for_podman, kube_tree, of_kind, render, secrets_as_host_paths
from deploy.podman import ROOT, build_image, missing_tools, podman
from deploy.records import wait_for_step, world_time
from quietswarm.analysis.invariants import check_record, format_report
from quietswarm.analysis.timing_stats import timing_stats
from swarm_contract.record import read_record

IMAGE = "localhost/quietswarm:demo"
NETWORK = "qs-kube-demo"
VOLUME = "quietswarm-records"
REPLACEMENT = "robot-new"       # the new pod: robot-new-pod-0
LATE_POD = "robot-late-pod-0"   # tools/late-robot.yaml's one pod (--late)


def _world_args(objects: list[dict], steps: int | None) -> None:
    args = of_kind(objects, "Job", "world")[0]["spec"]["template"]["spec"]["containers"][0]["args"]
    if steps is not None:
        args[args.index("--steps") + 1] = str(steps)


def _container_state(name: str) -> dict:
    import json
    return json.loads(podman("inspect", "--format", "{{json .State}}", name).stdout)


class Played:
    """What this demo made in podman, removed by `remove` whatever state it is in."""

    def __init__(self, files: list[Path]):
        self.files = files

    def remove(self) -> list[str]:
        for f in self.files:
            podman("kube", "play", "--down", str(f), check=False, timeout=120)
        for pod in podman("pod", "ps", "--filter", f"network={NETWORK}", "--format", "{{.Name}}",
                          check=False).stdout.split():
            podman("pod", "rm", "--force", pod, check=False)
        podman("network", "rm", "--force", NETWORK, check=False)
        for secret in podman("secret", "ls", "--format", "{{.Name}}", check=False).stdout.split():
            if secret.startswith(("world-material-", "robot-material-")):
                podman("secret", "rm", secret, check=False)
        podman("volume", "rm", "--force", VOLUME, check=False)
        return self.left()

    @staticmethod
    def left() -> list[str]:
        out = [f"pod {p}" for p in podman("pod", "ps", "--format", "{{.Name}}").stdout.split()
               if p == "world" or p.startswith(("robot-pod-", REPLACEMENT))]
        out += [f"network {n}" for n in podman("network", "ls", "--format", "{{.Name}}").stdout.split()
                if n == NETWORK]
        out += [f"secret {s}" for s in podman("secret", "ls", "--format", "{{.Name}}").stdout.split()
                if s.startswith(("world-material-", "robot-material-"))]
        out += [f"volume {v}" for v in podman("volume", "ls", "--format", "{{.Name}}").stdout.split()
                if v == VOLUME]
        return out


def copy_record_out(name: str, dest: Path) -> Path:
    """The record out of the volume, as a cluster's user would take it out of the PVC."""
    with tempfile.TemporaryDirectory(prefix="qs-kube-out-") as tmp:
        tar_path = Path(tmp) / "records.tar"
        podman("volume", "export", VOLUME, "--output", str(tar_path))
        data = tar_path.read_bytes()
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        member = tar.extractfile(name)
        if member is None:
            raise RuntimeError(f"{name}: not in the volume {VOLUME}")
        dest.write_bytes(member.read())
    return dest


def demo(overlay: str, steps: int | None, record: Path, t0: float, late: bool = False) -> dict:
    with kube_tree() as tree, tempfile.TemporaryDirectory(prefix="qs-kube-play-") as tmp:
        objects = render(tree / "overlays" / overlay)
        _world_args(objects, steps)
        n = of_kind(objects, "Deployment", "robot")[0]["spec"]["replicas"]
        played = secrets_as_host_paths(for_podman(objects), Path(tmp) / "secrets")
        if late:
            # docs/deploy.md's recipe: N - 1 fleet replicas and tools/late-robot.yaml
            of_kind(played, "Deployment", "robot")[0]["spec"]["replicas"] = n - 1
            played += [d for d in yaml.safe_load_all((tree / "tools" / "late-robot.yaml").read_text()) if d]
        main = Path(tmp) / "quietswarm.yaml"
        main.write_text(dump(played))
        # The replacement: the fleet's own template, one replica, a new name (a new pod).
        fleet = of_kind(played, "Deployment", "robot")[0]
        fleet_new = {**fleet, "metadata": {**fleet["metadata"], "name": REPLACEMENT},
                     "spec": {**fleet["spec"], "replicas": 1}}
        extra = Path(tmp) / "replacement.yaml"
        extra.write_text(dump([fleet_new]))
        run = Played([main, extra])
        try:
            if run.left():
                raise RuntimeError(f"left over from an earlier run: {', '.join(run.left())}")
            podman("network", "create", NETWORK)
            podman("kube", "play", "--network", NETWORK, str(main), timeout=300)
            print(f"played {overlay}: the world's pod and {n} robot pods at {time.monotonic() - t0:.1f} s", flush=True)
            mount = Path(podman("volume", "inspect", "--format", "{{.Mountpoint}}", VOLUME).stdout.strip())
            live = mount / "world.qsrec"

            def world_gone() -> str | None:
                state = _container_state("world-world")
                return None if state["Running"] or state["Status"] in ("created", "configured") else \
                    f"the world's container ended (status {state['ExitCode']})"
            wait_for_step(live, 1, 180, world_gone)
            total = int(read_record(live).header["steps"])
            wait_for_step(live, total // 3, 180, world_gone)
            victim = "robot-pod-1"
            podman("pod", "rm", "--force", "--time", "0", victim)
            deleted_at = world_time(live)
            podman("kube", "play", "--network", NETWORK, str(extra), timeout=120)
            print(f"deleted pod {victim} at step >= {total // 3}; played {REPLACEMENT}-pod-0", flush=True)
            status = int(podman("wait", "world-world", timeout=60 + 3 * total).stdout.strip())
            if status != 0:
                logs = podman("logs", "world-world").stderr[-800:]
                raise RuntimeError(f"the world ended with status {status}: {logs}")
            fleet_pods = [f"robot-pod-{i}" for i in range(n - late) if f"robot-pod-{i}" != victim]
            fleet_pods += [f"{REPLACEMENT}-pod-0"] + ([LATE_POD] if late else [])
            still_up = [p for p in fleet_pods if _container_state(f"{p}-robot")["Running"]]
            for p in fleet_pods:
                podman("pod", "stop", "--time", "10", p)
            statuses = {p: _container_state(f"{p}-robot")["ExitCode"] for p in fleet_pods}
            copy_record_out("world.qsrec", record)
        finally:
            left = run.remove()
    rec = read_record(record)
    report = check_record(rec)
    print(format_report(report))
    joins = rec.joins
    processes = {(j["host"], j["pid"]) for j in joins}
    hosts = {j["host"] for j in joins}
    leaves = [e for e in rec.events.get("leave", []) if e.get("host") == victim]
    new = [j for j in joins if j["host"] == f"{REPLACEMENT}-pod-0"]
    stats = timing_stats(rec)
    out = {"ok": report.ok, "robots": n, "joins": len(joins), "processes": len(processes), "hosts": len(hosts),
           "world_host": rec.header.get("world_host"), "bus": rec.header.get("bus"),
           "victim_slot": leaves[0]["slot"] if leaves else None,
           "replacement_slot": new[0]["slot"] if new else None,
           "vacant_s": (float(new[0]["t"]) - float(leaves[0]["t"])) if new and leaves else None,
           "deleted_at": deleted_at, "applied_share": stats["applied_share"],
           "still_up_after_run": len(still_up), "fleet": len(fleet_pods),
           "fleet_statuses": sorted(set(statuses.values())), "left": left,
           **(_late_measures(rec) if late else {})}
    problems = []
    if not report.ok:
        problems.append("the record failed swarm check")
    if len(hosts) != len(processes) or len(hosts) != n + 1:
        problems.append(f"{len(processes)} robot processes on {len(hosts)} hosts (want {n + 1} distinct)")
    if out["replacement_slot"] is None or out["replacement_slot"] != out["victim_slot"]:
        problems.append(f"the new pod took slot {out['replacement_slot']}, the deleted one held {out['victim_slot']}")
    if still_up != fleet_pods:
        problems.append(f"fleet pods not up after the run: {sorted(set(fleet_pods) - set(still_up))}")
    if out["fleet_statuses"] != [0]:
        problems.append(f"fleet robots ended with statuses {statuses}")
    if overlay == "locked" and out["bus"] != "locked":
        problems.append(f"the header says bus {out['bus']}")
    if left:
        problems.append(f"left behind: {', '.join(left)}")
    out["problems"] = problems
    return out


def _late_measures(rec) -> dict:
    """The late robot's slot against the others: its join after the first, the share of its
    periods it missed (no command, or one as late as its period), the others'."""
    from quietswarm.analysis.timing_stats import timing_series
    joined = [j for j in rec.joins if j["host"] == LATE_POD]
    if not joined:
        return {"late_slot": None}
    slot = int(joined[0]["slot"])
    s = timing_series(rec)
    held, miss = s["held"], s["miss"]
    others = [k for k in range(rec.n_robots) if k != slot]
    return {"late_slot": slot,
            "late_join_after_first_s": float(joined[0]["t"]) - min(float(j["t"]) for j in rec.joins),
            "late_applied": 1 - miss[:, slot].sum() / max(1, held[:, slot].sum()),
            "others_applied": 1 - miss[:, others].sum() / max(1, held[:, others].sum())}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m deploy.kube_demo", description=__doc__.splitlines()[0])
    p.add_argument("--overlay", choices=("open", "locked"), default="open")
    p.add_argument("--steps", type=int, help="override the world's --steps (default: the base's)")
    p.add_argument("--record", type=Path, help="where the record is copied out to (default runs/kube-OVERLAY.qsrec)")
    p.add_argument("--no-build", action="store_true", help=f"use {IMAGE} as it is")
    p.add_argument("--late", action="store_true",
                   help="N - 1 fleet robots and tools/late-robot.yaml's robot at its CPU limit (open bus)")
    args = p.parse_args(argv)
    if args.late and args.overlay != "open":
        p.error("--late: the late robot's manifest is for the open bus")
    missing = [t for t in missing_tools() if t != "podman-compose"]
    if missing:
        print(f"kube_demo: missing {', '.join(missing)} (make deploy-setup, as root)")
        return 2
    os.environ["CONTAINERS_CONF"] = str(ROOT / "deploy" / "containers.conf")
    record = args.record or ROOT / "runs" / f"kube-{args.overlay}.qsrec"
    record.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    if not args.no_build:
        print(f"image {IMAGE}: built in {build_image(IMAGE):.1f} s", flush=True)
    out = demo(args.overlay, args.steps, record, t0, args.late)
    share = out["applied_share"]
    print(f"{args.overlay} overlay (bus {out['bus']}): {out['robots']} robots, "
          f"{out['joins']} joins by {out['processes']} processes on {out['hosts']} distinct hosts "
          f"(world on {out['world_host']}); applied in their own period "
          f"{'-' if share is None else f'{100 * share:.2f} %'}")
    print(f"deleted robot-pod-1 held slot {out['victim_slot']}; {REPLACEMENT}-pod-0 took slot "
          f"{out['replacement_slot']}, vacant {out['vacant_s'] or float('nan'):.2f} s; "
          f"{out['still_up_after_run']} of {out['fleet']} fleet pods still up after the run, "
          f"statuses on SIGTERM {out['fleet_statuses']}; left behind: {', '.join(out['left']) or 'nothing'}")
    if args.late:
        nan = float("nan")
        print(f"late robot ({LATE_POD}, tools/late-robot.yaml): slot {out['late_slot']}, joined "
              f"{out.get('late_join_after_first_s', nan):.1f} s after the first; applied in period "
              f"{100 * out.get('late_applied', nan):.2f} %, the others {100 * out.get('others_applied', nan):.2f} %")
    load = open("/proc/loadavg").read().split()[0]
    print(f"record {record}; {time.monotonic() - t0:.1f} s in all; load average {load}")
    for problem in out["problems"]:
        print(f"kube_demo: {problem}")
    return 1 if out["problems"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
