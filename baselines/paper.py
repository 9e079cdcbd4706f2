"""The paper's experiments: the Fig. 12 sensitivity protocol, Fig. 10 and the speed check.

Fig. 12 (section 5 of the paper): for each model (freeplay_i, friction_j) of the 3 x 3 grid
(freeplay {0, 0.05, 0.10} rad, friction {0, 4.05, 8.10} Nm, static = kinetic), optimise the
two-pulse signal psi_ij on that model, then apply every psi_ij to all nine models: a 9 x 9 table
of Jw per manoeuvre (avoiding = ISO 3888-2, overtaking). Cells are numbered as in the paper:
No = 3 i + j + 1 (No 1 = nominal, No 2-3 friction only, No 4 = freeplay 0.05, ...).

Our choices where the paper is silent (documented in results/paper/README.md too):

- all nine models of a manoeuvre share one signal family with one set of bounds (those of the
  model with the largest dead zone), so their optima are comparable points of one cube;
- the nine optimisations run concurrently (one kernel call per generation for all of them),
  over the full two-pulse family and/or its symmetric subfamily (A2 = A1, f2 = f1; 4-D, a
  faster search; ``MAIN_FAMILIES``), the best result being the cell's first optimum;
- consistency polish: the optimum on model m must be at least as good as any signal we know on m.
  The first polish round re-optimises every model briefly (local CMA-ES), starting from the
  best on it of the nine optima and of their freeplay-compensated copies
  (``transfer_candidates``); later rounds (``polish_rounds`` in all) retry, with the full
  budget plus one instance and twice the screening, both families and fresh random points
  besides those candidates, the models whose own optimum another psi beats on them, or which
  are infeasible or an outlier (> ``OUTLIER_FACTOR`` x the grid's median).
  A polished cell keeps its new signal only if it is better on its own model; the cells
  improved so are reported.

Resumable: each stage of each part (optimised cells, each polish round, the Fig. 10 points, the
speed check) is checkpointed atomically in ``<out>/cache/*.json`` under a key of the settings;
a rerun with the same settings reuses them, with other settings recomputes.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.optimise import (
    MISS_OFFSET,
    OptimiseConfig,
    Problem,
    evaluate,
    make_spec,
    model_dict,
    optimise_many,
    sample_rows,
    simulate_signal,
)
from baselines.sinusoid import SignalBounds, SymmetricTwoPulseFamily, TwoPulseFamily
from steer_env.batch import RunSpec, control_segments
from steer_env.io import atomic_savefig, atomic_write_json, atomic_write_text
from steer_env.params import FREEPLAY_GRID_RAD, FRICTION_GRID_NM, SteeringParams
from steer_env.provenance import provenance
from steer_env.simulate import TERM_NAMES, SimResult
from steer_env.tracks import DEFAULT_SPEED_KMH, overtaking

MANOEUVRES = {"avoiding": "iso3888-2", "overtaking": "overtaking"}
# The paper's Fig. 12: Jw of the nominal optimum on the nominal model (its own 12-DOF car).
PAPER_NOMINAL_JW = {"avoiding": 32.466, "overtaking": 4.659}
INF_SIGN = "∞"

# Budgets: both manoeuvres' nine optimisations together should take about a minute on 2 cores
# (an overtaking run simulates ~19 s of driving, an avoiding run ~6 s).
FIG12_CONFIGS = {
    "avoiding": OptimiseConfig(popsize=12, n_starts=2, max_generations=100, n_screen=128,
                               screen_sigma0=0.15, patience=15),
    "overtaking": OptimiseConfig(popsize=12, n_starts=2, max_generations=60, n_screen=128,
                                 screen_sigma0=0.15, patience=15),
}
POLISH_CONFIG = OptimiseConfig(popsize=10, n_starts=2, max_generations=30, n_screen=0,
                               sigma0=0.06, patience=10, min_restart_generations=100)
# Bumped when the protocol changes in a way the settings do not show (invalidates checkpoints).
PROTOCOL_VERSION = 6
# Families searched in the first stage, per manoeuvre. In trial runs with both, the symmetric
# subfamily won all nine overtaking cells (then refined in 6-D by the polish) and five of nine
# avoiding cells, so overtaking's first stage searches the symmetric family only.
MAIN_FAMILIES = {"avoiding": ("full", "symmetric"), "overtaking": ("symmetric",)}
# A cell whose own optimum is this many times the grid's median is re-optimised (polish).
OUTLIER_FACTOR = 1.25
FIG10_CONFIG = OptimiseConfig(popsize=12, n_starts=2, max_generations=100, n_screen=192,
                              screen_sigma0=0.15, patience=15)
FIG10_CORRIDORS_M = (100.0, 150.0, 200.0, 300.0)
FIG10_SPEEDS_KMH = (60.0, 80.0, 100.0, 120.0)
SPEED_CHECK_KMH = (30.0, 35.0, 40.0, 45.0, 50.0)


@dataclass(frozen=True)
class GridCell:
    """One model of the 3 x 3 grid; ``no`` 1..9 as in the paper's Fig. 12."""

    no: int
    freeplay_rad: float
    friction_nm: float

    @property
    def steering(self) -> SteeringParams:
        return SteeringParams(freeplay_rad=self.freeplay_rad,
                              friction_kinetic_nm=self.friction_nm)

    @property
    def label(self) -> str:
        return f"No {self.no}: freeplay {self.freeplay_rad:.2f} rad, friction " \
               f"{self.friction_nm:.2f} Nm"


def grid_cells() -> list[GridCell]:
    """The nine models, No = 3 i + j + 1 for freeplay_i, friction_j."""
    return [GridCell(3 * i + j + 1, fp, fr)
            for i, fp in enumerate(FREEPLAY_GRID_RAD) for j, fr in enumerate(FRICTION_GRID_NM)]


def manoeuvre_spec(manoeuvre: str, cell: GridCell | None = None,
                   speed_kmh: float | None = None) -> RunSpec:
    """The run of a manoeuvre ('avoiding' or 'overtaking') on a grid model (None: nominal)."""
    if manoeuvre not in MANOEUVRES:
        raise ValueError(f"manoeuvre = {manoeuvre!r} is unknown: allowed {sorted(MANOEUVRES)}")
    track = MANOEUVRES[manoeuvre]
    speed = DEFAULT_SPEED_KMH[track] if speed_kmh is None else speed_kmh
    return make_spec(track, speed, steering=None if cell is None else cell.steering)


def grid_family(manoeuvre: str, speed_kmh: float | None = None) -> TwoPulseFamily:
    """One two-pulse family for all nine models: bounds of the model with the largest dead zone."""
    widest = GridCell(9, max(FREEPLAY_GRID_RAD), max(FRICTION_GRID_NM))
    return TwoPulseFamily(SignalBounds.for_spec(manoeuvre_spec(manoeuvre, widest, speed_kmh)))


