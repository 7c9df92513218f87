"""The locked bus's availability under attack (issue 25): a real `swarm world --secure` and real
robot processes over TLS on loopback, attacked as a stranger holding `robot.json5` (or nothing)
would. Each attack gets a world of its own (scenarios/open_field.toml, 6 robots):

- flood: joins as fast as the world answers, never taking a slot; half the robots start during
  it, half at its end: when does the run start, counted from the flood's end;
- idle: 200 TCP connections to the TLS port that never say hello (replaced only when closed, or
  every `--recycle-s`): newcomer sessions opened during it, the run's start, and how soon after
  the connections close a session opens again;
- oversized: joins of 16 to 128 MiB at up to 300 MiB/s during a run: the world's memory
  (VmRSS) before and at its highest, and the commands applied.

    python -m benchmarks.locked_availability [--seconds 60] [--attacks flood idle oversized]
"""

from __future__ import annotations

import argparse
import random
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from benchmarks.common import ROOT, load_note
from quietswarm.processes.ports import free_tcp_port
from quietswarm.security.material import write_material
from swarm_contract import secure_dir as sd
from swarm_contract.keys import Keys
from swarm_contract.record import read_record
from swarm_contract.wire import JoinRequest, Welcome, decode_reply, encode_join_request
from swarm_runtime.zenoh_session import ZenohArgs, close_session, open_session, reachable

SCENARIO = ROOT / "scenarios" / "open_field.toml"
ROBOTS = 6
SWARM = [sys.executable, "-m", "quietswarm.cli"]


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmRSS")) / 1024


def steps_of(record: Path) -> int:
    try:
        return len(read_record(record).steps)
    except Exception:       # not there yet, or its header not written yet
        return 0


