"""CMA-ES over the parameters of a steering-wheel signal family: minimise Jw under the constraints.

The paper's optimisation (section 4): a piecewise-sinusoid signal of a few parameters is tuned so
that Jw (eq. 16) is minimal while the car stays inside the gates and a_ymax <= 4 m/s^2; if the
constraints fail, Jw = inf. Here:

- the search runs on the unit cube of a family (``baselines.sinusoid``) with ``cma``'s bound
  handling; every generation of every running CMA-ES instance of every problem is simulated in
  ONE kernel call (a ``KernelBatch`` built once, rows reset each generation), so several
  problems (e.g. the nine models of the Fig. 12 grid) optimise concurrently on all cores;
- each problem runs ``n_starts`` independent instances side by side (different seeds and random
  starting points); an instance that stagnates or meets ``cma``'s own stop criteria is restarted
  from a fresh random point while enough generation budget remains;
- candidates are ranked by ``baselines.evaluation.rank_value``: Jw when feasible, and when not
  by how far they miss, always behind every feasible one. Infeasible results are reported with
  Jw = inf and their finite terms and miss;
- the best candidate is re-simulated with ``steer_env.simulate`` (same dt and signal_dt), which
  reproduces the kernel's Jw exactly; the result carries that trajectory.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.cma_instances import Slot, cma_seed, global_rng_kept, import_cma, own_rng
from baselines.evaluation import (
    MISS_OFFSET,
    Evaluation,
    SignalFamily,
    batch_evaluation,
    control_inputs,
    default_family,
    evaluate,
    make_spec,
    model_dict,
    rank_value,
    same_jw,
    sample_rows,
    simulate_signal,
)
from steer_env.batch import KernelBatch, RunSpec, control_segments
from steer_env.params import (
    DT_RANGE_S,
    CriterionParams,
    SteeringParams,
    VehicleParams,
    check_range,
)
from steer_env.simulate import TERM_NAMES, SimResult
from steer_env.tracks import Track


@dataclass(frozen=True)
class OptimiseConfig:
    """Budget and settings of a CMA-ES optimisation.

    ``popsize``: candidates per generation per instance; ``n_starts``: concurrent instances per
    problem; ``max_generations``: generation budget of each instance slot (restarts included);
    ``sigma0``: initial step in unit-cube coordinates; ``patience``: generations without a
    relative improvement of ``rel_tol`` after which an instance is restarted;
    ``min_restart_generations``: budget that must remain for a restart; ``signal_dt`` [s]:
    the signal is sampled every signal_dt and linear in between; ``dt`` [s]: physics substep;
    ``n_screen``: uniform random points evaluated first, the best of which start the
    instances with step ``screen_sigma0`` (0: random starts with ``sigma0``).
    """

    popsize: int = 12
    n_starts: int = 3
    max_generations: int = 120
    sigma0: float = 0.25
    patience: int = 15
    rel_tol: float = 1e-5
    min_restart_generations: int = 15
    signal_dt: float = 0.01
    dt: float = 1e-3
    seed: int = 0
    n_screen: int = 256
    screen_sigma0: float = 0.15

    def __post_init__(self) -> None:
        for name, lo, hi in (("popsize", 4, 1000), ("n_starts", 1, 100),
                             ("max_generations", 1, 100000), ("patience", 1, 100000),
                             ("min_restart_generations", 1, 100000), ("n_screen", 0, 100000)):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool):
                raise ValueError(f"OptimiseConfig.{name} must be an integer, got {v!r}")
            check_range("OptimiseConfig", name, v, lo, hi)
        check_range("OptimiseConfig", "sigma0", self.sigma0, 1e-4, 1.0)
        check_range("OptimiseConfig", "screen_sigma0", self.screen_sigma0, 1e-4, 1.0)
        check_range("OptimiseConfig", "rel_tol", self.rel_tol, 0.0, 1.0)
        check_range("OptimiseConfig", "dt", self.dt, *DT_RANGE_S)
        check_range("OptimiseConfig", "signal_dt", self.signal_dt, self.dt, 1.0)
        n = round(self.signal_dt / self.dt)
        if abs(n * self.dt - self.signal_dt) > 1e-9 * self.signal_dt:
            raise ValueError(f"OptimiseConfig.signal_dt = {self.signal_dt} must be a whole "
                             f"multiple of dt = {self.dt}")
        if not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"OptimiseConfig.seed must be a non-negative integer, got "
                             f"{self.seed!r}")

    def as_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass(frozen=True)
class Problem:
    """One optimisation: a run (track, speed, car, criterion) and a signal family.

    ``x0``: optional starting point(s) in unit-cube coordinates for the first instance(s), shape
    (dim,) or (k, dim); ``sigma0``: overrides the config's initial step for them.
    """

    spec: RunSpec
    family: SignalFamily
    seed: int = 0
    label: str = ""
    x0: NDArray[np.float64] | None = None
    sigma0: float | None = None


@dataclass
class OptimResult:
    """The best signal of one problem.

    ``params``: family parameters (dim,) (TwoPulse: t1 [s], A1 [rad], f1 [Hz], t2 [s], A2 [rad],
    f2 [Hz]); ``jw``: inf if no feasible candidate was found; ``terms``: steering, precision,
    comfort of the best candidate (finite even if infeasible); ``miss``: 0 when feasible;
    ``run``: the re-simulated trajectory; ``history``: best ranking value per generation.
    """

    label: str
    params: NDArray[np.float64]
    param_dict: dict[str, float]
    jw: float
    terms: dict[str, float]
    feasible: bool
    failure: str | None
    miss: float
    a_y_max: float
    d_min: float
    evaluations: int
    generations: int
    restarts: int
    wall_s: float
    run: SimResult | None
    spec: RunSpec
    signal_dt: float
    dt: float
    seed: int
    history: list[float] = field(default_factory=list)

    @property
    def rank(self) -> float:
        """This result's ``rank_value`` (to pick the best of several results)."""
        return float(rank_value(self.jw, self.feasible, self.miss))

    def summary(self) -> dict[str, Any]:
        """JSON-friendly summary (inf as the string 'inf')."""
        return {
            "label": self.label,
            "params": self.param_dict,
            "jw": _json_float(self.jw),
            "terms": {k: _json_float(v) for k, v in self.terms.items()},
            "feasible": self.feasible,
            "failure": self.failure,
            "miss": self.miss,
            "a_y_max_mps2": self.a_y_max,
            "d_min_m": self.d_min if math.isfinite(self.d_min) else None,
            "evaluations": self.evaluations,
            "generations": self.generations,
            "restarts": self.restarts,
            "wall_s": self.wall_s,
            "signal_dt_s": self.signal_dt,
            "dt_s": self.dt,
            "seed": self.seed,
            "model": model_dict(self.spec),
        }


