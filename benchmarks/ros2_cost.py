"""What `swarm ros2` spends encoding one period's four messages (quietswarm/ros2/messages.py).

    python -m benchmarks.ros2_cost                   # 10, 300 and 1,000 robots
    python -m benchmarks.ros2_cost --robots 300 --repeat 50

In process, no bus: random positions in a 2-D box, about 8 links a robot, two modes. Each
figure is the median over --repeat calls after a warm-up call (rosbags generates its
serialisers on first use), with the payload's size. The machine's load is printed beside them.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from quietswarm.ros2.messages import CLOCK, MARKERS, POSES, TF, Arena, Period, Ros2Messages


def period_of(n: int, rng: np.random.Generator) -> tuple[Arena, Period]:
    arena = Arena(n=n, leader=n - 1, dt_s=0.04, robot_diameter=1.5,
                  walls=np.array([[[0, 0], [100, 0]], [[100, 0], [100, 50]]], float),
                  waypoints=rng.uniform(0, 100, (5, 2)), costs=("amorphous", "line_east"))
    pairs = rng.integers(0, n, (4 * n, 2))
    pairs = np.unique(np.sort(pairs[pairs[:, 0] != pairs[:, 1]], axis=1), axis=0)
    return arena, Period(step=100, positions=rng.uniform(0, 100, (n, 2)).astype(np.float32),
                         links=pairs.astype(np.uint16), modes=rng.integers(0, 2, n).astype(np.uint8))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, nargs="*", default=[10, 300, 1000])
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args()
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{'robots':>7} {'links':>6} " + " ".join(f"{t + ' ms':>16} {'bytes':>8}" for t in (POSES, MARKERS, TF))
          + f" {'all ms':>8}")
    for n in args.robots:
        arena, period = period_of(n, np.random.default_rng(n))
        messages = Ros2Messages(arena)
        messages.all(period, 0)                     # warm-up: rosbags generates its code
        row, total = [], []
        for _ in range(args.repeat):
            start = time.perf_counter()
            messages.all(period, 4_000_000_000)
            total.append(time.perf_counter() - start)
        for build in (messages.pose_array, messages.marker_array, messages.tf):
            times = []
            for _ in range(args.repeat):
                start = time.perf_counter()
                payload = build(period, 4_000_000_000)
                times.append(time.perf_counter() - start)
            row.append(f"{1e3 * statistics.median(times):16.2f} {len(payload):8d}")
        assert messages.clock(0)
        print(f"{n:7d} {len(period.links):6d} " + " ".join(row) + f" {1e3 * statistics.median(total):8.2f}")
    print(f"({CLOCK} is 12 bytes)")


if __name__ == "__main__":
    main()
