"""Our Fig. 12 tables beside the paper's, in the paper's layout, with the statistics of
``experiments.paper.fidelity`` for both (``OUT/fig12_vs_paper.md``, written with the
reproduction's tables)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from experiments.paper.ablations import STATS_HEADER, stats_cells
from experiments.paper.cells import MANOEUVRES, fmt_jw, grid_cells, model_index
from experiments.paper.fidelity import PROPERTIES, agreement, properties, table_stats
from experiments.paper.reference import DATA, paper_table, source
from experiments.paper.report import short_commit
from steer_env.quantities import FREEPLAY, FRICTION

NAME = "fig12_vs_paper.md"
DOUBT_MARK = "?"


def _cell(text: str, own: bool, doubtful: bool) -> str:
    t = text + (DOUBT_MARK if doubtful else "")
    return f"**{t}**" if own else t


def side_by_side_lines(manoeuvre: str, jw: NDArray[np.float64]) -> list[str]:
    """One manoeuvre: the two 9 x 9 tables block by block, then their statistics."""
    pap = paper_table(manoeuvre)
    doubt = pap.doubtful_models()
    lines = [f"## {manoeuvre} ({MANOEUVRES[manoeuvre]})", "",
             "| No | Freeplay [rad] | Friction [Nm] | Friction \\ Freeplay | "
             + " | ".join(f"ours {v:.2f}" for v in FREEPLAY.paper_grid) + " | "
             + " | ".join(f"paper {v:.2f}" for v in FREEPLAY.paper_grid) + " |",
             "|---:|---:|---:|---:|" + "---:|" * (2 * len(FREEPLAY.paper_grid))]
    for s, c in enumerate(grid_cells()):
        for j, fr in enumerate(FRICTION.paper_grid):
            ms = [model_index(i, j) for i in range(len(FREEPLAY.paper_grid))]
            ours = [_cell(fmt_jw(jw[s, m]), m == s, False) for m in ms]
            paper = [_cell(pap.text[s][m], m == s, (s, m) in doubt) for m in ms]
            head = (f"| {c.no} | {c.freeplay_rad:.2f} | {c.friction_nm:.2f} |" if j == 0
                    else "| | | |")
            lines.append(f"{head} {fr:.2f} | " + " | ".join(ours + paper) + " |")
    so, sp = table_stats(jw), table_stats(pap.jw)
    lines += ["", "| statistic | ours | paper |", "|---|---:|---:|"]
    for name, a, b in zip(STATS_HEADER, stats_cells(so), stats_cells(sp), strict=True):
        lines.append(f"| {name} | {a} | {b} |")
    lines.append("| No 1's penalty on models No 2-9 | "
                 + " / ".join(_pct(v) for v in so.nominal_penalty) + " | "
                 + " / ".join(_pct(v) for v in sp.nominal_penalty) + " |")
    po, pp = properties(so, manoeuvre), properties(sp, manoeuvre)
    for k, v in po.items():
        lines.append(f"| `{k}` | {'yes' if v else 'no'} | {'yes' if pp[k] else 'no'} |")
    lines.append(f"| cells whose feasibility agrees (of {jw.size}) | {agreement(jw, pap.jw)} | "
                 f"{jw.size} |")
    notes = [f"- Paper, No {d.no} at friction {d.friction_nm:.2f} ({DOUBT_MARK}): {d.why}."
             for d in pap.doubts]
    if pap.shared_block:
        notes.append(f"- {pap.note}")
    return [*lines, "", *notes, *([""] if notes else [])]


def _pct(v: float) -> str:
    return "∞" if np.isinf(v) else f"{100 * v:+.2f} %"


def side_by_side_markdown(tables: Mapping[str, NDArray[np.float64]], command: str) -> str:
    """The page for both manoeuvres (``tables``: our 9 x 9 Jw by manoeuvre)."""
    lines = ["# Fig. 12: our tables beside the paper's", "",
             f"Made by `{command}` (commit {short_commit()}). Ours: `fig12_<manoeuvre>.json` in "
             f"this folder. The paper's: `{DATA.relative_to(DATA.parents[3]).as_posix()}`, "
             f"transcribed from {source()}", "",
             "Each block: the Jw of optimal signal No (optimised on model No) on every model, "
             "rows friction [Nm], columns freeplay [rad]; **bold** = the signal's own model; "
             f"∞ = infeasible; {DOUBT_MARK} = a printed line that looks garbled (notes below the "
             "tables; the statistics use the table as printed).", "",
             "The pattern's properties (`experiments.paper.fidelity`): "
             + "; ".join(f"`{k}`: {v}" for k, v in PROPERTIES.items()) + ".", ""]
    for m in MANOEUVRES:
        if m in tables:
            lines += side_by_side_lines(m, tables[m])
    return "\n".join(lines)


def write_side_by_side(out: str | Path, tables: Mapping[str, NDArray[np.float64]],
                       command: str) -> Path:
    """``out/fig12_vs_paper.md``."""
    from steer_env.io import atomic_write_text

    return atomic_write_text(Path(out) / NAME, side_by_side_markdown(tables, command))


__all__ = ["NAME", "side_by_side_lines", "side_by_side_markdown", "write_side_by_side"]
