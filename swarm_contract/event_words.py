"""A record's join, leave and fault entries in words, the one way every view says them (the
replay's timeline, the exports' `detail`, the live state's events, Foxglove's log):

    join    "pid 4242 on host-a"                slot 3 joined
    leave   "pid 4242 on host-a: liveliness lost"   slot 3 left (the reason alone where no pid is known)
    fault   "crash": "SIGKILL sent to pid 4242" or "nobody held the slot"; network faults name
            the channel and the delay; anything else as "key value" pairs
"""

from __future__ import annotations

from typing import Any

VERBS = {"join": "joined", "leave": "left"}


def process_label(entry: dict[str, Any]) -> str:
    """'pid 1 on robot-pod-0': a process is its pid on its host (one pid namespace per container
    gives every robot pid 1); the pid alone for an entry without a host."""
    host = entry.get("host")
    return f"pid {entry.get('pid')}" + (f" on {host}" if host else "")


def event_detail(entry: dict[str, Any]) -> str:
    """The short text of an event entry (no step, no slot: the views show those)."""
    kind = entry.get("type")
    if kind == "join":
        return process_label(entry)
    if kind == "leave":
        reason = str(entry.get("reason") or "")
        return f"{process_label(entry)}: {reason}" if "pid" in entry else reason
    extra = {k: v for k, v in entry.items() if k not in ("type", "kind", "step", "slot", "t")}
    done, pid = extra.pop("done", None), extra.pop("pid", None)
    words = []
    signals = {"crash": "SIGKILL", "pause": "SIGSTOP", "resume": "SIGCONT"}
    if entry.get("kind") in signals and done is not None:
        words.append(f"{signals[entry['kind']]} sent to pid {pid}" if done else
                     ("nobody held the slot" if pid is None else f"pid {pid} was already gone"))
    elif pid is not None:
        words.append(f"pid {pid}")
    channel = extra.pop("channel", None)
    if channel:
        words.append(f"on its {channel}s")
    for key, value in sorted(extra.items()):
        if key.endswith("_s") and isinstance(value, (int, float)):
            words.append(f"{key[:-2].replace('_', ' ')} {1e3 * value:.1f} ms")
        else:
            words.append(f"{key.replace('_', ' ')} {value:.3g}" if isinstance(value, float) else
                         f"{key.replace('_', ' ')} {value}")
    return ", ".join(words)


def event_sentence(step: int, type_: str, kind: str, slot: int | None, detail: str) -> str:
    """"step 12: slot 3 left (liveliness lost)", "step 40: fault crash on slot 2 (...)"."""
    who = f"slot {slot}" if isinstance(slot, int) and slot >= 0 else ""
    if type_ in VERBS:
        what = f"{who} {VERBS[type_]}".strip()
    elif type_ == "refused":
        what = f"{who} answer refused as {kind or 'stale'}".strip()
    else:
        what = f"fault {kind}" + (f" on {who}" if who else "")
    return f"step {step}: {what}" + (f" ({detail})" if detail else "")
