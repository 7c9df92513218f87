"""`swarm check RECORD`: the invariant checker and the formation measures."""

from __future__ import annotations

from pathlib import Path
from swarm_contract.errors import BadInput


def add(sub) -> None:
    check = sub.add_parser("check", help="check a record against the swarm's invariants")
    check.add_argument("record", type=Path)
    check.add_argument("--require-leader-end", action="store_true",
                       help="also fail if the leader never reached its last waypoint")
    check.add_argument("--stall-periods", type=int, default=50, metavar="M",
                       help="report the leader as stalled after M periods without progress short "
                            "of its goal, with what bounds its step (default 50)")
    check.set_defaults(run=cmd_check)


def cmd_check(args) -> int:
    from quietswarm.analysis.invariants import check_record, format_report
    from swarm_contract.record import read_record
    if args.stall_periods < 1:
        raise BadInput(f"--stall-periods must be >= 1, got {args.stall_periods}")
    report = check_record(read_record(args.record), require_leader_end=args.require_leader_end,
                          stall_periods=args.stall_periods)
    print(format_report(report))
    return 0 if report.ok else 1
