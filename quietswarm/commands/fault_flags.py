"""Fault injection from the command line: each flag sets one key of the [faults] table."""

from __future__ import annotations

import argparse

from swarm_contract.errors import BadInput


def add_fault_args(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("fault injection (override the scenario's [faults] table)")
    g.add_argument("--drop-scan", type=float, metavar="P", help="drop each scan with probability P")
    g.add_argument("--drop-command", type=float, metavar="P", help="drop each command with probability P")
    g.add_argument("--delay-scan", metavar="P:MIN:MAX", help="delay a share P of scans by MIN..MAX s")
    g.add_argument("--delay-command", metavar="P:MIN:MAX", help="delay a share P of commands by MIN..MAX s")
    g.add_argument("--duplicate", type=float, metavar="P", help="deliver each message twice with probability P")
    g.add_argument("--reorder", type=float, metavar="P", help="hold a message past its slot's next one")
    g.add_argument("--fault-slots", metavar="S,S,...", help="network faults for these slots only")
    g.add_argument("--late", action="append", default=[], metavar="COUNT@STEP",
                   help="start COUNT robot processes only at STEP (repeatable)")
    g.add_argument("--crash", action="append", default=[], metavar="SLOT@STEP",
                   help="SIGKILL the process holding SLOT at STEP (repeatable)")
    g.add_argument("--restart", action="append", default=[], type=int, metavar="STEP",
                   help="start a fresh robot process at STEP; it takes a vacant slot (repeatable)")
    g.add_argument("--pause", action="append", default=[], metavar="SLOT@STEP-RESUME",
                   help="SIGSTOP the process holding SLOT at STEP, SIGCONT at RESUME (repeatable)")
    g.add_argument("--kill-world", type=int, metavar="STEP", help="the world SIGKILLs itself after STEP")


def _pair(text: str, flag: str, sep: str = "@") -> tuple[int, int]:
    try:
        a, b = text.split(sep)
        return int(a), int(b)
    except ValueError:
        raise BadInput(f"{flag} {text!r}: expected two integers like 3{sep}100") from None


def _delay(text: str, flag: str) -> dict:
    try:
        p, lo, hi = (float(x) for x in text.split(":"))
    except ValueError:
        raise BadInput(f"{flag} {text!r}: expected P:MIN_S:MAX_S like 0.2:0.01:0.15") from None
    return {"probability": p, "min_s": lo, "max_s": hi}


# Carried out by the spawner of `swarm run`, which holds the robot processes; a world alone has none.
ROBOT_PROCESS_FAULTS = ("late", "crash", "restart", "pause")


def refuse_robot_process_faults(args: argparse.Namespace, faults: object, scenario: object) -> None:
    """`swarm world` spawns no robots: a fault that acts on robot processes (a flag, or the
    scenario's [faults] table) is an error, not a line in the record's header never carried out."""
    given = [f"--{key}" for key in ROBOT_PROCESS_FAULTS if getattr(args, key)]
    given = given or [f"{scenario}: faults.{key}" for key in ROBOT_PROCESS_FAULTS if getattr(faults, key)]
    if given:
        raise BadInput(f"{', '.join(given)}: robot-process faults belong to `swarm run`, which starts the "
                       "robots; `swarm world` starts none")


def fault_overrides(args: argparse.Namespace) -> dict:
    """The [faults] keys the flags set (empty if none); validated later with the scenario."""
    out: dict = {}
    for key in ("drop_scan", "drop_command", "duplicate", "reorder", "kill_world"):
        if getattr(args, key) is not None:
            out[key] = getattr(args, key)
    for key in ("delay_scan", "delay_command"):
        if getattr(args, key):
            out[key] = _delay(getattr(args, key), "--" + key.replace("_", "-"))
    if args.fault_slots:
        try:
            out["slots"] = [int(s) for s in args.fault_slots.split(",")]
        except ValueError:
            raise BadInput(f"--fault-slots {args.fault_slots!r}: expected slots like 0,3,5") from None
    if args.late:
        out["late"] = [dict(zip(("count", "step"), _pair(t, "--late"))) for t in args.late]
    if args.crash:
        out["crash"] = [dict(zip(("slot", "step"), _pair(t, "--crash"))) for t in args.crash]
    if args.restart:
        out["restart"] = list(args.restart)
    if args.pause:
        pauses = []
        for t in args.pause:
            try:
                slot_text, span_text = t.split("@")
                start, resume = span_text.split("-")
                pauses.append({"slot": int(slot_text), "step": int(start), "resume_step": int(resume)})
            except ValueError:
                raise BadInput(f"--pause {t!r}: expected SLOT@STEP-RESUME like 2@50-80") from None
        out["pause"] = pauses
    return out
