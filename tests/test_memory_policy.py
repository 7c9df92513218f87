"""world_server.memory_policy: with freed memory kept, a tick's scratch arrays stop faulting pages in; with
the set-up frozen, collections leave it alone. Measured in fresh processes (both settings are
process-wide)."""

from __future__ import annotations

import platform
import subprocess
import sys

import pytest

PROGRAM = """
import resource, sys
import numpy as np
from world_server.memory_policy import keep_freed_memory
from world_server.sensing import SensorModel, sense
if sys.argv[1] == "keep":
    assert keep_freed_memory()
# 1,024 robots at the paper's density (one per 6 x 6), the paper's sensor
rng = np.random.default_rng(1)
grid = np.stack(np.meshgrid(np.arange(32.0), np.arange(32.0)), axis=-1).reshape(-1, 2) * 6.0
x = grid + rng.uniform(-2.0, 2.0, grid.shape)
model = SensorModel(30.0, 0.9, 12.0, 1.5, "cone")
for _ in range(3):
    sense(x, model, rng)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(10):
    sense(x, model, rng)
print((resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 10)
"""


def faults_per_tick(mode: str) -> float:
    done = subprocess.run([sys.executable, "-c", PROGRAM, mode], capture_output=True, text=True,
                          timeout=60, check=True)
    return float(done.stdout)


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="the setting is glibc's")
def test_kept_memory_is_reused_without_page_faults():
    default, kept = faults_per_tick("default"), faults_per_tick("keep")
    assert default > 300          # ~1,400 pages of 4 KB faulted back in, every tick
    assert kept < 10, (default, kept)


def test_freezing_the_setup_leaves_only_the_runs_objects_to_collect():
    program = """
import gc
from world_server.memory_policy import freeze_setup_objects
setup = [[i] for i in range(50_000)]      # lives as long as the run, like a session's tables
freeze_setup_objects()
print(gc.get_freeze_count(), len(gc.get_objects()))
"""
    done = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True,
                          timeout=60, check=True)
    frozen, left = map(int, done.stdout.split())
    assert frozen > 50_000 and left < 1_000, (frozen, left)
