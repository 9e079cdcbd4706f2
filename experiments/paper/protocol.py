"""The paper's protocols and budgets: Fig. 12 with its polish rounds here, Fig. 10 and the
speed check in ``experiments.paper.points``; the budgets of all three here.

Each runs checkpointed (``experiments.paper.checkpoint``).

Fig. 12 (section 5 of the paper): for each model (freeplay_i, friction_j) of the 3 x 3 grid
(``experiments.paper.cells``), optimise the two-pulse signal psi_ij on that model, then apply
every psi_ij to all nine models: a 9 x 9 table of Jw per manoeuvre (avoiding = ISO 3888-2,
overtaking).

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
speed check) is checkpointed atomically in ``<out>/cache/*.json`` under a key of the settings
(``experiments.paper.checkpoint``); a rerun with the same settings reuses them, with other
settings recomputes, and a corrupt file is named and recomputed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.evaluation import (
    evaluate,
    make_spec,
    model_dict,
    same_jw,
    sample_rows,
    simulate_signal,
)
from baselines.optimise import OptimiseConfig, OptimResult, Problem, optimise_many
from baselines.simplex import SimplexConfig, optimise_grid_simplex
from baselines.sinusoid import SymmetricTwoPulseFamily, TwoPulseFamily
from experiments.paper.cells import (
    MANOEUVRES,
    GridCell,
    grid_cells,
    signal_params,
)
from experiments.paper.checkpoint import (
    Checkpoint,
    check_fields,
    integer,
    integers,
    number,
    settings_key,
    vector,
)
from experiments.paper.variants import DEFAULT, Variant
from steer_env.batch import RunSpec, control_segments
from steer_env.params import VehicleParams
from steer_env.simulate import SimResult
from steer_env.tracks import DEFAULT_SPEED_KMH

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
POLISH_ROUNDS = 4
# The 'paper_precision' variant's optimiser (``baselines.simplex``): a 3-level grid in the six
# two-pulse parameters (729 signals), then a simplex of at most 200 simulations that stops at
# 1 % of each parameter's range and 0.01 in Jw.
SIMPLEX_CONFIG = SimplexConfig(levels=3, max_evaluations=200, xatol=0.01, fatol=0.01)
# Bumped when the protocol changes in a way the settings do not show (invalidates checkpoints).
PROTOCOL_VERSION = 7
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
# (1e-9: a signal re-encoded into the cube may come back with a last-bit difference)
REL_TOL = 1e-9
# The parts' codes in a problem's seed key (``problem_seed``).
FIG12_KEY, FIG10_KEY, SPEEDS_KEY = 12, 10, 2


def problem_seed(seed: int, *key: int) -> int:
    """An optimisation problem's seed: the child of the run's ``seed`` at ``key`` (the part's
    code and the problem's position in it, non-negative integers) in
    ``numpy.random.SeedSequence``'s tree, so that no two problems of any part or run seed share
    a random stream."""
    return int(np.random.SeedSequence(seed, spawn_key=key).generate_state(1)[0])


def manoeuvre_spec(manoeuvre: str, cell: GridCell | None = None,
                   speed_kmh: float | None = None,
                   vehicle: VehicleParams | None = None) -> RunSpec:
    """The run of a manoeuvre ('avoiding' or 'overtaking') on a grid model (None: nominal), with
    the car ``vehicle`` (None: the default single-track car)."""
    if manoeuvre not in MANOEUVRES:
        raise ValueError(f"manoeuvre = {manoeuvre!r} is unknown: allowed {sorted(MANOEUVRES)}")
    track = MANOEUVRES[manoeuvre]
    speed = DEFAULT_SPEED_KMH[track] if speed_kmh is None else speed_kmh
    return make_spec(track, speed, steering=None if cell is None else cell.steering,
                     vehicle=vehicle)


def widest_cell() -> GridCell:
    """The grid's model with the largest dead zone (largest freeplay and friction)."""
    return grid_cells()[-1]


def with_seed(config: OptimiseConfig, seed: int) -> OptimiseConfig:
    """``config`` with another seed."""
    return replace(config, seed=seed)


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
    """The protocol's outcome for one manoeuvre: the nine optima's parameters, their cross
    table, their runs on their own models, the checkpointed stages, the wall time [s], the
    cells (No) that the polish improved and the protocol's variant."""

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
    variant: Variant = DEFAULT


_CELL_FIELDS = {"no": integer, "freeplay_rad": number, "friction_nm": number,
                "params": vector(len(TwoPulseFamily.names)), "evaluations": integer,
                "restarts": integer}


def _check_stage(k: int, stage: Any) -> None:
    """A Fig. 12 checkpoint's stage k (0: the optimised cells, k: polish round k) as written."""
    check_fields(stage, {"stage": str, "wall_s": number, "cells": list,
                         **({"improved": integers} if k else {})})
    want = "optimised" if k == 0 else f"polish {k}"
    if stage["stage"] != want:
        raise ValueError(f"'stage' is {stage['stage']!r}, not {want!r}")
    cells = grid_cells()
    if len(stage["cells"]) != len(cells):
        raise ValueError(f"{len(stage['cells'])} cells, not {len(cells)}")
    for c, rec in zip(cells, stage["cells"], strict=True):
        check_fields(rec, _CELL_FIELDS)
        if rec["no"] != c.no:
            raise ValueError(f"cell No {rec['no']} where No {c.no} belongs")


def _best_of(results: Sequence[OptimResult], n: int) -> list[OptimResult]:
    """Per problem i < n of a batch that lists each problem once per family: the best result."""
    return [min(results[i::n], key=lambda r: r.rank) for i in range(n)]


def run_fig12(
    manoeuvre: str,
    out_dir: str | Path,
    seed: int = 0,
    config: OptimiseConfig | None = None,
    polish: OptimiseConfig = POLISH_CONFIG,
    polish_rounds: int = POLISH_ROUNDS,
    progress: bool = False,
    force: bool = False,
    log: Callable[[str], None] = print,
    variant: Variant = DEFAULT,
    simplex: SimplexConfig = SIMPLEX_CONFIG,
) -> Fig12Result:
    """Optimise psi_ij on the nine models, polish, and cross-evaluate (checkpointed).

    ``config``: the budget of the nine optimisations (default ``FIG12_CONFIGS[manoeuvre]``);
    ``polish``: that of each polish round; ``variant``: the models, criterion, excitation and
    optimiser (``experiments.paper.variants``; default: the reproduction's). With the
    variant's 'grid_simplex' optimiser, ``simplex`` is the budget of every optimisation and
    one polish round (from the transfer candidates) is run.
    """
    t0 = time.perf_counter()
    config = config or FIG12_CONFIGS[manoeuvre]
    use_simplex = variant.optimiser == "grid_simplex"
    if use_simplex:
        polish_rounds = min(polish_rounds, 1)
    cells = grid_cells()
    speed = variant.speed_kmh(manoeuvre)
    specs = [variant.spec(manoeuvre, c) for c in cells]
    opt_specs = [variant.spec(manoeuvre, c, optimise=True) for c in cells]
    fam = variant.family(manoeuvre)
    sym = SymmetricTwoPulseFamily.of(fam)
    extra: dict[str, Any] = {}
    if opt_specs != specs:
        extra["optimise_models"] = [model_dict(s) for s in opt_specs]
    if use_simplex:
        extra["optimiser"] = {"grid_simplex": simplex.as_dict()}
    ck = Checkpoint(Path(out_dir) / "cache" / f"fig12_{manoeuvre}.json", settings_key(
        part="fig12", version=PROTOCOL_VERSION, manoeuvre=manoeuvre, speed=speed, seed=seed,
        config=config.as_dict(), polish=polish.as_dict(), polish_rounds=polish_rounds,
        bounds=fam.bounds.__dict__, models=[model_dict(s) for s in specs], **extra), seed, log)
    stages: list[dict[str, Any]] = [] if force else ck.stages(_check_stage)
    cfg = with_seed(config, seed)

    def optimise(problems: list[Problem], budget: OptimiseConfig, label: str
                 ) -> list[OptimResult]:
        if use_simplex:
            return optimise_grid_simplex(problems, simplex)
        return optimise_many(problems, budget, progress=label if progress else False,
                             resimulate=False)

    if not stages:
        # each model twice, concurrently: the full 6-D family and the symmetric 4-D one (a
        # faster search that finds the narrow optima of the overtaking models with freeplay
        # and friction); the better of the two is the cell's optimum
        fams = {"full": fam, "symmetric": sym}
        kinds = ("full",) if use_simplex else MAIN_FAMILIES[manoeuvre]
        problems = [Problem(spec=s, family=fams[kind], seed=problem_seed(seed, FIG12_KEY, 0, k,
                                                                          c.no), label=c.label)
                    for k, kind in enumerate(kinds)
                    for s, c in zip(opt_specs, cells, strict=True)]
        res = optimise(problems, cfg, f"{manoeuvre}: 9 models")
        best = _best_of(res, len(cells))
        stages.append({"stage": "optimised", "wall_s": res[0].wall_s, "families": list(kinds),
                       "symmetric_won": [c.no for c, r in zip(cells, best, strict=True)
                                         if "symmetric" in kinds and _is_symmetric(r.params)],
                       "cells": [_cell_record(c, r) for c, r in zip(cells, best, strict=True)]})
        ck.save(stages=stages)
        log(f"{manoeuvre}: optimised 9 models in {res[0].wall_s:.1f} s")
    params = _stage_params(stages[-1])
    # the polish compares signals as the optimisations see them (their a_y limit)
    table = cross_evaluate(params, opt_specs, fam, cfg.signal_dt, cfg.dt)
    polished: list[int] = sorted({n for st in stages[1:] for n in st["improved"]})
    done_rounds = len(stages) - 1
    while done_rounds < polish_rounds:
        # round 1 polishes every cell locally (transfer between models); later rounds retry
        # the misses with the full budget, from the transfer candidates and fresh random points
        need = list(range(len(cells))) if done_rounds == 0 else cells_to_polish(table)
        if not need:
            break
        done_rounds += 1
        retry = replace(config, n_starts=config.n_starts + 1, n_screen=2 * config.n_screen)
        pcfg = with_seed(polish if done_rounds == 1 else retry, seed)
        fams_p = (fam,) if done_rounds == 1 else (fam, sym)
        problems = []
        for k, f in enumerate(fams_p):
            for m in need:
                # the full family's unit-cube starts; the symmetric family's coordinates
                # (t1, A, f, gap) are the first pulse's of them
                u0 = fam.encode(transfer_candidates(params, cells, cells[m],
                                                    variant.excitation == "angle"))[:, :f.dim]
                problems.append(Problem(spec=opt_specs[m], family=f,
                                        seed=problem_seed(seed, FIG12_KEY, done_rounds, k,
                                                          cells[m].no),
                                        label=cells[m].label, x0=u0))
        res = _best_of(optimise(problems, pcfg, f"{manoeuvre}: polish {done_rounds}"),
                       len(need))
        new_cells = [dict(c) for c in stages[-1]["cells"]]
        improved = []
        for m, r in zip(need, res, strict=True):
            own, own_miss = table.jw[m, m], table.miss[m, m]
            if r.jw < own * (1.0 - REL_TOL) or (not np.isfinite(own)
                                                 and r.miss < own_miss * (1.0 - REL_TOL)):
                new_cells[m] = _cell_record(cells[m], r)
                improved.append(cells[m].no)
        stages.append({"stage": f"polish {done_rounds}", "wall_s": res[0].wall_s,
                       "polished": [cells[m].no for m in need], "improved": improved,
                       "cells": new_cells})
        ck.save(stages=stages)
        log(f"{manoeuvre}: polish round {done_rounds} on cells "
            f"{[cells[m].no for m in need]} in {res[0].wall_s:.1f} s, improved {improved}")
        polished = sorted(set(polished) | set(improved))
        params = _stage_params(stages[-1])
        table = cross_evaluate(params, opt_specs, fam, cfg.signal_dt, cfg.dt)
    if opt_specs != specs:
        table = cross_evaluate(params, specs, fam, cfg.signal_dt, cfg.dt)
    runs = [simulate_signal(fam.signal(p), s, cfg.signal_dt, cfg.dt)
            for p, s in zip(params, specs, strict=True)]
    for i, r in enumerate(runs):  # simulate() and the batched kernel agree exactly
        if not same_jw(r.jw, table.jw[i, i]):
            raise RuntimeError(f"cell {i + 1}: simulate gave {r.jw!r}, the batch "
                               f"{table.jw[i, i]!r}")
    return Fig12Result(manoeuvre, speed, cells, params, table, runs, stages, fam, cfg,
                       time.perf_counter() - t0, polished, variant)


def _is_symmetric(params: NDArray[np.float64]) -> bool:
    """Both pulses alike (A2 = A1, f2 = f1): a point of the symmetric subfamily."""
    p = signal_params(params)
    return p["a1_rad"] == p["a2_rad"] and p["f1_hz"] == p["f2_hz"]


def _stage_params(stage: Mapping[str, Any]) -> list[NDArray[np.float64]]:
    return [np.asarray(c["params"], dtype=np.float64) for c in stage["cells"]]


def transfer_candidates(params: Sequence[NDArray[np.float64]], cells: Sequence[GridCell],
                        target: GridCell, compensate: bool = True) -> NDArray[np.float64]:
    """Starting signals for ``target``: every cell's optimum as it is; with ``compensate``
    (steering-wheel angle signals) also with both amplitudes shifted by the freeplay difference
    (a dead zone of e0 eats about e0 of a pulse's amplitude: the optima found grow by about
    that much); and the parameter-wise midpoint of every pair of optima (a model between two
    others often has its optimum between theirs). Shape (2 n + n (n - 1) / 2, 6), without
    ``compensate`` (n + n (n - 1) / 2, 6).
    """
    out = []
    ps = [np.asarray(p, dtype=np.float64) for p in params]
    for p, c in zip(ps, cells, strict=True):
        out.append(p)
        if not compensate:
            continue
        q = p.copy()
        shift = target.freeplay_rad - c.freeplay_rad
        for k in _AMPLITUDES:
            q[k] = max(q[k] + shift, 1e-3)
        out.append(q)
    for a in range(len(ps)):
        for b in range(a + 1, len(ps)):
            out.append(0.5 * (ps[a] + ps[b]))
    return np.array(out)


# where the two amplitudes stand in a parameter row
_AMPLITUDES = tuple(TwoPulseFamily.names.index(n) for n in ("a1_rad", "a2_rad"))


def _cell_record(cell: GridCell, r: OptimResult) -> dict[str, Any]:
    return {"no": cell.no, "freeplay_rad": cell.freeplay_rad, "friction_nm": cell.friction_nm,
            "params": [float(v) for v in r.params], "evaluations": int(r.evaluations),
            "restarts": int(r.restarts)}


def cells_to_polish(table: CrossTable, rel: float = REL_TOL) -> list[int]:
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


__all__ = [
    "FIG10_CONFIG",
    "FIG12_CONFIGS",
    "POLISH_CONFIG",
    "CrossTable",
    "Fig12Result",
    "cells_to_polish",
    "cross_evaluate",
    "manoeuvre_spec",
    "run_fig12",
    "transfer_candidates",
]
