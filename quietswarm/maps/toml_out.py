"""A scenario dict written as TOML (the stdlib reads TOML but writes none): what `swarm maps`
writes, read back by swarm_contract.scenario.load_scenario to the same Scenario.

Enough for a scenario's shapes: strings, bools, numbers, arrays of those (nested), tables,
arrays of tables; a table inside an array is written inline. Floats are written with repr, so
they read back to the same float.
"""

from __future__ import annotations

import json
import math
from typing import Any


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"TOML has no place for {v!r} in a scenario")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)        # a JSON string is a TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else json.dumps(k)


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _table(out: list[str], path: str, table: dict) -> None:
    plain = {k: v for k, v in table.items() if not isinstance(v, dict) and not _is_table_array(v)}
    if path and (plain or not any(isinstance(v, dict) or _is_table_array(v) for v in table.values())):
        out.append(f"\n[{path}]")
    for k, v in plain.items():
        out.append(f"{_key(k)} = {_value(v)}")
    for k, v in table.items():
        sub = f"{path}.{_key(k)}" if path else _key(k)
        if isinstance(v, dict):
            _table(out, sub, v)
        elif _is_table_array(v):
            for item in v:
                out.append(f"\n[[{sub}]]")
                for ik, iv in item.items():
                    out.append(f"{_key(ik)} = {_value(iv)}")


def dumps(raw: dict, header: str = "") -> str:
    """``raw`` as a TOML document, ``header`` (lines) as a comment on top."""
    out = [f"# {line}" if line else "#" for line in header.splitlines()]
    _table(out, "", raw)
    return "\n".join(out).lstrip("\n") + "\n"
