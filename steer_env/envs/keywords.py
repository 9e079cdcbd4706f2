"""The keyword table of the ``LaneChangeEnv`` docstring, derived from ``EnvConfig``'s declared
fields (default, allowed values) and ``V1_KWARGS`` (what the ``-v1`` ids change); a test checks
that the docstring holds it, so no default is written twice."""

from __future__ import annotations

import math
from dataclasses import MISSING, fields
from typing import Any

from steer_env.envs.config import EnvConfig
from steer_env.envs.registry import V1_KWARGS

# what the fields without a declared range, choice or flag allow
_FREE_FORM = {
    "track": "a track name (set by the id)",
    "preview_m": "strictly increasing distances >= 0 [m]",
    "shaping_preview_m": "one of `preview_m`",
    "residual_signal": "None, `'default'` or (t1, A1, f1, t2, A2, f2)",
    "steering": "a `SteeringParams`",
    "vehicle": "a `VehicleParams`",
}


def _value(v: Any) -> str:
    if isinstance(v, float):
        return "inf" if math.isinf(v) else f"{v:g}"
    if isinstance(v, tuple):
        return "(" + ", ".join(_value(x) for x in v) + ")"
    if isinstance(v, str):
        return f"`{v!r}`"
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
    """Every ``EnvConfig`` keyword with its default, its value on the ``-v1`` ids where they
    change it, and what it allows (meanings: ``EnvConfig``'s docstring)."""
    rows = ["| keyword | default | v1 | allowed |", "|---|---|---|---|"]
    for f in fields(EnvConfig):
        default = f"`{f.type}()`" if f.default is MISSING else _value(f.default)
        v1 = _value(V1_KWARGS[f.name]) if f.name in V1_KWARGS else ""
        rows.append(f"| `{f.name}` | {default} | {v1} | {_allowed(f)} |")
    return "\n".join(rows)


__all__ = ["keyword_table"]
