"""What the locked bus's access-control list costs the world's router at start: the time
`zenoh.open` takes for a router with the rules of N slots x T tenancies (world_server/access.py),
against one without rules, on loopback.

    python -m benchmarks.acl_start [--sizes 100 300 1000] [--tenancies 4] [--markdown]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import zenoh

from quietswarm.processes.ports import free_tcp_port
from swarm_contract.keys import Keys
from world_server.access import access_control


def open_time(acl: dict | None) -> float:
    config = zenoh.Config()
    config.insert_json5("mode", '"router"')
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{free_tcp_port()}"]))
    if acl is not None:
        config.insert_json5("access_control", json.dumps(acl))
    started = time.perf_counter()
    session = zenoh.open(config)
    took = time.perf_counter() - started
    session.close()
    return took


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", type=int, nargs="+", default=[100, 300, 1000])
    p.add_argument("--tenancies", type=int, default=4)
    p.add_argument("--markdown", action="store_true")
    a = p.parse_args(argv)
    print("| slots | tenancies | rules | router open | without rules |\n| --: | --: | --: | --: | --: |")
    for n in a.sizes:
        acl = access_control(Keys(), n, a.tenancies)
        with_rules, without = open_time(acl), open_time(None)
        print(f"| {n} | {a.tenancies} | {len(acl['rules']):,} | {with_rules:.3f} s | {without:.3f} s |",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
