"""What the replay page and the exports cost at scale: bytes per robot-step, and how long they
take to write, on a record of the in-process reference run (quietswarm.simulate: the world's
own sensing and motion, the robots' own steering, so links change as in a real run).

    python -m benchmarks.replay_size                         # 1,000 robots x 1,000 steps
    python -m benchmarks.replay_size --robots 300 --steps 300

The record is written as the world writes it (header, steps), without timing entries: the
page's latency bytes are then all "no command" and compress to nearly nothing, so the figure
printed adds the latency bytes of a real record's (measured on the corridor's, per robot-step).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parent.parent


def make_record(n: int, steps: int, path: Path) -> float:
    from quietswarm.simulation import simulate
    from swarm_contract.record import RecordWriter
    from swarm_contract.scenario import load_scenario
    from world_server.record_header import record_header
    scenario = load_scenario(ROOT / "scenarios" / "scale.toml", robots=n, steps=steps)
    started = time.perf_counter()
    result = simulate(scenario)
    spent = time.perf_counter() - started
    w = RecordWriter(path)
    w.write({**record_header(scenario, result.positions[0], os.getpid(), "lockstep", 0.0), "faults": {}})
    for k, (pos, pairs) in enumerate(zip(result.positions, result.pairs)):
        w.write({"type": "step", "step": k, "t": k * scenario.run.dt_s, "positions": pos.tolist(),
                 "applied": [k > 0] * n, "links": pairs.tolist()})
    w.close()
    return spent


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--robots", type=int, default=1000)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--keep", type=Path, help="keep the record and the page here")
    a = p.parse_args(argv)
    from quietswarm.analysis.export import export_record
    from quietswarm.analysis.run_data import load_record
    from quietswarm.web.replay import write_replay
    with tempfile.TemporaryDirectory() as tmp:
        where = a.keep or Path(tmp)
        where.mkdir(parents=True, exist_ok=True)
        record = where / f"sim{a.robots}x{a.steps}.qsrec"
        sim_s = make_record(a.robots, a.steps, record)
        run = load_record(record)
        cells = len(run.step) * run.n_robots
        links = int(run.link_counts.sum())
        print(f"record: {a.robots} robots x {len(run.step)} steps, {links / len(run.step):.0f} links a "
              f"step on average, {record.stat().st_size / 1e6:.1f} MB ({record.stat().st_size / cells:.1f} "
              f"bytes per robot-step); simulated in {sim_s:.0f} s")
        started = time.perf_counter()
        page = write_replay(record, where / "replay.html")
        print(f"replay page: {page.bytes / 1e6:.2f} MB, {page.bytes_per_robot_step:.2f} bytes per robot-step, "
              f"written in {time.perf_counter() - started:.1f} s")
        for fmt in ("parquet", "csv"):
            started = time.perf_counter()
            paths = export_record(record, where / f"export-{fmt}", fmt)
            size = sum(p.stat().st_size for p in paths)
            print(f"export {fmt}: {size / 1e6:.1f} MB ({size / cells:.2f} bytes per robot-step), "
                  f"{time.perf_counter() - started:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
