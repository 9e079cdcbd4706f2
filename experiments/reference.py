"""The reference of the normalised score: per track and cell of every split
(``experiments.protocol``), the best Jw that any open-loop two-pulse signal reached there,
found by the best of all runs we have, and how.

Built by ``steer-env reference`` (``build``) in three steps, written to
``results/reference/<track>.json``:

1. candidates: every optimised signal of the track we hold (the per-cell optima cached by
   ``steer-env grid`` in ``results/grid/<track>/signals``, the paper's Fig. 12 optima, the
   robust signals, the track's stored default signal), plus a default-budget CMA-ES optimum
   (``baselines.optimise``) for every cell that has none of its own (the ``train`` and
   ``held_out`` cells), cached beside the others;
2. every candidate is played on every cell (one batched kernel call per cell, the signal
   sampled every 0.01 s as the optimiser and ``OpenLoopSignal`` play it): a cell's reference is
   the best feasible Jw of any candidate, so a neighbour's optimum that beats a cell's own
   (the erratic frontier rows) becomes the reference;
3. polish: cells whose best is still infeasible, or no better than a neighbour's best by more
   than ``POLISH_FACTOR``, are re-optimised locally from the best candidates there
   (``POLISH_CONFIG``: its budget is the config), and keep the result when it is better.

Each entry records the signal, its Jw, terms, clearance and a_ymax, and its source.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines.named import PAPER_DIR, optimise_cells, paper_cell_optima
from baselines.optimise import OptimiseConfig, Problem, optimise_many
from baselines.sinusoid import SignalBounds, TwoPulse, TwoPulseFamily
from experiments.protocol import all_cells
from steer_env.io import atomic_write_json
from steer_env.params import SteeringParams
from steer_env.provenance import provenance
from steer_env.quantities import Cell, static_friction_nm
from steer_env.signals import DEFAULT_SIGNALS, two_pulse_samples
from steer_env.simulate import TERM_NAMES, make_run_spec, simulate_batch

SIGNAL_DT = 0.01
REFERENCE_DIR = Path(__file__).resolve().parents[1] / "results" / "reference"
SIGNALS_DIR = Path(__file__).resolve().parents[1] / "results" / "grid"
POLISH_FACTOR = 1.0
POLISH_CONFIG = OptimiseConfig(popsize=10, n_starts=2, max_generations=30, n_screen=0,
                               sigma0=0.06, patience=10, min_restart_generations=100)
VERSION = 1


@dataclass(frozen=True)
class Candidate:
    """A signal to try on every cell, and where it came from."""

    signal: TwoPulse
    source: str


def _steering(cell: Cell) -> SteeringParams:
    return SteeringParams(freeplay_rad=cell.freeplay_rad, friction_nm=cell.friction_nm,
                          friction_static_nm=static_friction_nm(cell.friction_nm,
                                                                cell.static_ratio))


def candidates(track: str, signals_dir: Path, paper_dir: Path = PAPER_DIR) -> list[Candidate]:
    """Every optimised signal of ``track`` held in ``signals_dir`` and ``paper_dir``, and the
    track's stored default signal (see the module docstring), each once."""
    out: dict[tuple[float, ...], Candidate] = {}

    def add(sig: TwoPulse, source: str) -> None:
        out.setdefault(tuple(np.round(sig.as_array(), 12)), Candidate(sig, source))

    add(TwoPulse(*DEFAULT_SIGNALS[track]), "steer_env.signals.DEFAULT_SIGNALS")
    for (fp, fr), c in sorted(paper_cell_optima(track, paper_dir).items()):
        add(c["signal"], f"Fig. 12 optimum of ({fp:g} rad, {fr:g} Nm), {paper_dir.name}")
    from baselines.named import two_pulse_params
    from steer_env import records as rec

    for path in sorted(signals_dir.glob(f"*_{track}_*.json")):
        # any sound signal is a candidate (each is scored on every cell); a bad file is skipped
        data = rec.read_checked(path, lambda d: rec.check(d, {"params": two_pulse_params}),
                                "cached signal", then="not a candidate")
        if data is not None:
            add(TwoPulse(**data["params"]), f"{signals_dir.name}/{path.name}")
    return list(out.values())


