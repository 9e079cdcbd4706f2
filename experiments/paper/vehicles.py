"""Fig. 12 of another car beside the default one's: which cells change (issue 11 part 2).

``write_vehicle_comparison`` reads two folders' ``fig12_<manoeuvre>.json`` (this car's and the
default single-track car's, e.g. ``results/paper``) and writes ``COMPARISON.md``: per manoeuvre
the feasible off-diagonal cells (signal s on model m != s) of each car, the cells whose
feasibility flips, and the own optima.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from experiments.paper.summary import load_fig12

NAME = "COMPARISON.md"


def _table(folder: Path, manoeuvre: str) -> NDArray[np.float64] | None:
    """Fig. 12's 9 x 9 Jw (signal of model s on model m), or None if the folder lacks it."""
    summary = load_fig12(folder, manoeuvre)
    return None if summary is None else summary.jw


def _cells(pairs: list[tuple[int, int]]) -> str:
    return ", ".join(f"No {s} on No {m}" for s, m in pairs) or "none"


def comparison_lines(vehicle: str, this: Path, base: Path,
                     manoeuvres: Sequence[str]) -> list[str]:
    """The comparison's markdown lines for the manoeuvres both folders have."""
    lines: list[str] = []
    off = ~np.eye(9, dtype=bool)
    for m in manoeuvres:
        jt, jb = _table(this, m), _table(base, m)
        if jt is None or jb is None:
            continue
        ft, fb = np.isfinite(jt), np.isfinite(jb)
        lost = [(s + 1, k + 1) for s in range(9) for k in range(9) if fb[s, k] and not ft[s, k]]
        won = [(s + 1, k + 1) for s in range(9) for k in range(9) if ft[s, k] and not fb[s, k]]
        own_t, own_b = np.diag(jt), np.diag(jb)
        ratio = own_t / own_b
        lines += [
            f"## {m}", "",
            f"- Feasible off-diagonal cells (signal No s on model No m != s): {vehicle} "
            f"{int((ft & off).sum())} of 72, single_track {int((fb & off).sum())} of 72.",
            f"- Feasible for single_track only: {_cells(lost)}.",
            f"- Feasible for {vehicle} only: {_cells(won)}.",
            f"- Own optimum Jw by model No 1-9: {vehicle} "
            f"{' / '.join(f'{v:.3g}' for v in own_t)}; single_track "
            f"{' / '.join(f'{v:.3g}' for v in own_b)} (ratio {ratio.min():.2f}-{ratio.max():.2f}).",
            "",
        ]
    return lines


def write_vehicle_comparison(vehicle: str, this: str | Path, base: str | Path,
                             manoeuvres: Sequence[str], command: str) -> Path | None:
    """Write ``this/COMPARISON.md`` (None when no manoeuvre is in both folders)."""
    from steer_env.io import atomic_write_text

    this, base = Path(this), Path(base)
    body = comparison_lines(vehicle, this, base, manoeuvres)
    if not body:
        return None
    head = [f"# Fig. 12 with the {vehicle} car beside the default single_track car", "",
            f"Written by `{command}`; this car's tables are in this folder, the single_track "
            f"car's in `{base}` (same seed, budgets and signal bounds; every number is read "
            "from the two folders' `fig12_<manoeuvre>.json`).", ""]
    path = this / NAME
    atomic_write_text(path, "\n".join(head + body))
    return path