class Run:
    """A secure world and its robots, in one folder."""

    def __init__(self, folder: Path, steps: int, dt: float = 0.1):
        self.material = folder / "material"
        write_material(self.material)
        self.endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
        self.record = folder / "run.qsrec"
        self.procs: list[subprocess.Popen] = []
        # the world waits for its robots longer than any attack here lasts (60 s by default)
        scenario = folder / SCENARIO.name
        scenario.write_text(SCENARIO.read_text().replace("[run]\n", "[run]\njoin_timeout_s = 300.0\n", 1))
        self.world = self._start(["world", str(scenario), "--secure", str(self.material), "--listen",
                                  self.endpoint, "--record", str(self.record), "--steps", str(steps),
                                  "--dt", str(dt), "--quiet"])
        deadline = time.monotonic() + 30
        while not reachable(self.endpoint) and time.monotonic() < deadline:
            time.sleep(0.1)

    def _start(self, args: list[str]) -> subprocess.Popen:
        proc = subprocess.Popen([*SWARM, *args], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                stdin=subprocess.DEVNULL)
        self.procs.append(proc)
        return proc

    def robots(self, count: int) -> None:
        for _ in range(count):
            self._start(["robot", "--secure", str(self.material), "--connect", self.endpoint, "--join-timeout", "90"])

    def newcomer(self):
        return open_session(ZenohArgs("client", (self.endpoint,), (), str(self.material / sd.ROBOT_CONFIG)))

    def started_within(self, timeout_s: float) -> float | None:
        """Seconds until the run's first step is recorded, or None."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            if steps_of(self.record) > 0:
                return time.monotonic() - t0
            time.sleep(0.1)
        return None

    def close(self) -> None:
        alive = [p for p in self.procs if p.poll() is None]
        for proc in alive:
            proc.terminate()
        deadline = time.monotonic() + 10      # one deadline for all of them
        for proc in alive:
            try:
                proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()


def _flood(run: Run, stop: threading.Event, asked: dict) -> None:
    session, keys = run.newcomer(), Keys()
    request = encode_join_request(JoinRequest(pid=2, host="flood", zid=str(session.info.zid())))
    while not stop.is_set():
        for reply in session.get(keys.join, payload=request, timeout=2.0):
            if reply.ok is not None:
                answer = decode_reply(reply.ok.payload.to_bytes())
                kind = "welcomes" if isinstance(answer, Welcome) else "retries" if answer.retry else "refusals"
                asked[kind] = asked.get(kind, 0) + 1
    close_session(session, 2.0)


def flood(folder: Path, seconds: float) -> dict:
    run = Run(folder, steps=50)
    try:
        stop, asked = threading.Event(), dict[str, int]()
        threads = [threading.Thread(target=_flood, args=(run, stop, asked), daemon=True) for _ in range(2)]
        for t in threads:
            t.start()
        time.sleep(seconds / 2)
        run.robots(ROBOTS // 2)
        time.sleep(seconds / 2)
        stop.set()
        for t in threads:
            t.join(5)
        run.robots(ROBOTS - ROBOTS // 2)
        return {"attack": "flood", "seconds": seconds, **asked, "run_started_after_end_s": run.started_within(60)}
    finally:
        run.close()


def _idle(port: int, count: int, stop: threading.Event, recycle_s: float | None) -> None:
    socks: dict[socket.socket, float] = {}
    while not stop.is_set():
        for s, born in list(socks.items()):
            try:
                gone = s.recv(1, socket.MSG_DONTWAIT | socket.MSG_PEEK) == b""
            except BlockingIOError:
                gone = False
            except OSError:
                gone = True
            if gone or (recycle_s is not None and time.monotonic() - born > recycle_s):
                s.close()
                del socks[s]
        while len(socks) < count and not stop.is_set():
            try:
                socks[socket.create_connection(("127.0.0.1", port), timeout=2)] = time.monotonic()
            except OSError:
                time.sleep(0.01)
        time.sleep(0.05)
    for s in socks:
        s.close()


def idle(folder: Path, seconds: float, count: int = 200, recycle_s: float | None = None) -> dict:
    run = Run(folder, steps=int((seconds + 120) / 0.1))     # still running when the attack ends
    try:
        stop = threading.Event()
        port = int(run.endpoint.rsplit(":", 1)[1])
        attacker = threading.Thread(target=_idle, args=(port, count, stop, recycle_s), daemon=True)
        attacker.start()
        t_attack = time.monotonic()
        time.sleep(min(12.0, seconds / 3))      # past Zenoh's default 10 s handshake timeout
        opens: list[float | None] = []
        for _ in range(10):
            t0 = time.monotonic()
            try:
                close_session(run.newcomer(), 2.0)
                opens.append(time.monotonic() - t0)
            except ConnectionError:
                opens.append(None)
        run.robots(ROBOTS)
        started = run.started_within(max(1.0, seconds - (time.monotonic() - t_attack)))
        time.sleep(max(0.0, seconds - (time.monotonic() - t_attack)))
        stop.set()
        attacker.join(10)
        t_end = time.monotonic()
        recovered = None
        while time.monotonic() - t_end < 60:
            try:
                close_session(run.newcomer(), 2.0)
                recovered = time.monotonic() - t_end
                break
            except ConnectionError:
                pass
        done = [o for o in opens if o is not None]
        return {"attack": f"idle {count}" + (f" recycled every {recycle_s:g} s" if recycle_s else ""),
                "seconds": seconds, "opened": f"{len(done)} of {len(opens)}",
                "open_max_s": max(done) if done else None, "run_started_s": started,
                "recovered_after_end_s": recovered}
    finally:
        run.close()


def oversized(folder: Path, seconds: float, rate_mib_s: float = 300.0, seed: int = 25) -> dict:
    steps = int((seconds + 40) / 0.1)
    run = Run(folder, steps=steps)
    try:
        run.robots(ROBOTS)
        if run.started_within(60) is None:
            raise RuntimeError("the run did not start")
        time.sleep(3.0)
        before = rss_mb(run.world.pid)
        peak, sent = [before], [0]
        t0 = time.monotonic()

        def send(seed: int) -> None:      # one attacker session; two of them reach the rate
            session, keys, rng = run.newcomer(), Keys(), random.Random(seed)
            while time.monotonic() - t0 < seconds:
                size = rng.randint(16, 128) << 20
                list(session.get(keys.join, payload=b"\x00" * size, timeout=0.2))
                sent[0] += size
                peak[0] = max(peak[0], rss_mb(run.world.pid))
                ahead = sent[0] / (rate_mib_s * 2**20) - (time.monotonic() - t0)
                if ahead > 0:
                    time.sleep(ahead)
            close_session(session, 2.0)
        senders = [threading.Thread(target=send, args=(seed + i,)) for i in range(2)]
        for t in senders:
            t.start()
        for t in senders:
            t.join()
        elapsed = time.monotonic() - t0
        after = rss_mb(run.world.pid)
        run.world.wait(steps * 0.1 * 3 + 60)
        from quietswarm.analysis.timing_stats import timing_stats
        stats = timing_stats(read_record(run.record))
        return {"attack": "oversized joins", "seconds": round(elapsed, 1),
                "sent_mib_s": round(sent[0] / 2**20 / elapsed), "rss_before_mb": round(before),
                "rss_peak_mb": round(peak[0]), "rss_after_mb": round(after),
                "applied_share": stats["applied_share"], "stretched": stats["stretch"]["periods"]}
    finally:
        run.close()


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--attacks", nargs="+", default=["flood", "idle", "oversized"],
                   choices=["flood", "idle", "idle-recycled", "oversized"])
    a = p.parse_args(argv)
    print(load_note(), file=sys.stderr)
    with tempfile.TemporaryDirectory() as tmp:
        for i, attack in enumerate(a.attacks):
            folder = Path(tmp) / str(i)
            folder.mkdir()
            if attack == "flood":
                row = flood(folder, a.seconds)
            elif attack == "idle":
                row = idle(folder, a.seconds)
            elif attack == "idle-recycled":
                row = idle(folder, a.seconds, recycle_s=12.0)
            else:
                row = oversized(folder, min(a.seconds, 30.0))
            print(row, flush=True)
    print(load_note(), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
