"""Synthetic records for the tools that read them (replay, export, animation): a swarm drifting
east through a switch line, with joins, a leave, faults, timing entries (latencies, refused
answers), an entry type no reader knows, and optionally a cut-short tail."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from swarm_contract.record import FORMAT, VERSION, RecordWriter

SWITCH_X = 5.0      # followers switch from "blob" to "line" once x >= SWITCH_X


def _trigger(x: float) -> dict:
    return {"kind": "halfplane", "point": [x, 0.0], "normal": [1.0, 0.0], "center": [], "radius": 0.0}


def synthetic_record(path: Path, n: int = 6, steps: int = 40, dt: float = 0.05, seed: int = 0,
                     cut: int = 0, summary: bool = True, walls: bool = True, links_per_robot: int = 3,
                     description: str = "a test run; see https://example.invalid/docs",
                     scans: bool = False, beams: int = 0) -> Path:
    """`scans`: also `scans` and `commands` entries as `--record-scans` writes them (with `beams`
    range-finder readings a scan)."""
    rng = np.random.default_rng(seed)
    start = np.column_stack([rng.uniform(-10, 0, n), rng.uniform(-5, 5, n)])
    leader = n - 1
    arena = [[[-20.0, -12.0], [40.0, -12.0]], [[40.0, -12.0], [40.0, 12.0]],
             [[40.0, 12.0], [-20.0, 12.0]], [[-20.0, 12.0], [-20.0, -12.0]]] if walls else []
    scenario = {"name": "synthetic", "description": description,
                "costs": {"blob": {"kind": "spacing", "d0": 5.0, "d1": 0.0, "beta": 0.0, "direction": []},
                          "line": {"kind": "line", "d0": 0.0, "d1": 3.0, "beta": 0.02, "direction": [1.0, 0.0]}},
                "groups": [{"name": "all", "slots": list(range(n)),
                            "plan": {"initial": "blob", "switches": [[_trigger(SWITCH_X), "line"]]}}]}
    w = RecordWriter(path)
    w.write({"type": "header", "format": FORMAT, "version": VERSION, "scenario": scenario,
             "n_robots": n, "leader": leader, "dim": 2, "dt": dt, "steps": steps, "seed": seed,
             "mode": "realtime", "dmax": 30.0, "dm": 29.1, "robot_diameter": 1.5, "walls": arena,
             "leader_path": [[30.0, 0.0]], "initial_positions": start.tolist(), "started_at": 1.8e9,
             "faults": {}, "record_scans": scans})
    for slot in range(n):
        w.write({"type": "join", "slot": slot, "pid": 1000 + slot, "host": "h", "zid": f"z{slot}",
                 "same_clock": True, "t": 0.01 * slot})
    pos = start.copy()
    for k in range(steps + 1):
        t = 0.1 + k * dt
        before = pos
        if k:
            pos = pos + [0.5, 0.0] + rng.uniform(-0.05, 0.05, pos.shape)
        applied = np.ones(n, bool) if k else np.zeros(n, bool)
        if k:
            applied[int(rng.integers(0, n))] = k % 4 != 0            # now and then a missed command
        if k >= steps // 2:
            applied[2] = False                                  # slot 2 has left
        if k == steps // 2:
            w.write({"type": "fault", "kind": "drop", "step": k, "slot": 1, "channel": "scan", "t": t - 0.001})
            w.write({"type": "leave", "slot": 2, "pid": 1002, "host": "h", "t": t - 0.001,
                     "reason": "liveliness lost"})
        if k == 3:
            w.write({"type": "mystery", "what": "an entry type no reader knows"})
        pairs = sorted({(min(i, j), max(i, j)) for i in range(n)
                        for j in rng.choice(n, size=min(links_per_robot, n), replace=False).tolist() if i != j})
        w.write({"type": "step", "step": k, "t": t, "positions": pos.tolist(),
                 "applied": applied.tolist(), "links": [list(p) for p in pairs]})
        if k:
            latency = [float(0.002 + 0.01 * rng.random()) if a else None for a in applied]
            w.write({"type": "timing", "step": k, "wait_s": 0.04, "late_s": 0.0, "woke_s": 0.0,
                     "slip_s": 0.0, "held_s": 0.0, "stall_s": 0.0, "apply_s": 1e-4, "move_s": 2e-4,
                     "sense_s": 3e-4, "publish_s": 4e-4, "state_s": 5e-5, "record_s": 1e-4,
                     "latency_s": latency, "compute_s": [None if x is None else 1e-4 for x in latency],
                     "refused": [[0, k - 2, 0.003, 0.001, None, None]] if k % 10 == 5 else []})
        if scans:
            _scans_entries(w, k, t, pos, before, applied, pairs, beams)
    if summary:
        w.write({"type": "summary", "reason": "completed", "steps": steps, "leader_reached_end_step": None})
    w.close()
    if cut:
        data = path.read_bytes()
        path.write_bytes(data[:-cut])
    return path


def _scans_entries(w: RecordWriter, k: int, t: float, pos: np.ndarray, before: np.ndarray,
                   applied: np.ndarray, pairs: list, beams: int) -> None:
    """Period k's commands (the motion of the applied slots, answering scan k - 1) and scan k:
    each slot's linked neighbours relative to it, its fix 0.01 off, and `beams` readings."""
    moved = [s for s in range(len(pos)) if applied[s]]
    if moved:
        w.write({"type": "commands", "step": k, "slots": moved, "seq": [k - 1] * len(moved),
                 "step_asked": [(pos[s] - before[s]).tolist() for s in moved],
                 "compute_s": [1e-4] * len(moved), "heard_at": [t - 0.01] * len(moved),
                 "sent_at": [t - 0.009] * len(moved), "arrival_t": [t - 0.005] * len(moved)})
    slots = [s for s in range(len(pos)) if s != 2 or k < 20]
    near = {s: [j for p in pairs for j in p if s in p and j != s] for s in slots}
    entry = {"type": "scans", "step": k, "t": t, "slots": slots,
             "points": [[(pos[j] - pos[s]).tolist() for j in near[s]] for s in slots],
             "fixes": [(pos[s] + 0.01).tolist() for s in slots]}
    if beams:
        entry["ranges"] = [np.full(beams, 30000, "<u2").tobytes() for _ in slots]
        entry["range_max"] = 30.0
    w.write(entry)