# --- checkpoints ----------------------------------------------------------------------------------
def settings_key(**settings: Any) -> str:
    """A short hash of JSON-able settings (the checkpoint key)."""
    blob = json.dumps(settings, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _load_checkpoint(path: Path, key: str) -> dict[str, Any] | None:
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    return data if data.get("key") == key else None


# --- Fig. 12 ----------------------------------------------------------------------------------
@dataclass
class CrossTable:
    """Signal s (row, cell No s+1) applied to model m (column): arrays of shape (9, 9)."""

    jw: NDArray[np.float64]
    terms: NDArray[np.float64]  # (9, 9, 3)
    feasible: NDArray[np.bool_]
    failure: list[list[str | None]]
    miss: NDArray[np.float64]
    a_y_max: NDArray[np.float64]

    @property
    def own(self) -> NDArray[np.float64]:
        """Jw of each optimum on its own model, (9,)."""
        return np.diag(self.jw).copy()


def cross_evaluate(params: Sequence[NDArray[np.float64]], specs: Sequence[RunSpec],
                   family: TwoPulseFamily, signal_dt: float, dt: float) -> CrossTable:
    """Every signal (parameter rows) on every spec, in one kernel call."""
    n = len(params)
    m = len(specs)
    all_specs = [specs[j] for _ in range(n) for j in range(m)]
    x = np.repeat(np.asarray(params, dtype=np.float64), m, axis=0)
    sig = sample_rows(family, x, control_segments(all_specs, signal_dt), signal_dt)
    ev = evaluate(sig, all_specs, signal_dt, dt)
    return CrossTable(
        jw=ev.jw.reshape(n, m),
        terms=ev.terms.reshape(n, m, 3),
        feasible=ev.feasible.reshape(n, m),
        failure=[ev.failure[i * m:(i + 1) * m] for i in range(n)],
        miss=ev.miss.reshape(n, m),
        a_y_max=ev.a_y_max.reshape(n, m),
    )


@dataclass
class Fig12Result:
    """The protocol's outcome for one manoeuvre."""

    manoeuvre: str
    speed_kmh: float
    cells: list[GridCell]
    params: list[NDArray[np.float64]]
    table: CrossTable
    runs: list[SimResult]
    stages: list[dict[str, Any]]
    family: TwoPulseFamily
    config: OptimiseConfig
    wall_s: float
    polished: list[int] = field(default_factory=list)


def run_fig12(
    manoeuvre: str,
    out_dir: str | Path,
    seed: int = 0,
    speed_kmh: float | None = None,
    config: OptimiseConfig | None = None,
    polish: OptimiseConfig = POLISH_CONFIG,
    polish_rounds: int = 4,
    progress: bool = False,
    force: bool = False,
    log: Callable[[str], None] = print,
) -> Fig12Result:
    """Optimise psi_ij on the nine models, polish, and cross-evaluate (checkpointed).

    ``config``: the budget of the nine optimisations (default ``FIG12_CONFIGS[manoeuvre]``);
    ``polish``: that of each polish round.
    """
    t0 = time.perf_counter()
    config = config or FIG12_CONFIGS[manoeuvre]
    cells = grid_cells()
    spec0 = manoeuvre_spec(manoeuvre, None, speed_kmh)
    speed = spec0.speed_kmh
    specs = [manoeuvre_spec(manoeuvre, c, speed) for c in cells]
    fam = grid_family(manoeuvre, speed)
    key = settings_key(part="fig12", version=PROTOCOL_VERSION, manoeuvre=manoeuvre,
                       speed=speed, seed=seed, config=config.as_dict(), polish=polish.as_dict(),
                       polish_rounds=polish_rounds, bounds=fam.bounds.__dict__,
                       models=[model_dict(s) for s in specs])
    ck_path = Path(out_dir) / "cache" / f"fig12_{manoeuvre}.json"
    ck = None if force else _load_checkpoint(ck_path, key)
    stages: list[dict[str, Any]] = [] if ck is None else ck["stages"]

    def save() -> None:
        atomic_write_json(ck_path, {"key": key, "stages": stages,
                                    "provenance": provenance(seed=seed)})

    cfg = OptimiseConfig(**{**config.as_dict(), "seed": seed})
    if not stages:
        # each model twice, concurrently: the full 6-D family and the symmetric 4-D one (a
        # faster search that finds the narrow optima of the overtaking models with freeplay
        # and friction); the better of the two is the cell's optimum
        fams = {"full": fam, "symmetric": SymmetricTwoPulseFamily(fam.bounds)}
        kinds = MAIN_FAMILIES[manoeuvre]
        problems = [Problem(spec=s, family=fams[kind], seed=seed * 1000 + k * 50 + c.no,
                            label=c.label)
                    for k, kind in enumerate(kinds) for s, c in zip(specs, cells, strict=True)]
        res = optimise_many(problems, cfg, progress=f"{manoeuvre}: 9 models" if progress
                            else False, resimulate=False)
        n = len(cells)
        best = [min(res[i::n], key=_rank) for i in range(n)]
        stages.append({"stage": "optimised", "wall_s": res[0].wall_s, "families": list(kinds),
                       "symmetric_won": [c.no for i, c in enumerate(cells) if "symmetric" in kinds
                                         and best[i].params[1] == best[i].params[4]
                                         and best[i].params[2] == best[i].params[5]],
                       "cells": [_cell_record(c, r.params, r.evaluations, r.restarts)
                                 for c, r in zip(cells, best, strict=True)]})
        save()
        log(f"{manoeuvre}: optimised 9 models in {res[0].wall_s:.1f} s")
    params = [np.asarray(c["params"], dtype=np.float64) for c in stages[-1]["cells"]]
    table = cross_evaluate(params, specs, fam, cfg.signal_dt, cfg.dt)
    polished: list[int] = sorted({n for st in stages[1:] for n in st.get("improved", [])})
    done_rounds = len(stages) - 1
    while done_rounds < polish_rounds:
        # round 1 polishes every cell locally (transfer between models); later rounds retry
        # the misses with the full budget, from the transfer candidates and fresh random points
        need = list(range(len(cells))) if done_rounds == 0 else _cells_to_polish(table)
        if not need:
            break
        done_rounds += 1
        retry = {**config.as_dict(), "n_starts": config.n_starts + 1,
                 "n_screen": 2 * config.n_screen}
        pcfg = OptimiseConfig(**{**(polish.as_dict() if done_rounds == 1 else retry),
                                 "seed": seed})
        fams = (fam,) if done_rounds == 1 else (fam, SymmetricTwoPulseFamily(fam.bounds))
        problems = []
        for k, f in enumerate(fams):
            for m in need:
                u0 = fam.encode(transfer_candidates(params, cells, cells[m]))
                if k == 1:  # the symmetric family's (t1, A, f, gap): the first pulse's
                    u0 = u0[:, :4]
                problems.append(Problem(spec=specs[m], family=f,
                                        seed=seed * 1000 + 100 * done_rounds + 50 * k
                                        + cells[m].no, label=cells[m].label, x0=u0))
        res_all = optimise_many(problems, pcfg, progress=f"{manoeuvre}: polish {done_rounds}"
                                if progress else False, resimulate=False)
        n = len(need)
        res = [min(res_all[i::n], key=_rank) for i in range(n)]
        new_cells = [dict(c) for c in stages[-1]["cells"]]
        improved = []
        for m, r in zip(need, res, strict=True):
            # (1e-9: the own signal, re-encoded, may come back with a last-bit difference)
            better = r.jw < table.jw[m, m] * (1.0 - 1e-9) or (
                not np.isfinite(table.jw[m, m]) and r.miss < table.miss[m, m] * (1.0 - 1e-9))
            if better:
                new_cells[m] = _cell_record(cells[m], r.params, r.evaluations, r.restarts)
                improved.append(cells[m].no)
        stages.append({"stage": f"polish {done_rounds}", "wall_s": res[0].wall_s,
                       "polished": [cells[m].no for m in need], "improved": improved,
                       "cells": new_cells})
        save()
        log(f"{manoeuvre}: polish round {done_rounds} on cells "
            f"{[cells[m].no for m in need]} in {res[0].wall_s:.1f} s, improved {improved}")
        polished = sorted(set(polished) | set(improved))
        params = [np.asarray(c["params"], dtype=np.float64) for c in new_cells]
        table = cross_evaluate(params, specs, fam, cfg.signal_dt, cfg.dt)
    runs = [simulate_signal(fam.signal(p), s, cfg.signal_dt, cfg.dt)
            for p, s in zip(params, specs, strict=True)]
    for i, r in enumerate(runs):  # simulate() and the batched kernel agree exactly
        if not (r.jw == table.jw[i, i] or (math.isinf(r.jw) and math.isinf(table.jw[i, i]))):
            raise RuntimeError(f"cell {i + 1}: simulate gave {r.jw!r}, the batch "
                               f"{table.jw[i, i]!r}")
    return Fig12Result(manoeuvre, speed, cells, params, table, runs, stages, fam, cfg,
                       time.perf_counter() - t0, polished)


def transfer_candidates(params: Sequence[NDArray[np.float64]], cells: Sequence[GridCell],
                        target: GridCell) -> NDArray[np.float64]:
    """Starting signals for ``target``: every cell's optimum as it is; with both amplitudes
    shifted by the freeplay difference (a dead zone of e0 eats about e0 of a pulse's amplitude:
    the optima found grow by about that much); and the parameter-wise midpoint of every pair
    of optima (a model between two others often has its optimum between theirs).
    Shape (2 n + n (n - 1) / 2, 6).
    """
    out = []
    ps = [np.asarray(p, dtype=np.float64) for p in params]
    for p, c in zip(ps, cells, strict=True):
        out.append(p)
        q = p.copy()
        shift = target.freeplay_rad - c.freeplay_rad
        q[1] = max(q[1] + shift, 1e-3)
        q[4] = max(q[4] + shift, 1e-3)
        out.append(q)
    for a in range(len(ps)):
        for b in range(a + 1, len(ps)):
            out.append(0.5 * (ps[a] + ps[b]))
    return np.array(out)


def _rank(r: Any) -> float:
    """An OptimResult's ranking value: Jw if feasible, else behind all feasible by its miss."""
    return float(r.jw) if r.feasible else MISS_OFFSET * (1.0 + float(r.miss))


def _cell_record(cell: GridCell, params: NDArray[np.float64], evaluations: int,
                 restarts: int) -> dict[str, Any]:
    return {"no": cell.no, "freeplay_rad": cell.freeplay_rad, "friction_nm": cell.friction_nm,
            "params": [float(v) for v in params], "evaluations": int(evaluations),
            "restarts": int(restarts)}


def _cells_to_polish(table: CrossTable, rel: float = 1e-9) -> list[int]:
    """Models whose own optimum the optimiser evidently missed: beaten on that model by another
    cell's signal, infeasible, or more than ``OUTLIER_FACTOR`` times the median own Jw."""
    own = table.own
    fin = own[np.isfinite(own)]
    med = float(np.median(fin)) if fin.size else math.inf
    out = []
    for m in range(table.jw.shape[1]):
        best = float(np.min(table.jw[:, m]))
        o = float(own[m])
        beaten = math.isfinite(best) and best < o * (1.0 - rel)
        if beaten or not math.isfinite(o) or o > OUTLIER_FACTOR * med:
            out.append(m)
    return out


# --- tables --------------------------------------------------------------------------------------
def fmt_jw(v: float, digits: int = 3) -> str:
    """Jw with ``digits`` decimals, inf as the infinity sign."""
    return f"{v:.{digits}f}" if math.isfinite(v) else INF_SIGN


def _signal_text(p: NDArray[np.float64]) -> str:
    t1, a1, f1, t2, a2, f2 = (float(v) for v in p)
    return (f"t1 {t1:.3f} s, A1 {a1:.3f} rad, f1 {f1:.3f} Hz; "
            f"t2 {t2:.3f} s, A2 {a2:.3f} rad, f2 {f2:.3f} Hz")


def _model_index(fp_i: int, fr_j: int) -> int:
    return 3 * fp_i + fr_j


def fig12_markdown(res: Fig12Result, command: str) -> str:
    """Fig. 12's layout: per optimal signal, a friction x freeplay block of Jw on every model."""
    t = res.table
    fp_head = " | ".join(f"{fp:.2f}" for fp in FREEPLAY_GRID_RAD)
    lines = [
        f"# Fig. 12, {res.manoeuvre} ({MANOEUVRES[res.manoeuvre]} at {res.speed_kmh:g} km/h)",
        "",
        f"Made by `{command}` (commit {_commit()}). Jw of each optimal signal psi_No (optimised "
        "on model No) applied to every model of the grid: rows friction [Nm], columns freeplay "
        f"[rad]; **bold** = the signal's own model; {INF_SIGN} = infeasible (a gate or the road "
        "edge is touched, or a_ymax > 4 m/s^2).",
        "",
        f"| No | Freeplay [rad] | Friction [Nm] | Optimal steering signal | Friction \\ "
        f"Freeplay | {fp_head} |",
        "|---:|---:|---:|---|---:|" + "---:|" * len(FREEPLAY_GRID_RAD),
    ]
    for s, cell in enumerate(res.cells):
        for j, fr in enumerate(FRICTION_GRID_NM):
            vals = []
            for i in range(len(FREEPLAY_GRID_RAD)):
                m = _model_index(i, j)
                txt = fmt_jw(t.jw[s, m])
                vals.append(f"**{txt}**" if m == s else txt)
            head = (f"| {cell.no} | {cell.freeplay_rad:.2f} | {cell.friction_nm:.2f} | "
                    f"{_signal_text(res.params[s])} |") if j == 0 else "| | | | |"
            lines.append(f"{head} {fr:.2f} | " + " | ".join(vals) + " |")
    lines.append("")
    return "\n".join(lines)


def _csv_text(header_lines: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    buf = io.StringIO()
    for h in header_lines:
        buf.write(f"# {h}\n")
    w = csv.writer(buf, lineterminator="\n")
    for r in rows:
        w.writerow(r)
    return buf.getvalue()


def fig12_csv(res: Fig12Result, command: str) -> str:
    """The same layout as CSV: one row per (signal No, model friction), columns per freeplay."""
    t = res.table
    rows: list[list[Any]] = [["no", "freeplay_rad", "friction_nm", "t1_s", "a1_rad", "f1_hz",
                              "t2_s", "a2_rad", "f2_hz", "model_friction_nm"]
                             + [f"jw_model_freeplay_{fp:.2f}" for fp in FREEPLAY_GRID_RAD]]
    for s, cell in enumerate(res.cells):
        for j, fr in enumerate(FRICTION_GRID_NM):
            vals = [fmt_jw(t.jw[s, _model_index(i, j)], 6) for i in range(3)]
            rows.append([cell.no, f"{cell.freeplay_rad:.2f}", f"{cell.friction_nm:.2f}"]
                        + [f"{v:.6f}" for v in res.params[s]] + [f"{fr:.2f}"] + vals)
    return _csv_text(_csv_header(command, res.config.seed, res.manoeuvre, res.speed_kmh), rows)


def fig12_long_csv(res: Fig12Result, command: str) -> str:
    """One row per (signal, model) with the three terms, feasibility, failure and miss."""
    t = res.table
    rows: list[list[Any]] = [["signal_no", "model_no", "model_freeplay_rad", "model_friction_nm",
                              "jw", *TERM_NAMES, "feasible", "failure", "miss",
                              "a_y_max_mps2"]]
    for s in range(9):
        for m, cell in enumerate(res.cells):
            rows.append([s + 1, cell.no, f"{cell.freeplay_rad:.2f}", f"{cell.friction_nm:.2f}",
                         fmt_jw(t.jw[s, m], 6)] + [f"{v:.6f}" for v in t.terms[s, m]]
                        + [bool(t.feasible[s, m]), t.failure[s][m] or "", f"{t.miss[s, m]:.6g}",
                           f"{t.a_y_max[s, m]:.4f}"])
    return _csv_text(_csv_header(command, res.config.seed, res.manoeuvre, res.speed_kmh), rows)


def _csv_header(command: str, seed: int, *what: Any) -> list[str]:
    prov = provenance(command, seed)
    return [f"made by: {command}", f"seed: {seed}; commit: {prov['commit']}; created "
            f"{prov['created_utc']}", "versions: " + ", ".join(f"{k} {v}" for k, v in
                                                            prov["versions"].items()),
            "what: " + " ".join(str(w) for w in what)]


def _commit() -> str:
    return str(provenance()["commit"])[:12]


# --- pattern statistics --------------------------------------------------------------------------
def pattern_stats(res: Fig12Result) -> dict[str, Any]:
    """Numbers the README discusses, all from the cross table."""
    t = res.table
    jw = t.jw
    own = t.own
    cells = res.cells

    def at(fp_i: int, fr_j: int) -> int:
        return _model_index(fp_i, fr_j)

    nominal_row = jw[0]
    feas_count = t.feasible.sum(axis=1)
    fin = np.where(np.isfinite(jw), jw, np.nan)
    with np.errstate(invalid="ignore"):
        mean_fin = np.array([np.nanmean(r) if np.isfinite(r).any() else np.inf for r in fin])
    # Most robust: most models feasible, then lowest mean Jw over the feasible ones.
    robust = sorted(range(9), key=lambda s: (-int(feas_count[s]), float(mean_fin[s])))
    return {
        "own_jw": {c.no: float(own[k]) for k, c in enumerate(cells)},
        "nominal_signal_on_models": {c.no: float(nominal_row[k]) for k, c in enumerate(cells)},
        "feasible_models_per_signal": {c.no: int(feas_count[k]) for k, c in enumerate(cells)},
        "mean_feasible_jw_per_signal": {c.no: float(mean_fin[k]) for k, c in enumerate(cells)},
        "robust_order": [cells[s].no for s in robust],
        "freeplay_effect_nominal_signal": [float(nominal_row[at(i, 0)]) for i in range(3)],
        "friction_effect_nominal_signal": [float(nominal_row[at(0, j)]) for j in range(3)],
        "own_jw_by_freeplay_at_zero_friction": [float(own[at(i, 0)]) for i in range(3)],
        "own_jw_by_friction_at_zero_freeplay": [float(own[at(0, j)]) for j in range(3)],
        "zero_freeplay_signals_feasible": int(feas_count[:3].sum()),
        "other_signals_feasible": int(feas_count[3:].sum()),
        "polished_cells": list(res.polished),
    }


# --- plots ---------------------------------------------------------------------------------------
def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _footer(fig: Any, command: str) -> None:
    fig.text(0.01, 0.002, f"made by: {command}  (commit {_commit()})", fontsize=6,
             color="0.4", ha="left", va="bottom")


def _savefig(fig: Any, path: Path, command: str) -> Path:
    out = atomic_savefig(fig, path, dpi=110, metadata={"Description": f"made by: {command}",
                                                       "Software": "steer-env"})
    _plt().close(fig)
    return out


def plot_fig11(res: Fig12Result, path: Path, command: str) -> Path:
    """Fig. 11 style: the nine optimal signals psi(t) (and p*phi on the own model) in a 3x3."""
    plt = _plt()
    fig, axes = plt.subplots(3, 3, figsize=(12, 8.5), sharex=True, sharey=True)
    for s, (cell, run) in enumerate(zip(res.cells, res.runs, strict=True)):
        ax = axes[s // 3][s % 3]
        p = run.spec.steering.gear_ratio
        ax.plot(run.t, run.psi, lw=1.4, label="psi (steering wheel)")
        ax.plot(run.t, p * run.phi, lw=1.0, ls="--", label="p*phi (wheels, own model)")
        ax.axhline(0.0, color="0.6", lw=0.5)
        ax.set_title(f"No {cell.no}: fp {cell.freeplay_rad:.2f} rad, fr {cell.friction_nm:.2f} "
                     f"Nm\nJw = {fmt_jw(res.table.jw[s, s])}", fontsize=8)
        ax.grid(alpha=0.3)
        if s // 3 == 2:
            ax.set_xlabel("t [s]")
        if s % 3 == 0:
            ax.set_ylabel("[rad]")
    axes[0][0].legend(fontsize=7, loc="best")
    fig.suptitle(f"Optimal steering signals, {res.manoeuvre} ({MANOEUVRES[res.manoeuvre]}, "
                 f"{res.speed_kmh:g} km/h)", fontsize=11)
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    _footer(fig, command)
    return _savefig(fig, path, command)


def plot_paths(res: Fig12Result, path: Path, command: str) -> Path:
    """The nine optimal paths, each on its own model, over the track, plus a_y(t)."""
    from steer_env.plotting import draw_track

    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(11, 8), gridspec_kw={"height_ratios": [1.4, 1]})
    track = res.runs[0].spec.track
    assert track is not None
    draw_track(axes[0], track)
    for cell, run in zip(res.cells, res.runs, strict=True):
        lab = f"No {cell.no} (Jw {fmt_jw(run.jw)})"
        axes[0].plot(run.x, run.y, lw=1.0, label=lab)
        axes[1].plot(run.t, run.a_y, lw=1.0, label=lab)
    lim = res.runs[0].spec.criterion.a_y_limit_mps2
    for sgn in (1, -1):
        axes[1].axhline(sgn * lim, color="r", lw=0.8, ls=":")
    axes[0].set(xlabel="X [m]", ylabel="Y [m]")
    axes[1].set(xlabel="t [s]", ylabel="a_y [m/s^2]")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3, loc="best")
    fig.suptitle(f"Optimal paths on their own models, {res.manoeuvre} "
                 f"({res.speed_kmh:g} km/h)", fontsize=11)
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    _footer(fig, command)
    return _savefig(fig, path, command)


def write_fig12(res: Fig12Result, out_dir: str | Path, command: str) -> list[Path]:
    """Tables (md, csv, long csv), the two plots and a JSON of one manoeuvre."""
    out = Path(out_dir)
    m = res.manoeuvre
    paths = [
        atomic_write_text(out / f"fig12_{m}.md", fig12_markdown(res, command)),
        atomic_write_text(out / f"fig12_{m}.csv", fig12_csv(res, command)),
        atomic_write_text(out / f"fig12_{m}_long.csv", fig12_long_csv(res, command)),
        plot_fig11(res, out / f"fig11_{m}.png", command),
        plot_paths(res, out / f"paths_{m}.png", command),
    ]
    t = res.table
    data = {
        "provenance": provenance(command, res.config.seed),
        "manoeuvre": m,
        "track": MANOEUVRES[m],
        "speed_kmh": res.speed_kmh,
        "signal_dt_s": res.config.signal_dt,
        "dt_s": res.config.dt,
        "optimise_config": res.config.as_dict(),
        "bounds": res.family.bounds.__dict__,
        "cells": [{"no": c.no, "freeplay_rad": c.freeplay_rad, "friction_nm": c.friction_nm,
                   "params": res.family.describe(p),
                   "own_jw": fmt_jw(t.jw[k, k], 9),
                   "own_terms": dict(zip(TERM_NAMES, (float(v) for v in t.terms[k, k]),
                                         strict=True)),
                   "own_a_y_max_mps2": float(t.a_y_max[k, k]),
                   "own_d_min_m": float(res.runs[k].d_min)}
                  for k, (c, p) in enumerate(zip(res.cells, res.params, strict=True))],
        "jw_signal_by_model": [[fmt_jw(v, 9) for v in row] for row in t.jw],
        "stages": [{k: v for k, v in st.items() if k != "cells"} for st in res.stages],
        "pattern": pattern_stats(res),
        "wall_s": res.wall_s,
    }
    paths.append(atomic_write_json(out / f"fig12_{m}.json", data))
    return paths


# --- Fig. 10 -------------------------------------------------------------------------------------
@dataclass
class Fig10Point:
    corridor_m: float
    speed_kmh: float
    params: NDArray[np.float64]
    jw: float
    terms: dict[str, float]
    a_y_max: float
    feasible: bool


def run_fig10(
    out_dir: str | Path,
    corridors_m: Sequence[float] = FIG10_CORRIDORS_M,
    speeds_kmh: Sequence[float] = FIG10_SPEEDS_KMH,
    seed: int = 0,
    config: OptimiseConfig = FIG10_CONFIG,
    progress: bool = False,
    force: bool = False,
    log: Callable[[str], None] = print,
) -> tuple[list[Fig10Point], float]:
    """Optimal two-pulse signals for overtaking on the nominal model over corridor L x speed V.

    Checkpointed per point; missing points are optimised concurrently. Returns the points
    (corridor-major) and the wall time [s].
    """
    t0 = time.perf_counter()
    cfg = OptimiseConfig(**{**config.as_dict(), "seed": seed})
    ck_path = Path(out_dir) / "cache" / "fig10.json"
    key = settings_key(part="fig10", seed=seed, config=cfg.as_dict())
    ck = None if force else _load_checkpoint(ck_path, key)
    points: dict[str, Any] = {} if ck is None else ck["points"]
    grid = [(float(L), float(V)) for L in corridors_m for V in speeds_kmh]
    todo = [(L, V) for L, V in grid if f"{L:g}@{V:g}" not in points]
    if todo:
        problems = []
        for L, V in todo:
            spec = make_spec(overtaking(corridor_m=L), V)
            problems.append(Problem(spec=spec, family=TwoPulseFamily(SignalBounds.for_spec(spec)),
                                    seed=seed * 1000 + 500 + int(L) * 7 + int(V),
                                    label=f"L {L:g} m, V {V:g} km/h"))
        res = optimise_many(problems, cfg, progress="fig10" if progress else False,
                            resimulate=False)
        for (L, V), r in zip(todo, res, strict=True):
            points[f"{L:g}@{V:g}"] = {"corridor_m": L, "speed_kmh": V,
                                      "params": [float(v) for v in r.params],
                                      "jw": fmt_jw(r.jw, 9), "terms": r.terms,
                                      "a_y_max": r.a_y_max, "feasible": r.feasible}
        atomic_write_json(ck_path, {"key": key, "points": points, "wall_s": res[0].wall_s,
                                    "provenance": provenance(seed=seed)})
        log(f"fig10: optimised {len(todo)} points in {res[0].wall_s:.1f} s")
    out = []
    for L, V in grid:
        p = points[f"{L:g}@{V:g}"]
        jw = p["jw"]
        out.append(Fig10Point(L, V, np.asarray(p["params"]),
                              math.inf if jw == INF_SIGN else float(jw), dict(p["terms"]),
                              float(p["a_y_max"]), bool(p["feasible"])))
    return out, time.perf_counter() - t0


def write_fig10(points: Sequence[Fig10Point], out_dir: str | Path, command: str,
                seed: int) -> list[Path]:
    """fig10.csv and fig10.png: optimal amplitudes and frequencies against L and V."""
    out = Path(out_dir)
    rows: list[list[Any]] = [["corridor_m", "speed_kmh", "t1_s", "a1_rad", "f1_hz", "t2_s",
                              "a2_rad", "f2_hz", "jw", *TERM_NAMES, "a_y_max_mps2", "feasible"]]
    for p in points:
        rows.append([f"{p.corridor_m:g}", f"{p.speed_kmh:g}"] + [f"{v:.6f}" for v in p.params]
                    + [fmt_jw(p.jw, 6)] + [f"{p.terms[n]:.6f}" for n in TERM_NAMES]
                    + [f"{p.a_y_max:.4f}", p.feasible])
    csv_path = atomic_write_text(out / "fig10.csv", _csv_text(
        _csv_header(command, seed, "overtaking, nominal model: optimal two-pulse parameters"),
        rows))
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    # left column: against L, one line per speed; right column: against V, one line per L;
    # top row A1 (params[1]), bottom row f1 (params[2])
    for col, group, along, marker, label in (
        (0, "speed_kmh", "corridor_m", "o-", "V {:g} km/h"),
        (1, "corridor_m", "speed_kmh", "s-", "L {:g} m"),
    ):
        for g in sorted({getattr(p, group) for p in points}):
            pts = [p for p in points if getattr(p, group) == g and p.feasible]
            if not pts:
                continue
            xs = [getattr(p, along) for p in pts]
            for row, k in ((0, 1), (1, 2)):
                axes[row][col].plot(xs, [p.params[k] for p in pts], marker,
                                    label=label.format(g))
    axes[0][0].set(ylabel="A1 [rad]", title="amplitude vs corridor length")
    axes[1][0].set(ylabel="f1 [Hz]", xlabel="corridor L [m]", title="frequency vs corridor length")
    axes[0][1].set(ylabel="A1 [rad]", title="amplitude vs speed")
    axes[1][1].set(ylabel="f1 [Hz]", xlabel="speed V [km/h]", title="frequency vs speed")
    for row in axes:
        for ax in row:
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
    fig.suptitle("Fig. 10: optimal first-pulse amplitude and frequency, overtaking, nominal "
                 "model (infeasible points left out)", fontsize=10)
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    _footer(fig, command)
    return [csv_path, _savefig(fig, out / "fig10.png", command)]


# --- default speeds -------------------------------------------------------------------------------
def run_speed_check(
    out_dir: str | Path,
    speeds_kmh: Sequence[float] = SPEED_CHECK_KMH,
    seed: int = 0,
    config: OptimiseConfig = FIG12_CONFIGS["avoiding"],
    progress: bool = False,
    force: bool = False,
    log: Callable[[str], None] = print,
) -> tuple[list[dict[str, Any]], float]:
    """Is avoiding (ISO 3888-2) feasible on the nominal model at each speed? (checkpointed)"""
    t0 = time.perf_counter()
    cfg = OptimiseConfig(**{**config.as_dict(), "seed": seed})
    ck_path = Path(out_dir) / "cache" / "speeds.json"
    key = settings_key(part="speeds", seed=seed, config=cfg.as_dict())
    ck = None if force else _load_checkpoint(ck_path, key)
    points: dict[str, Any] = {} if ck is None else ck["points"]
    todo = [float(v) for v in speeds_kmh if f"{float(v):g}" not in points]
    if todo:
        problems = []
        for v in todo:
            spec = manoeuvre_spec("avoiding", None, v)
            problems.append(Problem(spec=spec, family=TwoPulseFamily(SignalBounds.for_spec(spec)),
                                    seed=seed * 1000 + 900 + int(v), label=f"{v:g} km/h"))
        res = optimise_many(problems, cfg, progress="speeds" if progress else False,
                            resimulate=False)
        for v, r in zip(todo, res, strict=True):
            points[f"{v:g}"] = {"speed_kmh": v, "jw": fmt_jw(r.jw, 9), "feasible": r.feasible,
                                "failure": r.failure, "miss": r.miss, "a_y_max": r.a_y_max,
                                "terms": r.terms, "params": [float(a) for a in r.params]}
        atomic_write_json(ck_path, {"key": key, "points": points, "wall_s": res[0].wall_s,
                                    "provenance": provenance(seed=seed)})
        log(f"speeds: optimised {len(todo)} speeds in {res[0].wall_s:.1f} s")
    return [points[f"{float(v):g}"] for v in speeds_kmh], time.perf_counter() - t0


def write_speed_check(rows_in: Sequence[dict[str, Any]], out_dir: str | Path, command: str,
                      seed: int) -> Path:
    rows: list[list[Any]] = [["track", "speed_kmh", "best_jw", "feasible", "failure", "miss",
                              "a_y_max_mps2"]]
    for p in rows_in:
        rows.append(["iso3888-2", f"{p['speed_kmh']:g}", p["jw"], p["feasible"],
                     p["failure"] or "", f"{p['miss']:.6g}", f"{p['a_y_max']:.4f}"])
    return atomic_write_text(Path(out_dir) / "speeds.csv", _csv_text(
        _csv_header(command, seed, "avoiding: best Jw found on the nominal model per speed"),
        rows))


# --- README --------------------------------------------------------------------------------------
# The paper's Fig. 12, nominal signal (No 1) row: friction 0 across freeplay 0 / 0.05 / 0.10, and
# freeplay 0 across friction 0 / 4.05 / 8.10 (its own car and 12-DOF model).
PAPER_NOMINAL_SIGNAL = {
    "overtaking": {"freeplay": (4.659, 6.569, 32.148), "friction": (4.659, 4.659, 4.562)},
    "avoiding": {"freeplay": (32.466, 32.506, 32.656), "friction": (32.466, 32.466, 32.469)},
}


def neighbour_effects(table: CrossTable) -> dict[str, dict[str, float]]:
    """How Jw changes between grid neighbours, for all nine signals.

    Pairs of models that differ in one step of freeplay (same friction), or one step of friction
    (same freeplay): 6 pairs per signal, 54 per parameter. ``flips``: pairs where feasibility
    changes; ``median_rel_change``: median |dJw| / Jw over pairs feasible on both sides.
    """
    out: dict[str, dict[str, float]] = {}
    for name, pairs in (
        ("freeplay", [(_model_index(i, j), _model_index(i + 1, j))
                      for i in range(2) for j in range(3)]),
        ("friction", [(_model_index(i, j), _model_index(i, j + 1))
                      for i in range(3) for j in range(2)]),
    ):
        flips = 0
        rel = []
        for s in range(table.jw.shape[0]):
            for a, b in pairs:
                fa, fb = table.feasible[s, a], table.feasible[s, b]
                if fa != fb:
                    flips += 1
                elif fa and fb:
                    ja, jb = table.jw[s, a], table.jw[s, b]
                    rel.append(abs(jb - ja) / min(ja, jb))
        out[name] = {"pairs": float(len(pairs) * table.jw.shape[0]), "flips": float(flips),
                     "both_feasible": float(len(rel)),
                     "median_rel_change": float(np.median(rel)) if rel else math.nan}
    return out


def _pct(v: float) -> str:
    return "n/a" if not math.isfinite(v) else f"{100 * v:.2f} %"


def _jw_text(v: str) -> str:
    """A checkpoint's Jw string to one decimal (the infinity sign kept)."""
    return v if v == INF_SIGN else f"{float(v):.1f}"


def failure_counts(table: CrossTable) -> dict[str, int]:
    """Off-diagonal evaluations (a signal on another model) by outcome."""
    out: dict[str, int] = {"feasible": 0}
    n = table.jw.shape[0]
    for s in range(n):
        for m in range(n):
            if s == m:
                continue
            key = "feasible" if table.feasible[s, m] else str(table.failure[s][m])
            out[key] = out.get(key, 0) + 1
    return out


def _stage_walls(res: Fig12Result) -> str:
    return " + ".join(f"{st['stage']} {st['wall_s']:.1f} s" for st in res.stages)


def readme_text(
    fig12: dict[str, Fig12Result],
    fig10: Sequence[Fig10Point],
    speeds: Sequence[dict[str, Any]],
    walls: dict[str, float],
    command: str,
    seed: int,
    compute_walls: dict[str, float] | None = None,
) -> str:
    """results/paper/README.md: every number below comes from the tables written beside it.

    ``walls``: wall times of this invocation [s]; ``compute_walls``: those recorded when each
    cached part was computed [s].
    """
    prov = provenance(command, seed)
    L: list[str] = []
    add = L.append
    add("# The paper's Fig. 12 and Fig. 10, reproduced with steer-env")
    add("")
    add(f"Written by `{command}` (seed {seed}, commit `{prov['commit']}`, "
        f"{prov['created_utc']}; " + ", ".join(f"{k} {v}" for k, v in prov["versions"].items())
        + "). Every number here is read from the tables in this folder, which the same command "
        "wrote; rerunning it reproduces them (deterministic for a seed; finished stages are "
        "cached in `cache/`, `--force` recomputes). The hand-written discussion at the end "
        "quotes no number of ours that is not in a generated line above it.")
    add("")
    add("## What was run")
    add("")
    add("- Car and steering: the default single-track car with Magic Formula axles and the "
        "steering system of eq. (13)-(15) (DESIGN.md 2.2-2.3); the grid freeplay "
        f"{list(FREEPLAY_GRID_RAD)} rad x friction {list(FRICTION_GRID_NM)} Nm, static = "
        "kinetic as in the paper; no self-centring torque (k_sc = 0).")
    for m, res in fig12.items():
        c = res.config
        add(f"- {m}: `{MANOEUVRES[m]}` at **{res.speed_kmh:g} km/h** (the manoeuvre's default "
            "speed); constraints: no gate or road edge touched, a_ymax <= 4 m/s^2. Budget per "
            f"model: {c.n_screen} random screening points, then {c.n_starts} CMA-ES instances "
            f"of population {c.popsize} for at most {c.max_generations} generations, over "
            + " and, concurrently, ".join(
                {"full": "the full two-pulse family",
                 "symmetric": "its symmetric subfamily (A2 = A1, f2 = f1)"}[k]
                for k in res.stages[0].get("families", ("full", "symmetric")))
            + " (the polish rounds then work in the full family).")
    c0 = next(iter(fig12.values())).config
    add(f"- Signal: the two-pulse family (t1, A1, f1, t2, A2, f2) sampled every "
        f"{c0.signal_dt:g} s (linear in between), physics step {c0.dt:g} s; all nine models of "
        "a manoeuvre share one set of bounds and are optimised concurrently (one kernel call "
        "per generation). Then polish rounds (`baselines/paper.py`): every model is re-optimised "
        "locally from the best on it of the nine optima, their freeplay-compensated copies and "
        "pairwise midpoints; models still beaten by another cell's signal, infeasible or "
        f"outliers (> {OUTLIER_FACTOR} x the median) are retried with the full budget, one more "
        "instance and twice the screening.")
    add("")
    add("Files: `fig12_<manoeuvre>.md` / `.csv` (Fig. 12's layout), `fig12_<manoeuvre>_long.csv` "
        "(every signal on every model with the three terms, failure and miss), "
        "`fig12_<manoeuvre>.json`, `fig11_<manoeuvre>.png` (the nine optimal signals, Fig. 11 "
        "style), `paths_<manoeuvre>.png`, `fig10.csv` / `fig10.png`, `speeds.csv`.")
    add("")
    add("## Default speeds")
    add("")
    add("| avoiding (ISO 3888-2) speed [km/h] | best Jw found, nominal model | failure | "
        "a_ymax [m/s^2] |")
    add("|---:|---:|---|---:|")
    for p in speeds:
        jw = p["jw"] if p["jw"] == INF_SIGN else f"{float(p['jw']):.3f}"
        add(f"| {p['speed_kmh']:g} | {jw} | {p['failure'] or '-'} | {p['a_y_max']:.3f} |")
    add("")
    feas_speeds = [f"{p['speed_kmh']:g}" for p in speeds if p["feasible"]]
    add(f"A feasible avoiding manoeuvre was found at {', '.join(feas_speeds) or 'no speed'} "
        f"km/h in this check; the default {fig12['avoiding'].speed_kmh:g} km/h is used "
        f"(DESIGN.md 3). Overtaking runs at {fig12['overtaking'].speed_kmh:g} km/h with "
        "L = 200 m; its optimum at other speeds and corridor lengths is in `fig10.csv` (all "
        f"{sum(p.feasible for p in fig10)} of {len(fig10)} points feasible).")
    add("")
    add("## Optimal Jw on the nominal model")
    add("")
    add("| manoeuvre | Jw (ours) | steering | precision | comfort | a_ymax [m/s^2] | d_min [m] | "
        "Jw (paper, its own car) |")
    add("|---|---:|---:|---:|---:|---:|---:|---:|")
    for m, res in fig12.items():
        r = res.runs[0]
        t = res.table.terms[0, 0]
        add(f"| {m} | {fmt_jw(res.table.jw[0, 0])} | {t[0]:.3f} | {t[1]:.3f} | {t[2]:.3f} | "
            f"{r.a_y_max:.3f} | {r.d_min:.3f} | {PAPER_NOMINAL_JW[m]} |")
    add("")
    add("## The Fig. 12 pattern, ours beside the paper's")
    add("")
    summary: dict[str, dict[str, Any]] = {}
    for m, res in fig12.items():
        st = pattern_stats(res)
        ne = neighbour_effects(res.table)
        fc = failure_counts(res.table)
        pap = PAPER_NOMINAL_SIGNAL[m]
        own_ay = res.table.a_y_max[np.arange(9), np.arange(9)]
        summary[m] = {"ne": ne, "fc": fc, "st": st, "own_ay": own_ay}
        add(f"### {m}")
        add("")
        add("| nominal signal No 1 on | ours | paper |")
        add("|---|---|---|")
        add("| freeplay 0 / 0.05 / 0.10 rad (friction 0) | "
            + " / ".join(fmt_jw(v) for v in st["freeplay_effect_nominal_signal"]) + " | "
            + " / ".join(f"{v}" for v in pap["freeplay"]) + " |")
        add("| friction 0 / 4.05 / 8.10 Nm (freeplay 0) | "
            + " / ".join(fmt_jw(v) for v in st["friction_effect_nominal_signal"]) + " | "
            + " / ".join(f"{v}" for v in pap["friction"]) + " |")
        add("")
        fe, fr = ne["freeplay"], ne["friction"]
        add(f"- Over all nine signals, one step of **freeplay** flips feasibility in "
            f"{fe['flips']:.0f} of {fe['pairs']:.0f} neighbour pairs (median |dJw|/Jw over the "
            f"{fe['both_feasible']:.0f} pairs feasible on both sides: "
            f"{_pct(fe['median_rel_change'])}); one step of **friction** in {fr['flips']:.0f} "
            f"of {fr['pairs']:.0f} ({fr['both_feasible']:.0f} pairs: "
            f"{_pct(fr['median_rel_change'])}).")
        add("- Own optimum Jw by model No: " + ", ".join(
            f"{k}: {fmt_jw(v)}" for k, v in st["own_jw"].items()) + ".")
        add("- Models on which each signal is feasible (of 9): " + ", ".join(
            f"No {k}: {v}" for k, v in st["feasible_models_per_signal"].items())
            + f". Signals optimised at zero freeplay (No 1-3): "
            f"{st['zero_freeplay_signals_feasible']} of 27 evaluations feasible; the other "
            f"six: {st['other_signals_feasible']} of 54.")
        add("- The 72 off-diagonal evaluations (a signal on another model): " + ", ".join(
            f"{k} {v}" for k, v in sorted(fc.items())) + ".")
        add(f"- a_ymax of the optima on their own models: {np.min(own_ay):.4f} to "
            f"{np.max(own_ay):.4f} m/s^2 (limit 4); within 0.01 of the limit: "
            f"{int(np.sum(own_ay > 3.99))} of 9.")
        a1 = [float(res.params[_model_index(i, 0)][1]) for i in range(3)]
        add("- A1 of the optima at friction 0, freeplay 0 / 0.05 / 0.10 rad: "
            + " / ".join(f"{v:.3f}" for v in a1) + " rad.")
        zf = res.table.feasible[:3]
        summary[m]["zero_same"] = int(zf[:, :3].sum())
        summary[m]["zero_other"] = int(zf[:, 3:].sum())
        summary[m]["a_range"] = (min(float(p[1]) for p in res.params),
                                 max(float(p[1]) for p in res.params))
        add(f"- Zero-freeplay signals (No 1-3) on zero-freeplay models: "
            f"{summary[m]['zero_same']} of 9 feasible; on models with freeplay: "
            f"{summary[m]['zero_other']} of 18.")
        if st["polished_cells"]:
            add(f"- The polish rounds improved cells {st['polished_cells']}.")
        add("")
    add("## Fig. 10: the optimal overtaking signal against corridor length L and speed V")
    add("")
    add("| V [km/h] | A1 [rad] over L | f1 [Hz] over L | Jw over L | t2 - L/V [s] over L |")
    add("|---:|---|---|---|---|")
    for V in sorted({p.speed_kmh for p in fig10}):
        pts = sorted((p for p in fig10 if p.speed_kmh == V and p.feasible),
                     key=lambda p: p.corridor_m)
        if not pts:
            add(f"| {V:g} | - | - | {INF_SIGN} | - |")
            continue

        def rng(vals: list[float], d: int = 3) -> str:
            return f"{min(vals):.{d}f} - {max(vals):.{d}f}"

        add(f"| {V:g} | {rng([p.params[1] for p in pts])} | {rng([p.params[2] for p in pts])} "
            f"| {rng([p.jw for p in pts])} | "
            f"{rng([p.params[3] - p.corridor_m / (V / 3.6) for p in pts], 2)} |")
    Ls = sorted({p.corridor_m for p in fig10})
    add("")
    add(f"L = {', '.join(f'{x:g}' for x in Ls)} m. Our overtaking track keeps the two "
        "transitions at 80 m whatever L, so the pulses themselves hardly depend on L: L only "
        "moves the second pulse later by L/V (last column nearly constant per speed). The "
        "paper's Fig. 10 curves are not public in numbers, so only this structure is compared.")
    add("")
    add("## Discussion: where we agree with the paper, where we differ, and why")
    add("")
    av, ot = summary["avoiding"], summary["overtaking"]
    add(f"**Freeplay strong.** As in the paper, freeplay changes the outcome of a signal much "
        f"more than friction does in avoiding ({av['ne']['freeplay']['flips']:.0f} vs "
        f"{av['ne']['friction']['flips']:.0f} feasibility flips between grid neighbours) and "
        f"also in overtaking ({ot['ne']['freeplay']['flips']:.0f} vs "
        f"{ot['ne']['friction']['flips']:.0f}). Under kinematic excitation a freeplay e0 removes "
        "about e0 of every steering-wheel movement and delays each reversal; friction at the "
        "king-pins only adds a gap of M_T0S/(p K_psiphi) = 8.1/(18 x 115) = 0.004 rad of "
        "steering-wheel angle (eq. 12), 25 times less than the largest freeplay. The optima "
        "compensate by steering more (the A1 lines above).")
    add("")
    weak = ot["ne"]["friction"]["flips"] <= 0.25 * ot["ne"]["freeplay"]["flips"]
    add("**Friction weak?** In avoiding, yes, as the paper says. In overtaking "
        + ("also, by the flip count above." if weak else
           "less so than in the paper: a friction step flips feasibility in "
           f"{ot['ne']['friction']['flips']:.0f} neighbour pairs. ")
        + "The reason is stick-slip with no self-centring torque (k_sc = 0): after a pulse the "
        "wheels stick wherever the aligning moment falls below M_T0S, and with freeplay the gear "
        "does not pull them back, so the car keeps a small yaw rate and drifts across the 200 m "
        "corridor; an open-loop signal tuned on one friction level then meets the lane edge on "
        "another (DESIGN.md 2.2). The paper's overtaking table shows friction effects of the "
        "same kind but much smaller; its model's friction and aligning torques are not public.")
    add("")
    add("**Knife-edge feasibility, and why our Fig. 12 is more diagonal than the paper's.** "
        f"In avoiding the a_ymax constraint is active at {int(np.sum(av['own_ay'] > 3.99))} of "
        "the 9 optima: the optimiser trades precision against lateral acceleration up to the "
        "limit, so a model that turns slightly more sharply (less freeplay; more friction, "
        "which resists the aligning moment that lets the wheels back off) pushes a_ymax past "
        "4 m/s^2 by thousandths (`fig12_avoiding_long.csv`: failure, a_y_max), while a model that "
        "turns less loses precision fast. Off-diagonal outcomes in avoiding: "
        + ", ".join(f"{k} {v}" for k, v in sorted(av["fc"].items()))
        + ". In overtaking a_ymax is far from the limit at most optima and the misses are "
        "boundary contacts (" + ", ".join(f"{k} {v}" for k, v in sorted(ot["fc"].items()))
        + f"): the optimal amplitudes ({ot['a_range'][0]:.2f}-{ot['a_range'][1]:.2f} rad) are "
        "of the order of the freeplay, so a freeplay step changes the lateral shift by a large "
        "fraction. The paper's avoiding "
        "signals stayed feasible on every model with Jw within 1 %, which suggests its optima "
        "had margin to the constraints on its car. A robust variant (optimising with margins, "
        "or the worst case over the grid) is the obvious next step; it is not the paper's "
        "protocol, so it is not done here.")
    add("")
    z = av["st"]["zero_freeplay_signals_feasible"], ot["st"]["zero_freeplay_signals_feasible"]
    o = av["st"]["other_signals_feasible"], ot["st"]["other_signals_feasible"]
    add("**'Optimise on zero freeplay for robustness'.** The paper found the zero-freeplay "
        "optima the most robust. Here the zero-freeplay signals are feasible in "
        f"{z[0]} of 27 (avoiding) and {z[1]} of 27 (overtaking) evaluations, the others in "
        f"{o[0]} and {o[1]} of 54: per signal that is "
        f"{z[0] / 27:.0%} / {z[1] / 27:.0%} against {o[0] / 54:.0%} / {o[1] / 54:.0%}. "
        f"On zero-freeplay models they are feasible in {av['zero_same']} and {ot['zero_same']} "
        f"of 9, on models with freeplay in {av['zero_other']} and {ot['zero_other']} of 18: "
        "with freeplay they steer too little, and are feasible at best with much less "
        "precision, else they meet a cone or the lane edge. "
        + ("So the recommendation holds in the sense that these signals are feasible more "
           "often than the others, " if z[0] / 27 > o[0] / 54 and z[1] / 27 > o[1] / 54 else
           "So the recommendation does not clearly hold here, ")
        + "but not in the paper's sense of staying feasible across the grid: with the "
        "constraints active at the optimum, robustness would have to come from margins rather "
        "than from the choice of the reference model.")
    add("")
    add("**The level of Jw.** Our optimal Jw is not the paper's. Both are dominated by the "
        "precision term w2/d_min^2, set by the gates, the car's width and how closely the car's "
        "dynamics let it follow the ideal line; the paper's car and 12-DOF model (roll, load "
        "transfer, its tyres) are not public, ours is a 1.8 m wide single-track model. Same "
        "order of magnitude, not the same numbers. For scale, our nominal avoiding optimum "
        "by speed (the table above): " + ", ".join(
            f"{p['speed_kmh']:g} km/h {_jw_text(p['jw'])}" for p in speeds)
        + f", against the paper's {PAPER_NOMINAL_JW['avoiding']}.")
    add("")
    add("**Optimiser limits.** The overtaking models with both freeplay and friction have narrow "
        "optima (the drift above makes Jw a rugged function of the signal): budget-limited "
        "searches found different local optima for them in trial runs, which is why the "
        "symmetric subfamily, the transfer starts and the retry rounds exist. A cell's Jw is the "
        "best found, an upper bound on its true optimum; where the grid's own optima are "
        "outliers (see 'Own optimum' above) the optimiser, not the physics, may be the cause.")
    add("")
    add("## Wall times")
    add("")
    for m, res in fig12.items():
        add(f"- Fig. 12 {m}, when computed: {_stage_walls(res)}.")
    if compute_walls:
        add("- When computed: " + ", ".join(f"{k} {v:.1f} s" for k, v in compute_walls.items())
            + ".")
    add("- This invocation (cached stages cost almost nothing): "
        + ", ".join(f"{k} {v:.1f} s" for k, v in walls.items()) + ".")
    add("- On 2 cores shared with other jobs; `python benchmarks/bench_optimise.py` measures "
        "from scratch.")
    add("")
    return "\n".join(L)


def compute_walls(out_dir: str | Path) -> dict[str, float]:
    """Wall times [s] recorded in the fig10 / speeds checkpoints when they were computed."""
    out = {}
    for name in ("fig10", "speeds"):
        p = Path(out_dir) / "cache" / f"{name}.json"
        if p.exists():
            w = json.loads(p.read_text(encoding="utf-8")).get("wall_s")
            if w is not None:
                out[name] = float(w)
    return out
