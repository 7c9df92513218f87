"""The star of the bare-floor benchmark: the router session of the benchmark's own process
(``Router``) and the bare client processes that answer it (``Fleet``). Split from
``benchmarks.bare_floor``, which drives them period by period.
"""

from __future__ import annotations

import math
import os
import threading
import time

from benchmarks.common import PYTHON, cpu_seconds, sleep_until, zenoh_config
from benchmarks.procs import ProcessGroup

PREFIX = "bench"
NAN = math.nan


class Router:
    """The router session of this process, its command subscriber, and the answer book-keeping."""

    def __init__(self, port: int, express: bool = False, handler: str = "callback"):
        import msgpack
        import zenoh
        self.zenoh = zenoh
        self.endpoint = f"tcp/127.0.0.1:{port}"
        self.express = express
        self.handler = handler
        self._unpack = msgpack.unpackb
        config = zenoh_config("router", listen=[self.endpoint])
        # as the world's router does (world_server.world.router_sessions): Zenoh takes 1,000 by default
        config.insert_json5("transport/unicast/max_sessions", "5000")
        self.session = zenoh.open(config)
        self._lock = threading.Lock()
        self.hello: dict[int, tuple[float, dict]] = {}
        self.arrivals: list[list[float]] | None = None   # [seq - base][slot] -> arrival time
        self.base = 0
        self.duplicates = 0
        self.stray = 0
        key = f"{PREFIX}/slot/*/cmd"
        if handler == "callback":
            self._fifo = None
            self._held: list = [self.session.declare_subscriber(key, self._on_cmd)]
        else:
            # Answers queue in Zenoh (no Python, no GIL, on arrival); poll() drains them. Their
            # arrival time is the router's own reception timestamp (HLC, wall clock), mapped
            # onto time.monotonic() with the offset between the two clocks.
            self._fifo = self.session.declare_subscriber(key, zenoh.handlers.FifoChannel(1 << 16))
            self._held = [self._fifo]
            self._wall_minus_mono = time.time() - time.monotonic()

    def poll(self) -> int:
        """Drain queued answers (fifo handler); returns how many. No-op for the callback one."""
        if self._fifo is None:
            return 0
        count = 0
        recv, offset = self._fifo.try_recv, self._wall_minus_mono
        while True:
            sample = recv()
            if sample is None:
                return count
            ts = sample.timestamp
            t = ts.get_time().timestamp() - offset if ts is not None else time.monotonic()
            self._on_cmd(sample, t)
            count += 1

    def _on_cmd(self, sample, t: float | None = None) -> None:
        if t is None:
            t = time.monotonic()
        try:
            msg = self._unpack(sample.payload.to_bytes())
            seq, slot = msg["seq"], msg["slot"]
        except Exception:
            self.stray += 1
            return
        if seq < 0:
            with self._lock:
                self.hello.setdefault(slot, (t, msg))
            return
        book = self.arrivals
        i = seq - self.base
        if book is None or not 0 <= i < len(book) or not 0 <= slot < len(book[i]):
            self.stray += 1
            return
        row = book[i]
        if row[slot] == row[slot]:      # not nan: already there
            self.duplicates += 1
        else:
            row[slot] = t

    def close(self) -> None:
        self._held.clear()
        # session.close() can block on a router with many dead links: do it on a daemon thread.
        t = threading.Thread(target=self.session.close, daemon=True)
        t.start()
        t.join(timeout=5.0)


