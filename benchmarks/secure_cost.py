"""What the locked bus costs: the real swarm (scenarios/scale.toml) on the open bus and with
`--secure` (TLS, a credential per slot, Zenoh's access control in the world's router), in
pairs run back to back, so that each ratio comes from runs minutes apart.

Per (N, Δt): commands applied in their own period, scan-to-command latency p50 / p99, joins
first to last (a locked robot opens two sessions, the newcomer's and its slot's), and when
step 0 was recorded after the world opened.

    python -m benchmarks.secure_cost [--sizes 100 200] [--periods-ms 100] [--steps 300] [--markdown]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from benchmarks.swarm_scale import STEPS, _ms, _pct, _s, run_one

HEADER = ("| N | Δt | bus | applied in own period | latency p50 | p99 | joins (first to last) | "
          "step 0 after | p99 locked / open |\n| --: | --: | --- | --: | --: | --: | --: | --: | --: |")


def pair(n: int, period_ms: int, steps: int, folder: Path) -> list[dict]:
    plain = run_one(n, period_ms, steps, folder / f"open-{n}.qsrec")
    locked = run_one(n, period_ms, steps, folder / f"locked-{n}.qsrec", "--secure")
    return [{**plain, "bus": "open"}, {**locked, "bus": "locked", "vs": plain["latency_p99_ms"]}]


def format_row(r: dict) -> str:
    ratio = (f"{r['latency_p99_ms'] / r['vs']:.2f}" if r.get("vs") and r["latency_p99_ms"] else "-")
    return (f"| {r['n']} | {r['period_ms']} ms | {r['bus']} | {_pct(r['applied_share'])} | "
            f"{_ms(r['latency_p50_ms'])} | {_ms(r['latency_p99_ms'])} | {_s(r['join_s'])} | "
            f"{_s(r['start_s'])} | {ratio} |")


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", type=int, nargs="+", default=[100, 200])
    p.add_argument("--periods-ms", type=int, nargs="+", default=[100])
    p.add_argument("--steps", type=int, default=STEPS)
    p.add_argument("--markdown", action="store_true")
    a = p.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for period in a.periods_ms:
            for n in a.sizes:
                for row in pair(n, period, a.steps, Path(tmp)):
                    rows.append(row)
                    print(format_row(row), file=sys.stderr, flush=True)
    print(HEADER)
    for row in rows:
        print(format_row(row))
    return 0


if __name__ == "__main__":
    sys.exit(main())
