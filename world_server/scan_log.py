"""What each robot sensed and asked for, in the record (`--record-scans`): after step k, a
`commands` entry (the commands accepted for period k, answering scans before k: the step asked,
its scan, the robot's own times, its arrival) and a `scans` entry (scan k as it was put on the
bus: points, fix, beams).

Off by default: a record without these entries reads as before (readers skip types they do not
know). The scans are taken on the loop's thread as they go out; commands arrive on Zenoh's
threads and wait on a queue until the loop writes the period (docs/record-format.md).
"""

from __future__ import annotations

import queue

from world_server.ground_truth import Observation


class ScanLog:
    def __init__(self, enabled: bool, t_start: float, range_max: float | None = None):
        self.enabled = enabled
        self.t_start = t_start          # the world clock's zero (monotonic): arrivals go on it
        self.range_max = range_max      # the beams' reach, to read the quantized readings back
        self._scan: dict | None = None
        self._commands: queue.SimpleQueue[tuple] = queue.SimpleQueue()
        self._early: list[tuple] = []   # answers to scan k that came before step k was written

    def header(self) -> dict:
        return {"record_scans": self.enabled}

    def sent(self, seq: int, obs: Observation, slots, t: float) -> None:
        """Scan `seq` went out at world time `t` to `slots` (loop thread; nothing is copied when
        the log is off: this is on the world's hot path)."""
        if not self.enabled:
            return
        slots = list(slots)
        entry = {"type": "scans", "step": seq, "t": t, "slots": list(slots),
                 "points": [obs.scans[s].tolist() for s in slots],
                 "fixes": obs.fixes[slots].tolist() if slots else []}
        if obs.ranges is not None:      # the bins as the wire carries them (uint16, little-endian)
            entry["ranges"] = [obs.ranges[s].astype("<u2").tobytes() for s in slots]
            entry["range_max"] = self.range_max
        self._scan = entry

    def accepted(self, cmd, arrival: float) -> None:
        """The inbox kept this command for the tick, or moved a body with it (any thread)."""
        if self.enabled:
            self._commands.put((cmd.slot, cmd.seq, list(cmd.step), cmd.compute_s, cmd.heard_at,
                                cmd.sent_at, arrival - self.t_start))

    def entries(self, k: int) -> list[dict]:
        """Period k's `commands` entry, then scan k's `scans` entry (loop thread)."""
        if not self.enabled:
            return []
        # Period k applies the answers to scans before k: a quick robot's answer to scan k can
        # come before step k is written, and waits for period k + 1's entry.
        rows, self._early = self._early, []
        while True:
            try:
                rows.append(self._commands.get_nowait())
            except queue.Empty:
                break
        self._early = [r for r in rows if r[1] >= k]
        rows = [r for r in rows if r[1] < k]
        out = []
        if rows:
            columns = list(zip(*rows))
            out.append({"type": "commands", "step": k, "slots": list(columns[0]), "seq": list(columns[1]),
                        "step_asked": list(columns[2]), "compute_s": list(columns[3]),
                        "heard_at": list(columns[4]), "sent_at": list(columns[5]),
                        "arrival_t": list(columns[6])})
        scan, self._scan = self._scan, None
        if scan is not None and scan["step"] == k:
            out.append(scan)
        return out


def scan_log_of(scenario, enabled: bool, t_start: float) -> ScanLog:
    """The run's scan log; the beams' reach from its range finder (None: no beams)."""
    r = scenario.rangefinder
    return ScanLog(enabled, t_start, None if r is None else float(r.range))
