"""A coarse grid plus a Nelder-Mead simplex: an optimiser of the precision a 2009 study could
afford (the Fig. 12 protocol's 'paper precision' ablation), beside the CMA-ES of
``baselines.optimise``.

Per problem (``baselines.optimise.Problem``: a run and a signal family on the unit cube):

1. the coarse grid: ``levels`` points per unit-cube coordinate, at ``(k + 1/2) / levels``
   (``levels ** dim`` signals), plus the problem's ``x0`` rows, all problems in one kernel call;
2. from the best of them (by ``baselines.evaluation.rank_value``: Jw when feasible, else how
   far it misses), ``scipy.optimize.minimize(method="Nelder-Mead")`` within the cube, its first
   simplex one grid step wide along each coordinate, stopped at ``xatol`` / ``fatol`` or after
   ``max_evaluations`` simulations.

Deterministic (no random numbers). The result is ``baselines.optimise.OptimResult``, as the
CMA-ES driver's. scipy's simplex is the well-kept implementation; it is the ``paper`` extra's
dependency (``pip install steer-env[paper]``), imported only here, when this optimiser runs.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.evaluation import evaluate, sample_rows
from baselines.optimise import OptimResult, Problem, optim_result
from steer_env.batch import RunSpec, control_segments
from steer_env.params import DT_RANGE_S, check_range


@dataclass(frozen=True)
class SimplexConfig:
    """Budget of the grid-plus-simplex optimiser: ``levels`` grid points per coordinate;
    ``max_evaluations`` simulations of each simplex search; its tolerances ``xatol`` (unit-cube
    coordinates) and ``fatol`` (Jw); ``signal_dt`` [s] and ``dt`` [s] as ``OptimiseConfig``."""

    levels: int = 3
    max_evaluations: int = 200
    xatol: float = 0.01
    fatol: float = 0.01
    signal_dt: float = 0.01
    dt: float = 1e-3

    def __post_init__(self) -> None:
        for name, lo, hi in (("levels", 1, 20), ("max_evaluations", 1, 100000)):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool):
                raise ValueError(f"SimplexConfig.{name} must be an integer, got {v!r}")
            check_range("SimplexConfig", name, v, lo, hi)
        check_range("SimplexConfig", "xatol", self.xatol, 0.0, 1.0)
        check_range("SimplexConfig", "fatol", self.fatol, 0.0, 1e6)
        check_range("SimplexConfig", "dt", self.dt, *DT_RANGE_S)
        check_range("SimplexConfig", "signal_dt", self.signal_dt, self.dt, 1.0)

    def as_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def coarse_grid(dim: int, levels: int) -> NDArray[np.float64]:
    """The grid's unit-cube points (levels ** dim, dim), at (k + 1/2) / levels."""
    axis = (np.arange(levels) + 0.5) / levels
    return np.array(list(itertools.product(axis, repeat=dim)), dtype=np.float64)


def _rank(problem: Problem, u: NDArray[np.float64], cfg: SimplexConfig) -> NDArray[np.float64]:
    """The ranking values of unit-cube points of one problem."""
    return _rank_many([problem] * len(u), u, cfg)


def _rank_many(problems: Sequence[Problem], u: NDArray[np.float64], cfg: SimplexConfig
               ) -> NDArray[np.float64]:
    """Ranking values of point u[i] on problems[i], in one kernel call."""
    specs: list[RunSpec] = [p.spec for p in problems]
    n_seg = control_segments(specs, cfg.signal_dt)
    sig = np.concatenate([sample_rows(p.family, p.family.decode(ui[None, :]), n_seg,
                                      cfg.signal_dt) for p, ui in zip(problems, u, strict=True)])
    return evaluate(sig, specs, cfg.signal_dt, cfg.dt).rank_value


def optimise_grid_simplex(problems: Sequence[Problem], config: SimplexConfig | None = None
                          ) -> list[OptimResult]:
    """The coarse grid and a Nelder-Mead simplex from its best point, per problem (see the
    module docstring); one ``OptimResult`` per problem, in order (not re-simulated:
    ``run`` is None)."""
    from scipy.optimize import minimize

    cfg = config or SimplexConfig()
    problems = list(problems)
    if not problems:
        raise ValueError("no problems to optimise")
    t0 = time.perf_counter()
    starts: list[NDArray[np.float64]] = []
    for pr in problems:
        grid = coarse_grid(pr.family.dim, cfg.levels)
        if pr.x0 is not None:
            grid = np.concatenate([np.clip(np.atleast_2d(pr.x0), 0.0, 1.0), grid])
        starts.append(grid)
    flat = [pr for pr, g in zip(problems, starts, strict=True) for _ in range(len(g))]
    rank = _rank_many(flat, np.concatenate(starts), cfg)
    found = []
    r0 = 0
    for pr, grid in zip(problems, starts, strict=True):
        f = rank[r0:r0 + len(grid)]
        r0 += len(grid)
        best = int(np.argmin(f))
        x0 = grid[best]
        history = [float(f[best])]
        step = 1.0 / cfg.levels
        simplex = [x0] + [np.where(np.arange(len(x0)) == k,
                                   x0[k] + step if x0[k] + step <= 1.0 else x0[k] - step, x0)
                          for k in range(len(x0))]

        def objective(u: NDArray[np.float64], pr: Problem = pr,
                      history: list[float] = history) -> float:
            v = float(_rank(pr, np.clip(u, 0.0, 1.0)[None, :], cfg)[0])
            history.append(min(history[-1], v))
            return v

        res = minimize(objective, x0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * len(x0),
                       options={"maxfev": cfg.max_evaluations, "xatol": cfg.xatol,
                                "fatol": cfg.fatol, "initial_simplex": np.array(simplex)})
        u_best = np.clip(res.x, 0.0, 1.0) if res.fun <= f[best] else x0
        found.append((pr, pr.family.decode(u_best[None, :])[0], len(grid) + int(res.nfev),
                      int(res.nit), history))
    wall = time.perf_counter() - t0
    return [optim_result(pr, x, cfg.signal_dt, cfg.dt, n_eval, n_iter, 0, wall, history, False)
            for pr, x, n_eval, n_iter, history in found]


__all__ = ["SimplexConfig", "coarse_grid", "optimise_grid_simplex"]
