"""Number formats of the generated pages (grid.md, score.md, leaderboard.md, results/README.md):
one per kind of value, so that a quantity reads the same on every page."""

from __future__ import annotations

import math
from typing import Any

INF_SIGN = "∞"


def fmt_value(v: Any, digits: int = 3) -> str:
    """A table value: - for None, the infinity sign for inf, ``digits`` decimals (no -0)."""
    if v is None:
        return "-"
    if isinstance(v, float):
        if math.isinf(v):
            return INF_SIGN
        if abs(v) < 0.5 * 10.0 ** -digits:
            v = 0.0  # no "-0.000"
        return f"{v:.{digits}f}"
    return str(v)


def fmt_jw(v: float | None) -> str:
    """Jw with 4 significant digits; the infinity sign for infeasible, - for undefined."""
    if v is None:
        return "-"
    if math.isinf(v):
        return INF_SIGN
    return f"{v:.4g}"


def fmt_score(v: float | None) -> str:
    """A normalised score Jw_ref / Jw."""
    return "-" if v is None else f"{v:.3f}"


def fmt_cm(v: float | None) -> str:
    """A distance given in metres, printed in centimetres."""
    return "-" if v is None else f"{100 * v:.1f}"
