"""Where motion commands wait for the next tick, and every check on a command: `CommandInbox.offer`.

Zenoh delivers commands on its own threads; `offer` is the one entry point, and runs the checks
in order (docs/architecture.md, "Where a command is checked"):

    sender      bounded decoding and fields (swarm_contract/wire_fields.py), the key's slot is the
                command's, the slot is held, the lease is its tenant's
    sequence    answers the scan now open (tick modes: older is stale, counted and refused; newer
                is dropped; a second one is a duplicate) or, free running, any scan not yet sent
    accepted    `_accept`'s end, the one place a command is taken: kept for the tick, or handed to
                `on_arrival` (free running), once the slot is checked still held

Only a command answering the scan of the period now closing is kept in tick modes: one for an
older scan would act on positions that have since moved (Theorem 1 no longer covers it). Nothing
here trusts the sender. What the world then does with any step (the dm/2 cap, contact) is motion's
(world_server/motion.py), the same for every body.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Container

from swarm_runtime.drop_counter import DropCounter
from swarm_contract.wire import Command, WireError, decode_command

# A command accepted on arrival (free running): (command, arrival time, periods since its scan).
OnArrival = Callable[[Command, float, int], None]


class CommandInbox:
    def __init__(self, dim: int, lease_of: Callable[[int], int | None], drops: DropCounter,
                 faults=None, on_arrival: OnArrival | None = None,
                 on_accepted: Callable[[Command, float], None] | None = None):
        self.dim = dim
        # Free-running runs: every command is handed to on_arrival at once, however old its scan
        # (breaking synchrony on purpose); nothing is kept for the tick.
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
        self._refused: dict[tuple[int, int], tuple] = {}
        self.stale = 0
        self.duplicates = 0

    def offer(self, key_slot: int | None, payload: bytes) -> None:
        """The one entry point of a command (Zenoh's thread, every sample on a command key)."""
        arrival = time.monotonic()
        cmd = self._from_sender(key_slot, payload)
        if cmd is None:
            return
        if self.faults is None:
            self._accept(cmd, arrival)
        elif not self.faults.deliver("command", cmd.slot, cmd.seq,
                                     lambda: self._accept(cmd, time.monotonic())):
            self.excuse(cmd.slot, cmd.seq)

    def _from_sender(self, key_slot: int | None, payload: bytes) -> Command | None:
        """The checks on who sent it; None (dropped and counted) where one fails."""
        try:
            cmd = decode_command(payload, self.dim)
        except WireError as exc:
            self.drops.drop(exc.kind, str(exc))
            return None
        if key_slot is None or cmd.slot != key_slot:
            self.drops.drop("wrong_slot", f"command for slot {cmd.slot} on the key of slot {key_slot}")
            return None
        lease = self._lease_of(cmd.slot)
        if lease is None:       # e.g. the robot's token went (it left) while this was on its way
            self.drops.drop("vacant_slot", f"slot {cmd.slot}: command for a slot nobody holds")
            return None
        if cmd.lease != lease:
            self.drops.drop("wrong_lease", f"slot {cmd.slot}: command from a process that does not hold it")
            return None
        return cmd

    def excuse(self, slot: int, seq: int) -> None:
        """Lockstep: this slot's answer to `seq` was dropped on purpose; do not wait for it."""
        with self._cond:
            if seq == self._open_seq:
                self._excused.add(slot)
                self._cond.notify_all()

    def _accept(self, cmd: Command, arrival: float) -> None:
        """The checks on its sequence, then the command accepted (at the end, the one place)."""
        with self._cond:
            open_seq = self._open_seq
            if cmd.seq > open_seq:
                verdict = "future"
            elif self.on_arrival is not None:
                verdict = "on_arrival"
            elif cmd.seq < open_seq:
                verdict = "stale"
                self._refuse(cmd, arrival)
            elif cmd.slot in self._pending:
                verdict = "duplicate"
                self.duplicates += 1
            else:
                verdict = "kept"
                self._pending[cmd.slot] = (cmd, arrival)
                self._cond.notify_all()
        if verdict == "future":
            self.drops.drop("future_seq", f"slot {cmd.slot}: seq {cmd.seq} while scan {open_seq} is open")
        elif verdict == "on_arrival" and self._lease_of(cmd.slot) is not None:
            # (not vacated since it was sent: a delayed delivery lands after the sender checks)
            assert self.on_arrival is not None
            self._accepted(cmd, arrival)
            self.on_arrival(cmd, arrival, open_seq - cmd.seq)
        elif verdict == "kept":
            self._accepted(cmd, arrival)

    def _accepted(self, cmd: Command, arrival: float) -> None:
        if self.on_accepted is not None:     # (scan_log.py: every command kept or applied, for the record)
            self.on_accepted(cmd, arrival)

    def _refuse(self, cmd: Command, arrival: float) -> None:
        """A stale answer (the lock held): counted, and kept once for the record."""
        self.stale += 1
        closed = self._closed_at.get(cmd.seq)
        if closed is not None:      # (an answer stamped just before the close that lost the
            #                           race for the lock counts as 0 late)
            self._refused.setdefault((cmd.slot, cmd.seq), (
                cmd.slot, cmd.lease, cmd.seq, max(0.0, arrival - closed), cmd.compute_s,
                cmd.heard_at - closed, cmd.sent_at - closed))

    def wait_for(self, slots: Callable[[], list[int]], timeout_s: float) -> bool:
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

    def close_period(self, next_seq: int,
                     still_held: Container[int] | None = None) -> dict[int, tuple[Command, float]]:
        """Take the answers to the open scan and open `next_seq`; late answers become stale.
        `still_held`: only the answers of slots held now (one vacated since moves nobody)."""
        with self._cond:
            taken, self._pending = self._pending, {}
            self._excused = set()
            self._closed_at[self._open_seq] = time.monotonic()
            self._closed_at.pop(self._open_seq - 100, None)   # later than 100 periods: not kept
            self._open_seq = next_seq
        if still_held is None:
            return taken
        return {slot: answer for slot, answer in taken.items() if slot in still_held}

    def take_refused(self) -> list[tuple]:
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
