"""The keyword table of the ``LaneChangeEnv`` docstring, derived from ``EnvConfig``'s declared
fields (default, allowed values) and ``VERSION_KWARGS`` (what the ``-v1`` and ``-v2`` ids
change); a test checks that the docstring holds it, so no default is written twice."""

from __future__ import annotations

import math
from dataclasses import MISSING, fields
from typing import Any

from steer_env.envs.config import EnvConfig
from steer_env.envs.registry import VERSION_KWARGS

# what the fields without a declared range, choice or flag allow
_FREE_FORM = {
    "track": "a track name (set by the id)",
    "preview_m": "strictly increasing distances >= 0 [m]",
    "shaping_preview_m": "one of `preview_m`",
    "residual_signal": "None, `'default'` or (t1, A1, f1, t2, A2, f2)",
    "penalize_violation": "None, True, False",
    "steering": "a `SteeringParams`",
    "vehicle": "a `VehicleParams`",
}


def _value(v: Any) -> str:
    if isinstance(v, float):
        return "inf" if math.isinf(v) else f"{v:g}"
    if isinstance(v, tuple):
        return "(" + ", ".join(_value(x) for x in v) + ")"
    if isinstance(v, str):
        return repr(v)
    return str(v)


def _allowed(f: Any) -> str:
    meta = f.metadata
    if "range" in meta:
        lo, hi = meta["range"]
        text = f"[{_value(float(lo))}, {_value(float(hi))}]"
        return text + (" or None" if f.default is None else "")
    if "choices" in meta:
        return ", ".join(_value(c) for c in meta["choices"])
    if "flag" in meta:
        return "True, False"
    if "pair" in meta:
        lo, hi = meta["pair"]
        text = f"(low, high) within [{_value(float(lo))}, {_value(float(hi))}]"
        return text + (" or None" if f.default is None else "")
    return _FREE_FORM[f.name]


def keyword_table() -> str:
    """Every ``EnvConfig`` keyword with its default (the ``-v0`` ids'), its value on the later
    ids where they change it, and what it allows (meanings: ``EnvConfig``'s docstring)."""
    later = [v for v in VERSION_KWARGS if VERSION_KWARGS[v]]
    rows = ["| keyword | default | " + " | ".join(later) + " | allowed |",
            "|---|---|" + "---|" * len(later) + "---|"]
    for f in fields(EnvConfig):
        default = f"`{f.type}()`" if f.default is MISSING else _value(f.default)
        cells = [_value(VERSION_KWARGS[v][f.name]) if f.name in VERSION_KWARGS[v] else ""
                 for v in later]
        rows.append(f"| `{f.name}` | {default} | " + " | ".join(cells) + f" | {_allowed(f)} |")
    return "\n".join(rows)


__all__ = ["keyword_table"]
