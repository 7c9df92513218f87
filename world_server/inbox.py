"""Where motion commands wait for the next tick.

Zenoh delivers commands on its own threads; the world loop takes them once per period. Only a
command answering the scan of the period now closing is kept: one for an older scan would act on
positions that have since moved (Theorem 1 no longer covers it), so it is refused as stale and
counted. Nothing here trusts the sender: slot, lease and sequence are all checked.
"""

from __future__ import annotations

import threading
import time

from swarm_runtime.drop_counter import DropCounter
from swarm_contract.wire import Command, WireError, decode_command


class CommandInbox:
    def __init__(self, dim: int, lease_of, drops: DropCounter, faults=None, on_arrival=None, on_accepted=None):
        self.dim = dim
        # Free-running runs: every command is handed to on_arrival(cmd, arrival) at once, however
        # old its scan (breaking synchrony on purpose); nothing is kept for the tick.
        self.on_arrival = on_arrival
        self.on_accepted = on_accepted     # (cmd, arrival): every command kept or applied (scan_log.py)
        self._lease_of = lease_of          # slot -> current lease or None (SlotTable.lease_of)
        self.drops = drops
        self.faults = faults               # NetworkFaults or None
        self._cond = threading.Condition()
        self._open_seq = 0                 # the scan sequence whose answers we accept now
        self._pending: dict[int, tuple[Command, float]] = {}   # slot -> (command, arrival time)
        self._excused: set[int] = set()    # lockstep: slots that cannot answer this period
        self._closed_at: dict[int, float] = {}  # scan seq -> when its answers stopped counting
        # Since the last take_refused, one row per (slot, seq): a robot that sends one stale
        # answer again and again adds to `stale`, not to the record.
        self._refused: dict[tuple[int, int], tuple[float, ...]] = {}
        self.stale = 0
        self.duplicates = 0

    def offer(self, key_slot: int | None, payload: bytes) -> None:
        """Called on Zenoh's thread for every sample on a command key."""
        arrival = time.monotonic()
        try:
            cmd = decode_command(payload, self.dim)
        except WireError as exc:
            self.drops.drop(exc.kind, str(exc))
            return
        if key_slot is None or cmd.slot != key_slot:
            self.drops.drop("wrong_slot", f"command for slot {cmd.slot} on the key of slot {key_slot}")
            return
        lease = self._lease_of(cmd.slot)
        if lease is None:       # e.g. the robot's token went (it left) while this was on its way
            self.drops.drop("vacant_slot", f"slot {cmd.slot}: command for a slot nobody holds")
            return
        if cmd.lease != lease:
            self.drops.drop("wrong_lease", f"slot {cmd.slot}: command from a process that does not hold it")
            return
        if self.faults is None:
            self._accept(cmd, arrival)
        elif not self.faults.deliver("command", cmd.slot, cmd.seq,
                                     lambda: self._accept(cmd, time.monotonic())):
            self.excuse(cmd.slot, cmd.seq)

    def excuse(self, slot: int, seq: int) -> None:
        """Lockstep: this slot's answer to `seq` was dropped on purpose; do not wait for it."""
        with self._cond:
            if seq == self._open_seq:
                self._excused.add(slot)
                self._cond.notify_all()

    def _accept(self, cmd: Command, arrival: float) -> None:
        if self.on_arrival is not None:
            with self._cond:
                future = cmd.seq > self._open_seq
            if future:
                self.drops.drop("future_seq", f"slot {cmd.slot}: seq {cmd.seq} while scan {self._open_seq} is open")
            else:
                self._accepted(cmd, arrival)
                self.on_arrival(cmd, arrival)
            return
        with self._cond:
            if cmd.seq < self._open_seq:
                self.stale += 1
                closed = self._closed_at.get(cmd.seq)
                if closed is not None:      # (an answer stamped just before the close that
                    #                           lost the race for the lock counts as 0 late)
                    self._refused.setdefault((cmd.slot, cmd.seq), (
                        cmd.slot, cmd.lease, cmd.seq, max(0.0, arrival - closed), cmd.compute_s,
                        cmd.heard_at - closed, cmd.sent_at - closed))
                return
            if cmd.seq > self._open_seq:
                self.drops.drop("future_seq", f"slot {cmd.slot}: seq {cmd.seq} while scan {self._open_seq} is open")
                return
            if cmd.slot in self._pending:
                self.duplicates += 1
                return
            self._pending[cmd.slot] = (cmd, arrival)
            self._cond.notify_all()
        self._accepted(cmd, arrival)

    def _accepted(self, cmd: Command, arrival: float) -> None:
        if self.on_accepted is not None:
            self.on_accepted(cmd, arrival)

    def wait_for(self, slots, timeout_s: float) -> bool:
        """Lockstep: block until each of `slots` (a callable giving the live ones) has answered."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                if all(s in self._pending or s in self._excused for s in slots()):
                    return True
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self._cond.wait(min(remaining, 0.05))   # wake now and then: slots may vacate

    def close_period(self, next_seq: int) -> dict[int, tuple[Command, float]]:
        """Take the answers to the open scan and open `next_seq`; late answers become stale."""
        with self._cond:
            taken, self._pending = self._pending, {}
            self._excused = set()
            self._closed_at[self._open_seq] = time.monotonic()
            self._closed_at.pop(self._open_seq - 100, None)   # later than 100 periods: not kept
            self._open_seq = next_seq
            return taken

    def take_refused(self) -> list[tuple[float, ...]]:
        """The stale answers refused since the last call, as (slot, lease, seq, how long after
        their period closed they came, the robot's own compute time, and when the robot heard the
        scan and sent the answer, both against the close, on the robot's clock: meaningful only
        for a robot that shares the world's clock). Was the robot late, or the way?"""
        with self._cond:
            refused, self._refused = self._refused, {}
            return list(refused.values())

    @property
    def open_seq(self) -> int:
        return self._open_seq

    def wake(self) -> None:
        with self._cond:
            self._cond.notify_all()
