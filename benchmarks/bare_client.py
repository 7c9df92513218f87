"""One bare Zenoh client of the bare-floor benchmark (started by benchmarks.bare_floor / memory).

    python -m benchmarks.bare_client --connect tcp/127.0.0.1:PORT --slot K [--prefix bench]

Opens a client session, declares a publisher on ``{prefix}/slot/K/cmd`` and waits until it
matches the router's subscriber, subscribes to ``{prefix}/slot/K/scan``, then says hello on
its command key (seq -1, with its own time.monotonic() stamps: start of main module, imports
done, session open, ready; CLOCK_MONOTONIC is one clock for every process of the machine).
Each scan is msgpack-decoded and answered at once, from the Zenoh callback, with a
command-sized msgpack map echoing the scan's sequence number. Nothing but zenoh and msgpack is
imported (``--import MODULE`` adds one, e.g. numpy, to measure what it costs). It runs until
killed; ``--parent-pid`` asks Linux to SIGKILL it when that process dies. Forked by
benchmarks.bare_fork (as our robots are by quietswarm's spawner), it runs `main` in the child;
``--robot-plumbing`` runs Zenoh as a robot does (one runtime thread, no callback thread).
"""

import time

T_START = time.monotonic()

import argparse  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402
import threading  # noqa: E402


def _die_with_parent(parent_pid: int) -> None:
    import ctypes
    import signal
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)   # PR_SET_PDEATHSIG
    if os.getppid() != parent_pid:
        sys.exit(4)


def parse(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    p.add_argument("--connect", required=True)
    p.add_argument("--slot", type=int, required=True)
    p.add_argument("--prefix", default="bench")
    p.add_argument("--import", dest="imports", action="append", default=[])
    p.add_argument("--parent-pid", type=int)
    p.add_argument("--match-timeout", type=float, default=120.0)
    p.add_argument("--express", action="store_true", help="express publisher (no batching)")
    p.add_argument("--robot-plumbing", action="store_true",
                   help="Zenoh as a robot runs it: one runtime thread, the answer on Zenoh's own "
                        "receiving thread (swarm_runtime.zenoh_threads), shared memory off")
    return p.parse_args(argv)


def main(argv: list[str] | None = None, t_start: float = T_START) -> int:
    a = parse(argv)
    if a.parent_pid is not None:
        _die_with_parent(a.parent_pid)
    for module in a.imports:
        __import__(module)

    import json

    import msgpack
    import zenoh
    t_imported = time.monotonic()
    handler = None
    if a.robot_plumbing:
        from swarm_runtime.zenoh_threads import on_network_thread, use_one_runtime_thread
        use_one_runtime_thread()
        handler = on_network_thread

    config = zenoh.Config()
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", json.dumps([a.connect]))
    if a.robot_plumbing:    # and a robot's config: shared memory off (it wakes an idle client ~30 times a second)
        from swarm_runtime.zenoh_session import STAR_DEFAULTS
        for key, value in STAR_DEFAULTS.items():
            config.insert_json5(key, value)
    delay = 0.05
    while True:     # the router is up before we start, but retry like a robot would
        try:
            session = zenoh.open(config)
            break
        except zenoh.ZError as exc:
            if time.monotonic() - t_start > a.match_timeout:
                print(f"bare_client {a.slot}: cannot open a session: {exc}", file=sys.stderr, flush=True)
                return 4
            time.sleep(delay)
            delay = min(2 * delay, 1.0)
    t_open = time.monotonic()

    slot = a.slot
    held: list = []
    publisher = session.declare_publisher(f"{a.prefix}/slot/{slot}/cmd", express=bool(a.express))
    held.append(publisher)
    matched = threading.Event()
    held.append(publisher.declare_matching_listener(lambda st: matched.set() if st.matching else None))
    if not publisher.matching_status.matching:     # type: ignore[attr-defined]  # the stub says bool: a MatchingStatus
        matched.wait(a.match_timeout)
    pack, unpack, put = msgpack.packb, msgpack.unpackb, publisher.put

    def on_scan(sample) -> None:
        scan = unpack(sample.payload.to_bytes())
        put(pack({"v": 2, "type": "cmd", "slot": slot, "lease": 123456789, "seq": scan["seq"],
                  "step": [0.125, -0.25], "compute_s": 1e-5, "heard_at": 0.0, "sent_at": 0.0}))

    held.append(session.declare_subscriber(f"{a.prefix}/slot/{slot}/scan",
                                           on_scan if handler is None else handler(on_scan)))
    t_ready = time.monotonic()
    put(pack({"slot": slot, "seq": -1, "t_start": t_start, "t_imported": t_imported,
              "t_open": t_open, "t_ready": t_ready, "pid": os.getpid()}))
    while True:
        time.sleep(3600)


if __name__ == "__main__":
    sys.exit(main())
