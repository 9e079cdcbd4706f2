"""The paper's own Fig. 12, read from the one file that holds it (``data/fig12_paper.json``,
transcribed from ``shared/paper.md`` with its source and the cells whose print looks garbled).

Every number of the paper that ``experiments.paper`` quotes comes from here: its 9 x 9 tables
(signal No s on model No m, in the grid numbering of ``experiments.paper.cells``) and the
printed text of each value.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from experiments.paper.cells import MANOEUVRES, grid_cells, model_index, parse_jw
from steer_env.quantities import FREEPLAY, FRICTION

DATA = Path(__file__).resolve().parent / "data" / "fig12_paper.json"


@dataclass(frozen=True)
class Doubt:
    """A printed line of the paper's table that looks garbled: signal ``no``, the model row
    ``friction_nm`` [Nm] and why."""

    no: int
    friction_nm: float
    why: str


@dataclass(frozen=True)
class PaperTable:
    """The paper's Fig. 12 for one manoeuvre: ``jw`` (9, 9), signal s on model m (inf where
    printed infinite); ``text`` the printed values; ``shared_block``: the paper printed one
    block for all nine signals (avoiding, '1-9'); ``doubts``: the garbled-looking lines."""

    manoeuvre: str
    jw: NDArray[np.float64]
    text: tuple[tuple[str, ...], ...]
    shared_block: bool
    doubts: tuple[Doubt, ...]
    note: str

    @property
    def nominal_jw(self) -> float:
        """The nominal signal on the nominal model."""
        return float(self.jw[0, 0])

    def nominal_line(self, axis: str) -> tuple[str, ...]:
        """The nominal signal's printed Jw along ``axis`` ('freeplay': friction 0; 'friction':
        freeplay 0)."""
        if axis == "freeplay":
            return tuple(self.text[0][model_index(i, 0)] for i in range(len(FREEPLAY.paper_grid)))
        return tuple(self.text[0][model_index(0, j)] for j in range(len(FRICTION.paper_grid)))

    def doubtful_models(self) -> set[tuple[int, int]]:
        """(signal index, model index) of every cell on a doubtful line."""
        out = set()
        for d in self.doubts:
            j = FRICTION.paper_grid.index(d.friction_nm)
            out |= {(d.no - 1, model_index(i, j)) for i in range(len(FREEPLAY.paper_grid))}
        return out


@cache
def _data() -> dict:
    data = json.loads(DATA.read_text(encoding="utf-8"))
    if (tuple(data["freeplay_rad"]) != tuple(FREEPLAY.paper_grid)
            or tuple(data["friction_nm"]) != tuple(FRICTION.paper_grid)):
        raise ValueError(f"{DATA}: its grid is not steer_env.quantities' paper grid")
    return data


def source() -> str:
    """Where the transcribed tables come from."""
    return str(_data()["source"])


@cache
def paper_table(manoeuvre: str) -> PaperTable:
    """The paper's Fig. 12 of ``manoeuvre`` ('avoiding' or 'overtaking')."""
    if manoeuvre not in MANOEUVRES:
        raise ValueError(f"manoeuvre = {manoeuvre!r} is unknown: allowed {sorted(MANOEUVRES)}")
    block = _data()["manoeuvres"][manoeuvre]
    signals = block["signals"]
    n = len(grid_cells())
    shared = list(signals) == [f"1-{n}"]
    text: list[tuple[str, ...]] = []
    for s in range(n):
        rows = signals[f"1-{n}"] if shared else signals[str(s + 1)]
        by_model = [""] * n
        for j, row in enumerate(rows):
            for i, v in enumerate(row):
                by_model[model_index(i, j)] = v
        text.append(tuple(by_model))
    jw = np.array([[parse_jw(v) for v in row] for row in text])
    doubts = tuple(Doubt(int(d["no"]), float(d["friction_nm"]), str(d["why"]))
                   for d in block.get("doubtful", ()))
    return PaperTable(manoeuvre, jw, tuple(text), shared, doubts, str(block.get("note", "")))


__all__ = ["DATA", "Doubt", "PaperTable", "paper_table", "source"]
