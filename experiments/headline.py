"""The numbers behind ``results/README.md``'s 3x3 section: per track and controller, how many
grid cells it finishes, its score against the best open-loop signal per cell, and whether the
closed-loop controllers finish where the nominal open-loop optimum breaks (the paper's Fig. 12
off-diagonal infeasibility).

Input: the rows of ``steer-env grid``'s ``grid.json`` (``experiments.grid``), one grid per track.
Output: plain dataclasses of numbers (``TrackSummary``, ``Finding``); the words and the figure
are written by ``experiments.results_readme`` from them, so no conclusion is fixed in advance.

Definitions (every Jw is the paper's criterion, dimensionless; inf = infeasible):

- a controller *finishes* a cell when every episode there succeeds (success rate 1);
- the *score* of a cell, its IQM over the grid and the medians of Jw, clearance d_min and
  a_ymax over the finished cells are the benchmark protocol's (``experiments.protocol``: score
  = Jw_ref / Jw, 0 when infeasible, Jw_ref from the reference table
  ``results/reference/<track>.json``), the same numbers the leaderboard's grid split has;
- *kinds*: ``open-loop`` (optimum-nominal, optimum-cell, robust-worst, robust-mean),
  ``driver`` (the preview driver) and ``agent`` (a trained policy); driver and agents are
  *closed-loop*.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from experiments import protocol
from steer_env.quantities import Cell

OPEN_LOOP = ("optimum-nominal", "optimum-cell", "robust-worst", "robust-mean")
NOMINAL = "optimum-nominal"
DRIVER = "driver"
ROBUST = ("robust-worst", "robust-mean")


def kind_of(name: str) -> str:
    """``"open-loop"``, ``"driver"`` or ``"agent"`` (anything else: a trained policy)."""
    if name in OPEN_LOOP:
        return "open-loop"
    return "driver" if name == DRIVER else "agent"


def load_rows(path: str | Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """(``grid.json`` as read, its rows with Python floats: null Jw / regret -> inf)."""
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    rows = []
    for r in data["rows"]:
        r = dict(r)
        for k in ("jw", "jw_worst", "jw_feasible_mean"):
            r[k] = math.inf if r.get(k) is None else float(r[k])
        rows.append(r)
    return data, rows


def _cell(r: Mapping[str, Any]) -> Cell:
    return Cell(float(r["speed_kmh"]), float(r["static_ratio"]), float(r["freeplay_rad"]),
                float(r["friction_nm"]))


@dataclass
class ControllerSummary:
    """One controller on one track's grid (Jw dimensionless; None where undefined).

    ``finished_where_nominal_fails``: of the cells the nominal open-loop optimum does not
    finish, how many this controller finishes (None when the nominal optimum did not run)."""

    controller: str
    kind: str
    n_cells: int
    finished: int
    median_jw: float | None
    worst_jw: float
    median_d_min_m: float | None
    median_a_y_max_mps2: float | None
    score_iqm: float | None  # None when a cell has no reference
    finished_where_nominal_fails: int | None
    finished_cells: list[Cell] = field(default_factory=list)

    @property
    def closed_loop(self) -> bool:
        return self.kind != "open-loop"


@dataclass
class TrackSummary:
    """One track: its grid, the controllers' summaries (in the sweep's order), the cells the
    nominal optimum breaks on, and where the per-cell reference came from."""

    track: str
    speed_kmh: list[float]
    freeplay_rad: list[float]
    friction_nm: list[float]
    n_cells: int
    controllers: list[ControllerSummary]
    nominal_fails: list[Cell] | None
    reference: str
    reference_cells: int

    def get(self, name: str) -> ControllerSummary | None:
        return next((c for c in self.controllers if c.controller == name), None)

    @property
    def closed_loop(self) -> list[ControllerSummary]:
        return [c for c in self.controllers if c.closed_loop]


def _reference(track: str) -> tuple[Callable[[Cell], float | None], str]:
    from experiments.reference import Reference

    table = Reference.load(track)

    def jw_ref(cell: Cell) -> float | None:
        return table.jw.get(cell)

    return jw_ref, f"`results/reference/{track}.json` (the best open-loop signal per cell)"


def summarise_track(rows: Sequence[Mapping[str, Any]], spec: Mapping[str, Any] | None = None,
                    jw_ref: Callable[[Cell], float | None] | None = None) -> TrackSummary:
    """The summary of one track's grid rows (``grid.json`` rows, Jw as floats with inf);
    ``jw_ref``: the reference Jw of a cell (default: the track's reference table)."""
    if not rows:
        raise ValueError("no grid rows to summarise")
    tracks = {r["track"] for r in rows}
    if len(tracks) != 1:
        raise ValueError(f"rows of several tracks {sorted(tracks)}: summarise one at a time")
    names: list[str] = list(dict.fromkeys(r["controller"] for r in rows))
    by = {(r["controller"], _cell(r)): r for r in rows}
    cells = list(dict.fromkeys(_cell(r) for r in rows))
    for n in names:
        missing = [c for c in cells if (n, c) not in by]
        if missing:
            raise ValueError(f"controller {n!r} has no row for cells {missing}")
    track = next(iter(tracks))
    if jw_ref is None:
        jw_ref, source = _reference(track)
    else:
        source = "the given reference"
    ref = {c: jw_ref(c) for c in cells}
    scored = all(v is not None for v in ref.values())
    nominal_fails = None
    if NOMINAL in names:
        nominal_fails = [c for c in cells if by[(NOMINAL, c)]["success_rate"] < 1.0]
    out = []
    for n in names:
        rs = [by[(n, c)] for c in cells]
        done = [c for c, r in zip(cells, rs, strict=True) if r["success_rate"] >= 1.0]
        ok = np.array([[r["success_rate"] >= 1.0 for r in rs]])
        jw = [[float(r["jw"]) for r in rs]]
        scores = np.array([[protocol.score(j, bool(s), ref[c] if ref[c] is not None
                                           else math.inf)
                            for j, s, c in zip(jw[0], ok[0], cells, strict=True)]])
        d_min = [[r.get("d_min_m") for r in rs]]
        a = protocol.aggregate("grid", scores, ok,
                               np.array([[protocol.margin_success(bool(s), d)
                                          for s, d in zip(ok[0], d_min[0], strict=True)]]),
                               d_min, jw, [[r.get("a_y_max_mps2") for r in rs]])
        out.append(ControllerSummary(
            controller=n, kind=kind_of(n), n_cells=len(cells), finished=len(done),
            median_jw=a.median_jw, worst_jw=max(float(r["jw"]) for r in rs),
            median_d_min_m=a.median_d_min_m, median_a_y_max_mps2=a.median_a_y_max_mps2,
            score_iqm=a.iqm if scored else None,
            finished_where_nominal_fails=None if nominal_fails is None
            else sum(c in done for c in nominal_fails),
            finished_cells=done,
        ))
    spec = dict(spec or {})
    return TrackSummary(
        track=track,
        speed_kmh=list(spec.get("speed_kmh", sorted({c[0] for c in cells}))),
        freeplay_rad=list(spec.get("freeplay_rad", sorted({c[2] for c in cells}))),
        friction_nm=list(spec.get("friction_nm", sorted({c[3] for c in cells}))),
        n_cells=len(cells), controllers=out, nominal_fails=nominal_fails, reference=source,
        reference_cells=sum(v is not None and math.isfinite(v) for v in ref.values()),
    )


@dataclass
class Finding:
    """The cross-track answer to "does closed-loop control remove the open-loop optimum's
    sensitivity (Fig. 12's infeasible off-diagonal cells), and at what Jw cost?".

    Counts are over all tracks' cells. ``nominal_fails``: the cells the nominal open-loop
    optimum does not finish, ``nominal_fails_with_freeplay`` those of them with freeplay > 0;
    ``closed_all_finish`` / ``closed_any_finish``: of those cells, how many every / at least
    one closed-loop controller of the track finishes; ``where_fails``: (track, controller,
    kind, finished, of) for every controller on a track where the nominal optimum breaks;
    ``closed_scores``: (track, controller, kind, IQM score) of the closed-loop controllers;
    ``verdict``: ``"yes"`` (every closed-loop controller finishes every such cell of its track),
    ``"partly"`` (some such cell is finished by a closed-loop controller, not all by all),
    ``"no"`` (none is), ``"untested"`` (the nominal optimum never breaks, or no closed-loop
    controller or no nominal optimum ran)."""

    tracks: list[str]
    n_cells: int
    nominal_finished: int
    nominal_fails: int
    nominal_fails_with_freeplay: int
    closed_loop: list[str]
    closed_all_finish: int
    closed_any_finish: int
    closed_finished_total: int
    closed_cells_total: int
    where_fails: list[tuple[str, str, str, int, int]]
    closed_scores: list[tuple[str, str, str, float]]
    verdict: str

    def kind_where_fails(self, kind: str) -> tuple[int, int]:
        """(finished, of) summed over the controllers of ``kind`` (each on its own track)."""
        rows = [(k, m) for _, _, kd, k, m in self.where_fails if kd == kind]
        return sum(k for k, _ in rows), sum(m for _, m in rows)

    def kinds_present(self) -> list[str]:
        """The closed-loop kinds that ran where the nominal optimum breaks, in order."""
        return [k for k in ("driver", "agent") if any(r[2] == k for r in self.where_fails)]

    def incomplete(self) -> list[tuple[str, str, int, int]]:
        """(track, controller, finished, of): closed-loop controllers short of every cell."""
        return [(t, c, k, m) for t, c, kd, k, m in self.where_fails
                if kd != "open-loop" and k < m]

    def controller_where_fails(self, name: str) -> tuple[int, int]:
        rows = [(k, m) for _, c, _, k, m in self.where_fails if c == name]
        return sum(k for k, _ in rows), sum(m for _, m in rows)

    def score_range(self, kind: str | None = None) -> tuple[float, float] | None:
        """(min, max) IQM score of the closed-loop controllers (of ``kind``)."""
        vals = [r for _, _, kd, r in self.closed_scores if kind is None or kd == kind]
        return (min(vals), max(vals)) if vals else None

    @property
    def score_median(self) -> float | None:
        vals = sorted(r for *_, r in self.closed_scores)
        if not vals:
            return None
        k = len(vals) // 2
        return vals[k] if len(vals) % 2 else 0.5 * (vals[k - 1] + vals[k])


def finding(tracks: Iterable[TrackSummary]) -> Finding:
    """The cross-track finding (see :class:`Finding`) from the tracks' summaries."""
    ts = list(tracks)
    n_cells = sum(t.n_cells for t in ts)
    nominal_finished = nominal_fails = with_fp = all_ = any_ = 0
    where: list[tuple[str, str, str, int, int]] = []
    scores: list[tuple[str, str, str, float]] = []
    closed_names: list[str] = []
    closed_done = closed_cells = 0
    has_nominal = False
    for t in ts:
        nom = t.get(NOMINAL)
        closed = t.closed_loop
        closed_names += [c.controller for c in closed if c.controller not in closed_names]
        closed_done += sum(c.finished for c in closed)
        closed_cells += sum(c.n_cells for c in closed)
        scores += [(t.track, c.controller, c.kind, c.score_iqm) for c in closed
                   if c.score_iqm is not None]
        if nom is None or t.nominal_fails is None:
            continue
        has_nominal = True
        nominal_finished += nom.finished
        nominal_fails += len(t.nominal_fails)
        with_fp += sum(c[2] > 0.0 for c in t.nominal_fails)
        for cell in t.nominal_fails:
            done = [cell in c.finished_cells for c in closed]
            all_ += bool(done) and all(done)
            any_ += any(done)
        if t.nominal_fails:
            where += [(t.track, c.controller, c.kind, int(c.finished_where_nominal_fails or 0),
                       len(t.nominal_fails)) for c in t.controllers if c.controller != NOMINAL]
    if not has_nominal or not closed_names or nominal_fails == 0:
        verdict = "untested"
    elif all_ == nominal_fails:
        verdict = "yes"
    elif any_ > 0:
        verdict = "partly"
    else:
        verdict = "no"
    return Finding(tracks=[t.track for t in ts], n_cells=n_cells,
                   nominal_finished=nominal_finished, nominal_fails=nominal_fails,
                   nominal_fails_with_freeplay=with_fp, closed_loop=closed_names,
                   closed_all_finish=all_, closed_any_finish=any_,
                   closed_finished_total=closed_done, closed_cells_total=closed_cells,
                   where_fails=where, closed_scores=scores, verdict=verdict)


def summarise_grid_file(path: str | Path) -> TrackSummary:
    """``summarise_track`` of a ``grid.json``."""
    data, rows = load_rows(path)
    return summarise_track(rows, data.get("spec"))


__all__ = [
    "OPEN_LOOP",
    "ControllerSummary",
    "Finding",
    "TrackSummary",
    "finding",
    "kind_of",
    "load_rows",
    "summarise_grid_file",
    "summarise_track",
]
