"""The robust open-loop baseline: ONE two-pulse signal optimised for a whole freeplay x friction
grid, for the worst case or for the mean of Jw over its models.

``results/paper/README.md`` names it as the next step after Fig. 12: the per-model optima are
knife-edge (each is infeasible on most other models), so a fair open-loop competitor of a
closed-loop driver is a signal chosen for all models at once. The search is the CMA-ES of
``baselines.optimise`` (same unit-cube families, bounds, screening, restarts on stagnation,
ranking of infeasible runs by how far they miss), with every candidate simulated on all M
models in the same kernel call and its ranking value aggregated over them:

- ``"worst"``: a signal feasible on every model ranks by its worst (max) Jw;
- ``"mean"``: ... by its mean Jw over the models.

A signal infeasible on some model ranks behind every signal feasible on all, first by the
number of models it fails on, then by the geometric mean of its per-model ranking values
(``aggregate``): where no signal is feasible on every model, the search maximises how many
models a signal is feasible on, with margin. Units: the signal's parameters are (t1 [s], A1 [rad],
f1 [Hz], t2 [s], A2 [rad], f2 [Hz]).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.cma_instances import Slot, cma_seed, global_rng_kept, import_cma, own_rng
from baselines.evaluation import MISS_OFFSET, evaluate, make_spec, sample_rows
from baselines.optimise import OptimiseConfig
from baselines.sinusoid import SignalBounds, SymmetricTwoPulseFamily, TwoPulse, TwoPulseFamily
from steer_env.batch import RunSpec, control_segments
from steer_env.io import atomic_write_json
from steer_env.params import SteeringParams, VehicleParams
from steer_env.quantities import FREEPLAY, FRICTION
from steer_env.simulate import TERM_NAMES

OBJECTIVES = ("worst", "mean")
FAMILIES = ("full", "symmetric")
# The rankings that drive the CMA-ES instances (each family gets n_starts instances of each);
# the result is the best candidate by the objective (``aggregate``) over all of them. Where a
# candidate is feasible on every model, both are the objective. Otherwise "geo" is
# ``MISS_OFFSET * (1 + mean_m log(rank_m))`` (the objective without its count of infeasible
# models, which makes plateaus) and "minimax" the plain max over the models of the per-model
# ranking values. Neither alone finds the robust signal on every track: on ISO 3888-1 the geo
# ranking stalls at 6 of 9 feasible models where the minimax finds all 9; on overtaking the
# minimax balances the misses and ends infeasible everywhere, while geo reaches 5 of 9.
SURROGATES = ("geo", "minimax")
# The budget of a robust search: each candidate costs M (= 9) simulations.
ROBUST_CONFIG = OptimiseConfig(popsize=12, n_starts=2, max_generations=80, n_screen=128)


@dataclass
class RobustResult:
    """The best signal found for a grid of models.

    ``jw`` (M,) per model (inf where infeasible), ``terms`` (M, 3) steering / precision /
    comfort, ``failures`` per model; ``value``: the aggregated objective (worst or mean Jw when
    feasible on every model, else >= MISS_OFFSET); ``models``: (freeplay_rad, friction_nm) per
    model.
    """

    objective: str
    signal: TwoPulse
    value: float
    jw: NDArray[np.float64]
    terms: NDArray[np.float64]
    failures: list[str | None]
    models: list[tuple[float, float]]
    track: str
    speed_kmh: float
    evaluations: int
    generations: int
    wall_s: float
    config: dict[str, Any] = field(default_factory=dict)

    @property
    def feasible_models(self) -> int:
        return int(np.sum(np.isfinite(self.jw)))

    def summary(self) -> dict[str, Any]:
        """JSON-friendly (inf as None)."""
        return {
            "objective": self.objective,
            "params": self.signal.as_dict(),
            "value": self.value if self.value < MISS_OFFSET else None,
            "feasible_models": self.feasible_models,
            "models": [
                {"freeplay_rad": fp, "friction_nm": fr,
                 "jw": float(j) if math.isfinite(j) else None,
                 "terms": {n: float(t[k]) for k, n in enumerate(TERM_NAMES)},
                 "failure": f}
                for (fp, fr), j, t, f in zip(self.models, self.jw, self.terms, self.failures,
                                             strict=True)
            ],
            "track": self.track,
            "speed_kmh": self.speed_kmh,
            "evaluations": self.evaluations,
            "generations": self.generations,
            "wall_s": self.wall_s,
            "config": self.config,
        }


def aggregate(rank: NDArray[np.float64], feasible: NDArray[np.bool_], objective: str
              ) -> NDArray[np.float64]:
    """The ranking value of candidates (rows) over models (columns), lexicographic.

    ``rank``: the optimiser's per-model ranking values (``Evaluation.rank_value``: Jw when
    feasible, ``MISS_OFFSET * (1 + miss)`` when not). A candidate feasible on every model ranks
    by its worst (max) or mean Jw. Any other ranks behind all of those, as
    ``MISS_OFFSET * (1 + n_inf + g / (1 + g))``: first by the number n_inf of models on which it
    is infeasible, then by ``g = mean_m log(rank_m)``, the log of the geometric mean of its
    per-model values (each infeasible model costs about log(MISS_OFFSET) = 13.8 plus
    log(1 + miss), each feasible one log(Jw)). A plain max or mean of the misses does not work
    there: the max balances the misses and ends infeasible everywhere on the knife-edge
    overtaking models, the mean is dominated by the largest miss; the log lets the search
    give up on a model that is far off to make others feasible, and prefers feasible runs
    with margin (small Jw) to grazing ones."""
    rank = np.maximum(rank, 1e-12)
    jv = np.max(rank, axis=1) if objective == "worst" else np.mean(rank, axis=1)
    n_inf = np.sum(~feasible, axis=1)
    g = np.maximum(np.mean(np.log(rank), axis=1), 0.0)
    return np.where(n_inf == 0, np.minimum(jv, 0.5 * MISS_OFFSET),
                    MISS_OFFSET * (1.0 + n_inf + g / (1.0 + g)))


@global_rng_kept()
def optimise_robust(
    track: str = "overtaking",
    speed_kmh: float | None = None,
    objective: str = "worst",
    freeplay_grid: Sequence[float] = FREEPLAY.paper_grid,
    friction_grid: Sequence[float] = FRICTION.paper_grid,
    config: OptimiseConfig | None = None,
    families: Sequence[str] = FAMILIES,
    x0: Sequence[TwoPulse] = (),
    progress: bool | str = False,
    steering: SteeringParams | None = None,
    vehicle: VehicleParams | None = None,
) -> RobustResult:
    """CMA-ES over the two-pulse signal for the worst or mean Jw over a freeplay [rad] x
    friction [Nm] grid (static = kinetic friction), ``families`` ('full', 'symmetric') searched
    side by side with ``config.n_starts`` instances per ranking (``SURROGATES``). ``x0``:
    signals (e.g. the per-model optima) screened with the random points, so that the result
    is never worse than the best of them. ``steering``: the steering system's other fields
    (None: the defaults; its freeplay and friction are the grid's); ``vehicle``: the car (None:
    the default one). Deterministic for a config seed and x0."""
    cma = import_cma()

    if objective not in OBJECTIVES:
        raise ValueError(f"objective = {objective!r} is not allowed: use one of {OBJECTIVES}")
    bad = [f for f in families if f not in FAMILIES]
    if bad or not families:
        raise ValueError(f"families = {list(families)!r}: allowed a non-empty subset of "
                         f"{FAMILIES}")
    cfg = config or ROBUST_CONFIG
    t_start = time.perf_counter()
    models = [(float(fp), float(fr)) for fp in freeplay_grid for fr in friction_grid]
    if not models:
        raise ValueError("the grid has no models")
    base = SteeringParams() if steering is None else steering

    def model(fp: float, fr: float, speed: float | None) -> RunSpec:
        return make_spec(track, speed, base.replace(freeplay_rad=fp, friction_nm=fr,
                                                    friction_static_nm=fr), vehicle)

    specs: list[RunSpec] = [model(fp, fr, speed_kmh) for fp, fr in models]
    speed = specs[0].speed_kmh
    widest = model(max(freeplay_grid), max(friction_grid), speed)
    bounds = SignalBounds.for_spec(widest)
    fams = {"full": TwoPulseFamily(bounds), "symmetric": SymmetricTwoPulseFamily(bounds)}
    n_models = len(specs)
    n_seg = control_segments(specs, cfg.signal_dt)
    evals = 0

    def score(x: NDArray[np.float64]) -> tuple[dict[str, NDArray[np.float64]], Any]:
        """The rankings of candidate rows x: the objective ('count', ``aggregate``), and the
        two that drive the instances (``SURROGATES``)."""
        nonlocal evals
        sig = sample_rows(fams["full"], x, n_seg, cfg.signal_dt)
        ev = evaluate(np.repeat(sig, n_models, axis=0), specs * x.shape[0], cfg.signal_dt,
                      cfg.dt)
        evals += x.shape[0] * n_models
        shape = (x.shape[0], n_models)
        rank = ev.rank_value.reshape(shape)
        agg = aggregate(rank, ev.feasible.reshape(shape), objective)
        geo = MISS_OFFSET * (1.0 + np.mean(np.log(np.maximum(rank, 1e-12)), axis=1))
        return {"count": agg, "geo": np.where(agg < MISS_OFFSET, agg, geo),
                "minimax": rank.max(axis=1)}, ev

    best_val = math.inf
    best_x: NDArray[np.float64] | None = None

    def consider(vals: NDArray[np.float64], x: NDArray[np.float64]) -> None:
        nonlocal best_val, best_x
        i = int(np.argmin(vals))
        if vals[i] < best_val:
            best_val = float(vals[i])
            best_x = x[i].copy()

    # screening: uniform random points of each family (and the given x0); the best by each
    # ranking start the instances that are driven by that ranking
    slots: list[tuple[str, str, Slot]] = []
    starts: dict[tuple[str, str], list[NDArray[np.float64]]] = {}
    for fi, fname in enumerate(families):
        fam = fams[fname]
        rng = np.random.default_rng(cma_seed(cfg.seed, 10**6 + fi, 0))
        u = rng.uniform(0.0, 1.0, size=(max(cfg.n_screen, cfg.n_starts), fam.dim))
        if fname == "full" and len(x0):
            given = fams["full"].encode(np.stack([sig.as_array() for sig in x0]))
            u = np.concatenate([np.clip(given, 0.0, 1.0), u])
        x = fam.decode(u)
        vals, _ = score(x)
        consider(vals["count"], x)
        for si, sur in enumerate(SURROGATES):
            order = np.argsort(vals[sur], kind="stable")[:cfg.n_starts]
            starts[(fname, sur)] = [u[k] for k in order]
            for k in range(cfg.n_starts):
                slots.append((fname, sur, Slot(fi, 10 * si + k, slice(0, 0))))

    def start(fname: str, sur: str, sl: Slot) -> None:
        sl.restarts += 1
        seed = cma_seed(cfg.seed, 100 * sl.p + sl.s, sl.restarts)
        if sl.restarts == 0:
            u0, sigma = starts[(fname, sur)][sl.s % 10], cfg.screen_sigma0
        else:
            u0 = np.random.default_rng(seed).uniform(0.15, 0.85, size=fams[fname].dim)
            sigma = cfg.sigma0
        opts = {"bounds": [0.0, 1.0], "popsize": cfg.popsize, "seed": seed, "verbose": -9,
                "tolfun": 1e-7, "tolx": 1e-7, "tolflatfitness": 10}
        with own_rng(sl, seed):
            sl.es = cma.CMAEvolutionStrategy(list(np.clip(u0, 0.01, 0.99)), sigma, opts)
        sl.best = math.inf
        sl.best_gen = sl.generations

    for fname, sur, sl in slots:
        start(fname, sur, sl)

    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=cfg.max_generations, unit="gen",
                   desc=progress if isinstance(progress, str) else f"robust-{objective}")
    generations = 0
    try:
        for _gen in range(cfg.max_generations):
            active = [(f, sur, sl) for f, sur, sl in slots if sl.active]
            if not active:
                break
            xs = []
            for fname, _, sl in active:
                with own_rng(sl):
                    sl.asked = [np.asarray(a, dtype=np.float64) for a in sl.es.ask()]
                xs.append(fams[fname].decode(np.array(sl.asked)))
            x_all = np.concatenate(xs)
            vals, _ = score(x_all)
            consider(vals["count"], x_all)
            generations += 1
            k = 0
            for fname, sur, sl in active:
                f = vals[sur][k:k + len(sl.asked)]
                k += len(sl.asked)
                with own_rng(sl):
                    sl.es.tell(sl.asked, list(f))
                sl.generations += 1
                fb = float(np.min(f))
                if fb < sl.best * (1.0 - cfg.rel_tol):
                    sl.best = fb
                    sl.best_gen = sl.generations
                if sl.generations - sl.best_gen >= cfg.patience or sl.es.stop():
                    if cfg.max_generations - sl.generations >= cfg.min_restart_generations:
                        start(fname, sur, sl)
                    else:
                        sl.active = False
            if bar is not None:
                bar.set_postfix_str(f"best {best_val:.4g}" if best_val < MISS_OFFSET
                                    else f"{n_models} models: not all feasible yet")
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    assert best_x is not None
    vals, ev = score(best_x[None, :])
    return RobustResult(
        objective=objective,
        signal=TwoPulse.from_array(best_x),
        value=float(vals["count"][0]),
        jw=np.asarray(ev.jw, dtype=np.float64),
        terms=np.asarray(ev.terms, dtype=np.float64),
        failures=list(ev.failure),
        models=models,
        track=specs[0].track.name if specs[0].track is not None else str(track),
        speed_kmh=float(speed),
        evaluations=evals,
        generations=generations,
        wall_s=time.perf_counter() - t_start,
        config={**cfg.as_dict(), "families": list(families)},
    )


def robust_cache_path(cache_dir: Path, track: str, speed_kmh: float, objective: str) -> Path:
    """Where ``robust_signal`` caches a robust signal."""
    return Path(cache_dir) / f"robust-{objective}_{track}_{speed_kmh:g}kmh.json"


def robust_signal(track: str, speed_kmh: float, objective: str,
                  cache_dir: Path | None = None, x0: Sequence[TwoPulse] = ()
                  ) -> tuple[TwoPulse, dict[str, Any]]:
    """The robust signal of a track and speed over the paper's 3x3 grid: read from
    ``cache_dir`` if there, else optimised (``ROBUST_CONFIG``, screening ``x0`` too) and cached
    (atomically)."""
    from steer_env.provenance import provenance

    path = None if cache_dir is None else robust_cache_path(cache_dir, track, speed_kmh,
                                                            objective)
    data = None if path is None else read_robust(path, track, speed_kmh, objective)
    if data is not None:
        return TwoPulse(**data["params"]), {k: v for k, v in data.items()
                                            if k not in ("params", "provenance")}
    r = optimise_robust(track, speed_kmh, objective, x0=x0)
    summary = r.summary()
    if path is not None:
        atomic_write_json(path, {**summary, "provenance": provenance(seed=r.config["seed"])})
    return r.signal, {k: v for k, v in summary.items() if k != "params"}


def read_robust(path: Path, track: str, speed_kmh: float, objective: str) -> dict[str, Any] | None:
    """A cached robust signal, checked (``steer_env.records``): its parameters, and that it was
    optimised for this track, speed and objective; None when absent or (after a warning
    naming the file) not sound."""
    from steer_env import records as rec

    def check(d: Any) -> dict[str, Any]:
        params = rec.record({f.name: rec.number() for f in fields(TwoPulse)})
        d = rec.check(d, {"params": params, "track": rec.text, "speed_kmh": rec.number(0.0),
                          "objective": rec.text})
        TwoPulse(**d["params"])  # within its bounds (a ValueError names the field)
        if (d["track"], d["objective"]) != (track, objective) or \
                not math.isclose(d["speed_kmh"], speed_kmh, rel_tol=1e-12):
            raise rec.BadRecord(f"it holds the {d['objective']} signal of {d['track']} at "
                                f"{d['speed_kmh']:g} km/h")
        return d

    return rec.read_checked(path, check, f"robust-{objective} signal", then="re-optimising it")


__all__ = ["OBJECTIVES", "ROBUST_CONFIG", "RobustResult", "optimise_robust", "robust_signal"]