class Fleet:
    """N publishers (one per slot) with matching listeners, and the N client processes."""

    def __init__(self, router: Router, n: int, group: ProcessGroup, express: bool):
        self.router, self.n, self.group = router, n, group
        s = router.session
        self.pubs = [s.declare_publisher(f"{PREFIX}/slot/{k}/scan", express=express) for k in range(n)]
        self.matched_at = [NAN] * n
        self.listeners = [pub.declare_matching_listener(self._listener(k)) for k, pub in enumerate(self.pubs)]
        self.procs: list = []
        self.spawned_at = [NAN] * n

    def _listener(self, k: int):
        def on_status(status) -> None:
            if status.matching and self.matched_at[k] != self.matched_at[k]:
                self.matched_at[k] = time.monotonic()
        return on_status

    def spawn(self, rate: float, express: bool, nice: int = 0, env: dict[str, str] | None = None,
              imports: tuple[str, ...] = (), forked: bool = True) -> tuple[float, float]:
        """Start the N clients: forked from benchmarks.bare_fork as our robots are from the
        spawner, with a robot's Zenoh plumbing (`forked`, the default), or each its own
        interpreter (fork+exec; also where a niceness, an environment or imports are asked)."""
        if forked and not (nice or env or imports):
            return self._fork_all(rate, express)
        argv = ["nice", "-n", str(nice)] if nice else []
        argv += [PYTHON, "-m", "benchmarks.bare_client", "--connect", self.router.endpoint,
                 "--prefix", PREFIX, "--parent-pid", str(self.group.parent_pid)]
        if express:
            argv.append("--express")
        for module in imports:
            argv += ["--import", module]
        t0 = time.monotonic()
        for k in range(self.n):
            if rate > 0:
                sleep_until(t0 + k / rate)
            self.spawned_at[k] = time.monotonic()
            self.procs.append(self.group.spawn([*argv, "--slot", str(k)], env=env))
        return t0, time.monotonic() - t0

    def _fork_all(self, rate: float, express: bool) -> tuple[float, float]:
        import json
        from benchmarks.procs import _Grandchild
        forker = self.group.spawn_piped([PYTHON, "-m", "benchmarks.bare_fork", str(os.getpid())])
        assert forker.stdin is not None and forker.stdout is not None
        argv = ["--connect", self.router.endpoint, "--prefix", PREFIX, "--robot-plumbing"]
        if express:
            argv.append("--express")
        t0 = time.monotonic()
        for k in range(self.n):
            if rate > 0:
                sleep_until(t0 + k / rate)
            self.spawned_at[k] = time.monotonic()
            forker.stdin.write(json.dumps([*argv, "--slot", str(k)]) + "\n")
            forker.stdin.flush()
            line = forker.stdout.readline()
            if not line:
                raise RuntimeError(f"benchmarks.bare_fork died; log {self.group.log_path}:\n{self.group.log_tail()}")
            self.procs.append(_Grandchild(json.loads(line)["pid"]))
        return t0, time.monotonic() - t0

    def joined_at(self, k: int) -> float:
        hello = self.router.hello.get(k)
        m = self.matched_at[k]
        if hello is None or m != m:
            return NAN
        return max(m, hello[0])

    def wait_joined(self, timeout_s: float) -> int:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.router.poll()
            done = sum(1 for k in range(self.n) if self.joined_at(k) == self.joined_at(k))
            if done == self.n:
                return done
            dead = [p for p in self.procs if p.poll() is not None]
            if dead:
                raise RuntimeError(f"{len(dead)} clients exited early (rc {dead[0].returncode}); "
                                   f"log {self.group.log_path}:\n{self.group.log_tail()}")
            time.sleep(0.05)
            self.router.poll()
        return sum(1 for k in range(self.n) if self.joined_at(k) == self.joined_at(k))

    def clients_cpu(self) -> float:
        total = 0.0
        for p in self.procs:
            try:
                total += cpu_seconds(p.pid)
            except OSError:
                pass
        return total

    def teardown(self, timeout_s: float = 30.0) -> float:
        t = time.monotonic()
        self.group.kill()
        self.procs = []
        deadline = time.monotonic() + timeout_s
        # (zenoh's stub says matching_status is a bool: it is a MatchingStatus)
        while (any(p.matching_status.matching for p in self.pubs)  # type: ignore[attr-defined]
               and time.monotonic() < deadline):
            time.sleep(0.02)
        gone = time.monotonic() - t
        self.listeners.clear()
        for pub in self.pubs:
            try:
                pub.undeclare()
            except Exception:
                pass
        self.pubs = []
        return gone


def _payloads(n: int, points: int, seed: int = 1):
    """Per slot, fixed scan points (lists of floats) so each period only re-encodes."""
    import random
    rnd = random.Random(seed)
    pts = [[[rnd.uniform(-30, 30), rnd.uniform(-30, 30)] for _ in range(points)] for _ in range(n)]
    fixes = [[rnd.uniform(0, 100), rnd.uniform(0, 100)] for _ in range(n)]
    return pts, fixes