def _evaluate(track: str, cell: Cell, signals: Sequence[TwoPulse]) -> dict[str, np.ndarray]:
    """Every signal on one cell: Jw (inf if infeasible), terms, clearance, a_ymax."""
    spec = make_run_spec(track, cell.speed_kmh, _steering(cell))
    n = math.ceil(spec.time_limit_s / SIGNAL_DT) + 2
    t = np.arange(n) * SIGNAL_DT
    psi = two_pulse_samples(np.stack([s.as_array() for s in signals]), t)
    br = simulate_batch(psi, [spec] * len(signals), signal_dt=SIGNAL_DT, record=False)
    return {"jw": br.jw, "d_min_m": br.d_min, "a_y_max_mps2": br.a_y_max,
            **{k: br.terms[k] for k in TERM_NAMES}}


def _entry(cell: Cell, cand: Candidate, res: dict[str, np.ndarray], k: int) -> dict[str, Any]:
    jw = float(res["jw"][k])
    feasible = math.isfinite(jw)
    return {"speed_kmh": cell.speed_kmh, "static_ratio": cell.static_ratio,
            "freeplay_rad": cell.freeplay_rad, "friction_nm": cell.friction_nm,
            "jw_ref": jw if feasible else None,
            "terms": {t: float(res[t][k]) for t in TERM_NAMES} if feasible else None,
            "d_min_m": float(res["d_min_m"][k]) if feasible else None,
            "a_y_max_mps2": float(res["a_y_max_mps2"][k]) if feasible else None,
            "params": cand.signal.as_dict() if feasible else None,
            "source": cand.source if feasible else None}


def _neighbours(cells: Sequence[Cell]) -> dict[Cell, list[Cell]]:
    """Each cell's nearest cells in (freeplay / 0.025 rad, friction / 3 Nm) units (<= 1.5)."""
    out = {}
    for c in cells:
        out[c] = [d for d in cells if d != c and math.hypot(
            (d.freeplay_rad - c.freeplay_rad) / 0.025, (d.friction_nm - c.friction_nm) / 3.0)
            <= 1.5]
    return out


def build(track: str, signals_dir: Path | None = None, paper_dir: Path = PAPER_DIR,
          out_dir: Path = REFERENCE_DIR, polish: bool = True,
          log: Callable[[str], None] = print, command: str = "steer-env reference") -> Path:
    """The reference table of one track (see the module docstring); returns its path."""
    t0 = time.perf_counter()
    signals_dir = SIGNALS_DIR / track / "signals" if signals_dir is None else signals_dir
    cells = all_cells(track)
    from baselines.controller import CellContext

    t_opt = time.perf_counter()
    # an optimum for every cell that has none yet (the Fig. 12 cells and those cached are
    # skipped), cached in signals_dir, where candidates() finds it
    optimise_cells([CellContext(track, c.speed_kmh, c.freeplay_rad, c.friction_nm,
                                c.static_ratio, signals_dir, paper_dir) for c in cells])
    wall_opt = time.perf_counter() - t_opt
    cands = candidates(track, signals_dir, paper_dir)
    log(f"reference {track}: {len(cands)} candidate signals on {len(cells)} cells")
    t_x = time.perf_counter()
    table: dict[Cell, dict[str, Any]] = {}
    signals = [c.signal for c in cands]
    for cell in cells:
        res = _evaluate(track, cell, signals)
        k = int(np.argmin(res["jw"]))
        table[cell] = _entry(cell, cands[k], res, k)
    wall_x = time.perf_counter() - t_x
    polished: list[Cell] = []
    wall_p = 0.0
    if polish:
        t_p = time.perf_counter()
        polished = _polish(track, table, cands)
        wall_p = time.perf_counter() - t_p
    data = {
        "provenance": provenance(command, 0),
        "version": VERSION, "track": track, "signal_dt_s": SIGNAL_DT,
        "candidates": len(cands), "polish_config": POLISH_CONFIG.as_dict(),
        "polished_cells": [[c.freeplay_rad, c.friction_nm] for c in polished],
        "wall_s": {"optimise": wall_opt, "cross_evaluate": wall_x, "polish": wall_p,
                   "total": time.perf_counter() - t0},
        "cells": list(table.values()),
    }
    path = atomic_write_json(Path(out_dir) / f"{track}.json", data)
    n_ok = sum(e["jw_ref"] is not None for e in table.values())
    log(f"reference {track}: {n_ok} of {len(cells)} cells with a feasible signal; polished "
        f"{len(polished)}; {time.perf_counter() - t0:.1f} s -> {path}")
    return path