def _json_float(v: float) -> float | str:
    return float(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf")



# --- the lockstep CMA-ES driver -------------------------------------------------------------------
@global_rng_kept()
def optimise_many(
    problems: Sequence[Problem],
    config: OptimiseConfig | None = None,
    progress: bool | str = False,
    resimulate: bool = True,
) -> list[OptimResult]:
    """Optimise several problems concurrently, one kernel call per generation for all of them.

    ``progress``: a tqdm bar over generations (a string sets its label). Deterministic for given
    problems (their seeds) and config. Returns one OptimResult per problem, in order.
    """
    cma = import_cma()
    cfg = config or OptimiseConfig()
    problems = list(problems)
    if not problems:
        raise ValueError("no problems to optimise")
    t_start = time.perf_counter()
    pop = cfg.popsize
    slots: list[Slot] = []
    specs: list[RunSpec] = []
    for ip, pr in enumerate(problems):
        if pr.spec.track is None:
            raise ValueError(f"problem {ip} ({pr.label!r}) has no track")
        for s in range(cfg.n_starts):
            r0 = len(specs)
            slots.append(Slot(ip, s, slice(r0, r0 + pop)))
            specs.extend([pr.spec] * pop)
    n_sub = round(cfg.signal_dt / cfg.dt)
    n_seg = control_segments(specs, cfg.signal_dt)
    batch = KernelBatch(specs, dt=cfg.dt)
    u = np.zeros((len(specs), n_seg))
    t_knots = np.arange(n_seg + 1) * cfg.signal_dt

    best_val = np.full(len(problems), math.inf)
    best_u: list[NDArray[np.float64] | None] = [None] * len(problems)
    evals = np.zeros(len(problems), dtype=np.int64)
    history: list[list[float]] = [[] for _ in problems]

    starts = _screen(problems, cfg, evals, best_val, best_u, history)

    def start(slot: Slot) -> None:
        pr = problems[slot.p]
        slot.restarts += 1
        seed = cma_seed(pr.seed, slot.s, slot.restarts)
        if slot.restarts == 0 and slot.s < len(starts[slot.p]):
            x0, sigma = starts[slot.p][slot.s]
        else:
            x0 = np.random.default_rng(seed).uniform(0.15, 0.85, size=pr.family.dim)
            sigma = cfg.sigma0
        opts = {"bounds": [0.0, 1.0], "popsize": pop, "seed": seed, "verbose": -9,
                "tolfun": 1e-7, "tolx": 1e-7, "tolflatfitness": 10}
        with own_rng(slot, seed):
            slot.es = cma.CMAEvolutionStrategy(list(np.clip(x0, 0.01, 0.99)), sigma, opts)
        slot.best = math.inf
        slot.best_gen = slot.generations

    for sl in slots:
        start(sl)

    bar = None
    if progress:
        from tqdm.auto import tqdm

        label = progress if isinstance(progress, str) else "CMA-ES"
        bar = tqdm(total=cfg.max_generations, desc=label, unit="gen", leave=True)

    try:
        for _gen in range(cfg.max_generations):
            active = [sl for sl in slots if sl.active]
            if not active:
                break
            mask = np.zeros(len(specs), dtype=np.bool_)
            psi0 = np.zeros(len(specs))
            for sl in active:
                with own_rng(sl):
                    sl.asked = [np.asarray(a, dtype=np.float64) for a in sl.es.ask()]
                x = problems[sl.p].family.decode(np.array(sl.asked))
                vals = problems[sl.p].family.samples(x, t_knots)
                mask[sl.rows] = True
                psi0[sl.rows], u[sl.rows] = control_inputs(vals, specs[sl.rows], n_seg)
            batch.reset(mask, psi0_rad=psi0)  # rows of idle slots stay done: skipped
            batch.step(u, n_sub)
            ev = batch_evaluation(batch, slice(None))
            rank = ev.rank_value
            for sl in active:
                f = rank[sl.rows]
                with own_rng(sl):
                    sl.es.tell(sl.asked, list(f))
                sl.generations += 1
                evals[sl.p] += len(f)
                i = int(np.argmin(f))
                if f[i] < best_val[sl.p]:
                    best_val[sl.p] = float(f[i])
                    best_u[sl.p] = sl.asked[i].copy()
                if f[i] < sl.best * (1.0 - cfg.rel_tol):
                    sl.best = float(f[i])
                    sl.best_gen = sl.generations
                stale = sl.generations - sl.best_gen >= cfg.patience
                if stale or sl.es.stop():
                    left = cfg.max_generations - sl.generations
                    if left >= cfg.min_restart_generations:
                        start(sl)
                    else:
                        sl.active = False
            for ip in range(len(problems)):
                history[ip].append(float(best_val[ip]))
            if bar is not None:
                fin = best_val[np.isfinite(best_val) & (best_val < MISS_OFFSET)]
                bar.set_postfix_str(
                    f"best Jw {np.min(fin):.3f}" if fin.size else "no feasible yet")
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()

    wall = time.perf_counter() - t_start
    results: list[OptimResult] = []
    for ip, pr in enumerate(problems):
        ub = best_u[ip]
        assert ub is not None
        x = pr.family.decode(ub[None, :])[0]
        nst = [sl for sl in slots if sl.p == ip]
        results.append(optim_result(pr, x, cfg.signal_dt, cfg.dt, evals[ip],
                                    max(sl.generations for sl in nst),
                                    sum(sl.restarts for sl in nst), wall, history[ip],
                                    resimulate))
    return results


def _screen(problems: list[Problem], cfg: OptimiseConfig, evals: NDArray[np.int64],
            best_val: NDArray[np.float64], best_u: list[NDArray[np.float64] | None],
            history: list[list[float]]) -> list[list[tuple[NDArray[np.float64], float]]]:
    """Starting points of each problem's instances: alternately its given ``x0`` rows, best
    first (step ``problem.sigma0`` or the config's), and the best of ``n_screen`` uniform
    random points (step ``screen_sigma0``). The x0 rows and the random points are evaluated
    first, in one kernel call for all problems, so the result is never worse than a given x0.
    """
    rows: list[NDArray[np.float64]] = []
    n_given: list[int] = []
    specs: list[RunSpec] = []
    for pr in problems:
        given = (np.zeros((0, pr.family.dim)) if pr.x0 is None
                 else np.clip(np.atleast_2d(np.asarray(pr.x0, dtype=np.float64)), 0.0, 1.0))
        rng = np.random.default_rng(cma_seed(pr.seed, 10**6, 0))
        rnd = rng.uniform(0.0, 1.0, size=(cfg.n_screen, pr.family.dim))
        rows.append(np.concatenate([given, rnd]))
        n_given.append(given.shape[0])
        specs.extend([pr.spec] * rows[-1].shape[0])
    starts: list[list[tuple[NDArray[np.float64], float]]] = [[] for _ in problems]
    if not specs:
        return starts
    n_seg = control_segments(specs, cfg.signal_dt)
    sig = np.concatenate([sample_rows(pr.family, pr.family.decode(uc), n_seg, cfg.signal_dt)
                          for pr, uc in zip(problems, rows, strict=True) if uc.shape[0]])
    rank = evaluate(sig, specs, cfg.signal_dt, cfg.dt).rank_value
    r0 = 0
    for ip, pr in enumerate(problems):
        n = rows[ip].shape[0]
        if n == 0:
            continue
        f = rank[r0:r0 + n]
        r0 += n
        evals[ip] += n
        i = int(np.argmin(f))
        best_val[ip] = float(f[i])
        best_u[ip] = rows[ip][i].copy()
        history[ip].append(best_val[ip])
        sig_given = pr.sigma0 if pr.sigma0 is not None else cfg.sigma0
        given = [(rows[ip][k], sig_given) for k in np.argsort(f[:n_given[ip]], kind="stable")]
        order = n_given[ip] + np.argsort(f[n_given[ip]:], kind="stable")
        rnd = [(rows[ip][k], cfg.screen_sigma0) for k in order]
        # alternately the best given and the best random points, then the rest of either
        k = min(len(given), len(rnd))
        starts[ip] = [pt for pair in zip(given[:k], rnd[:k], strict=True) for pt in pair]
        starts[ip] += given[k:] + rnd[k:]
    return starts


def optim_result(pr: Problem, x: NDArray[np.float64], signal_dt: float, dt: float,
                 evaluations: int, generations: int, restarts: int, wall: float,
                 history: list[float], resimulate: bool) -> OptimResult:
    """The result of a problem whose best parameters are ``x``: evaluated once more (and with
    ``resimulate`` through ``simulate_signal``, which must give the same Jw)."""
    fam = pr.family
    ev = evaluate(sample_rows(fam, x[None, :], control_segments([pr.spec], signal_dt),
                              signal_dt), [pr.spec], signal_dt, dt)
    run = None
    d_min = math.nan
    if resimulate:
        run = simulate_signal(fam.signal(x), pr.spec, signal_dt, dt)
        d_min = run.d_min
        if not same_jw(run.jw, ev.jw[0]):
            raise RuntimeError(
                f"re-simulation gave Jw {run.jw!r}, the batch {ev.jw[0]!r}: simulate and the "
                "optimiser's batch disagree")
    return OptimResult(
        label=pr.label,
        params=np.asarray(x, dtype=np.float64),
        param_dict=fam.describe(x),
        jw=float(ev.jw[0]),
        terms={n: float(ev.terms[0, k]) for k, n in enumerate(TERM_NAMES)},
        feasible=bool(ev.feasible[0]),
        failure=ev.failure[0],
        miss=float(ev.miss[0]),
        a_y_max=float(ev.a_y_max[0]),
        d_min=float(d_min),
        evaluations=int(evaluations),
        generations=int(generations),
        restarts=int(restarts),
        wall_s=float(wall),
        run=run,
        spec=pr.spec,
        signal_dt=signal_dt,
        dt=dt,
        seed=pr.seed,
        history=history,
    )



def optimise(
    track: str | Track = "iso3888-2",
    speed_kmh: float | None = None,
    steering: SteeringParams | None = None,
    vehicle: VehicleParams | None = None,
    criterion: CriterionParams | None = None,
    family: SignalFamily | None = None,
    config: OptimiseConfig | None = None,
    progress: bool | str = False,
    x0: NDArray[np.float64] | None = None,
) -> OptimResult:
    """Minimise Jw of a signal family (default: two pulses) on one model; see ``optimise_many``.

    Returns the best parameters, Jw (inf if nothing feasible was found), its three terms and the
    re-simulated trajectory (``.run``).
    """
    cfg = config or OptimiseConfig()
    spec = make_spec(track, speed_kmh, steering, vehicle, criterion)
    fam = family if family is not None else default_family(spec)
    problem = Problem(spec=spec, family=fam, seed=cfg.seed, label=spec.track.name, x0=x0)
    return optimise_many([problem], cfg, progress=progress)[0]


__all__ = [
    "MISS_OFFSET",
    "Evaluation",
    "OptimResult",
    "OptimiseConfig",
    "Problem",
    "SignalFamily",
    "default_family",
    "evaluate",
    "make_spec",
    "model_dict",
    "optim_result",
    "optimise",
    "optimise_many",
    "rank_value",
    "same_jw",
    "sample_rows",
    "simulate_signal",
]