def _polish(track: str, table: dict[Cell, dict[str, Any]], cands: Sequence[Candidate]
            ) -> list[Cell]:
    """Re-optimise locally the cells whose best is infeasible or not better than a
    neighbour's best by ``POLISH_FACTOR``, from the neighbours' best signals; keeps
    improvements. Returns the cells improved."""
    neigh = _neighbours(list(table))
    todo: list[tuple[Cell, list[TwoPulse]]] = []
    for cell, e in table.items():
        near = [table[d] for d in neigh[cell] if table[d]["jw_ref"] is not None]
        if not near:
            continue
        best_near = min(d["jw_ref"] for d in near)
        if e["jw_ref"] is None or e["jw_ref"] > POLISH_FACTOR * best_near:
            starts = [TwoPulse(**d["params"]) for d in sorted(near, key=lambda d: d["jw_ref"])]
            if e["params"] is not None:
                starts.insert(0, TwoPulse(**e["params"]))
            todo.append((cell, starts[:2]))
    if not todo:
        return []
    problems = []
    for cell, starts in todo:
        spec = make_run_spec(track, cell.speed_kmh, _steering(cell))
        fam = TwoPulseFamily(SignalBounds.for_spec(spec))
        x0 = np.clip(np.vstack([fam.encode(s.as_array()) for s in starts]), 0.0, 1.0)
        problems.append(Problem(spec=spec, family=fam, seed=0, x0=x0,
                                label=f"polish {cell.freeplay_rad:g} rad {cell.friction_nm:g} Nm"))
    results = optimise_many(problems, POLISH_CONFIG, resimulate=False)
    improved = []
    for (cell, _), r in zip(todo, results, strict=True):
        old = table[cell]["jw_ref"]
        if r.feasible and (old is None or r.jw < old):
            sig = TwoPulse.from_array(r.params)
            res = _evaluate(track, cell, [sig])
            if math.isfinite(float(res["jw"][0])):
                table[cell] = _entry(cell, Candidate(sig, "polish (POLISH_CONFIG)"), res, 0)
                improved.append(cell)
    return improved


@dataclass(frozen=True)
class Reference:
    """A track's reference table, read back: the best open-loop Jw per cell (None where no
    signal is feasible) and its clearance."""

    track: str
    jw: dict[Cell, float | None]
    d_min_m: dict[Cell, float | None]
    data: dict[str, Any]

    @classmethod
    def load(cls, track: str, ref_dir: Path = REFERENCE_DIR) -> Reference:
        path = Path(ref_dir) / f"{track}.json"
        if not path.is_file():
            raise ValueError(f"{path}: no reference table; build it with steer-env reference "
                             f"--tracks {track}")
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            entries = data["cells"]
            jw, dmin = {}, {}
            for e in entries:
                cell = Cell(float(e["speed_kmh"]), float(e["static_ratio"]),
                            float(e["freeplay_rad"]), float(e["friction_nm"]))
                v = e["jw_ref"]
                if v is not None and not (isinstance(v, (int, float)) and v > 0
                                          and math.isfinite(v)):
                    raise ValueError(f"jw_ref = {v!r}")
                jw[cell] = None if v is None else float(v)
                dmin[cell] = e["d_min_m"]
        except (OSError, KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: not a reference table ({exc}); rebuild it with "
                             f"steer-env reference --tracks {track}") from None
        return cls(track, jw, dmin, data)

    def jw_ref(self, cell: Cell) -> float | None:
        if cell not in self.jw:
            raise ValueError(f"{self.track}: the reference table has no cell {tuple(cell)}; "
                             "rebuild it (steer-env reference)")
        return self.jw[cell]


__all__ = ["POLISH_CONFIG", "REFERENCE_DIR", "Candidate", "Reference", "build", "candidates"]
