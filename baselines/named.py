"""The named controllers that do not learn, each a ``ControllerFactory`` of one cell
(``NAMED_CONTROLLERS``): ``optimum-nominal`` (alias ``optimum``: the nominal model's optimised
signal played on every cell), ``optimum-cell`` (each cell's own optimised signal: the Fig. 12
diagonal where ``results/paper`` has it, otherwise a default-budget CMA-ES run, cached),
``robust-worst`` / ``robust-mean`` (one signal optimised for the worst / mean Jw over the
paper's 3x3 grid, ``baselines.robust``) and ``driver`` (``baselines.driver``); and the stored
optimised signals they play (the paper reproduction's Fig. 12 files, the signal caches).

The registry that also knows the trained agents, and resolves a run directory, is the
benchmark's (``experiments.controllers``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from baselines.controller import CellContext, Controller, ControllerFactory, OpenLoopSignal
from baselines.sinusoid import TwoPulse
from steer_env.io import atomic_write_json
from steer_env.params import SteeringParams
from steer_env.quantities import static_friction_nm

# results/paper beside the package (a source checkout); absent in an installed wheel
PAPER_DIR = Path(__file__).resolve().parents[1] / "results" / "paper"
# the paper's two manoeuvres (results/paper/fig12_<manoeuvre>.json) and the track each runs on
PAPER_MANOEUVRES = {"avoiding": "iso3888-2", "overtaking": "overtaking"}
_MANOEUVRE_OF = {track: name for name, track in PAPER_MANOEUVRES.items()}


# --- stored optimised signals ---------------------------------------------------------------------
def _close(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-9 * max(1.0, abs(a), abs(b))


def paper_cell_optima(track: str, paper_dir: Path | None = None) -> dict[tuple[float, float],
                                                                        dict[str, Any]]:
    """The Fig. 12 optima of a track (its own model's Jw on the diagonal), from
    ``results/paper/fig12_<manoeuvre>.json``: {(freeplay_rad, friction_nm): {"signal": TwoPulse,
    "jw": float, "terms": dict, "speed_kmh": float}}; empty when the file does not exist."""
    man = _MANOEUVRE_OF.get(track)
    path = (paper_dir or PAPER_DIR) / f"fig12_{man}.json"
    if man is None or not path.is_file():
        return {}
    data = json.loads(path.read_text(encoding="utf-8"))
    out: dict[tuple[float, float], dict[str, Any]] = {}
    for c in data["cells"]:
        p = c["params"]
        jw = _parse_float(c["own_jw"])
        out[(float(c["freeplay_rad"]), float(c["friction_nm"]))] = {
            "signal": TwoPulse(p["t1_s"], p["a1_rad"], p["f1_hz"], p["t2_s"], p["a2_rad"],
                               p["f2_hz"]),
            "jw": jw,
            "terms": dict(c["own_terms"]),
            "speed_kmh": float(data["speed_kmh"]),
            "source": str(path),
        }
    return out


def _parse_float(v: Any) -> float:
    if v is None:
        return math.inf
    if isinstance(v, str):
        s = v.strip()
        return math.inf if s in ("∞", "inf", "Infinity") else float(s)
    return float(v)


def paper_optimum_jw(track: str, speed_kmh: float, freeplay_rad: float, friction_nm: float,
                     static_ratio: float = 1.0, paper_dir: Path | None = None) -> float | None:
    """The per-cell optimised open-loop Jw of Fig. 12 (its diagonal) for this cell, or None when
    ``results/paper`` has no such cell (another track, speed, grid point or static ratio)."""
    c = _paper_cell(CellContext(track, speed_kmh, freeplay_rad, friction_nm, static_ratio,
                                paper_dir=paper_dir))
    return None if c is None else float(c["jw"])


# --- signal caches --------------------------------------------------------------------------------
def signal_cache_path(ctx: CellContext, kind: str, cell: bool) -> Path | None:
    if ctx.cache_dir is None:
        return None
    stem = f"{kind}_{ctx.track}_{ctx.speed_kmh:g}kmh"
    if cell:
        stem += f"_fp{ctx.freeplay_rad:.6g}_fr{ctx.friction_nm:.6g}_ratio{ctx.static_ratio:.6g}"
    return ctx.cache_dir / f"{stem}.json"


def _load_signal(path: Path | None) -> dict[str, Any] | None:
    if path is None or not path.is_file():
        return None
    data = json.loads(path.read_text(encoding="utf-8"))
    data["signal"] = TwoPulse(**data["params"])
    return data


def _save_signal(path: Path | None, signal: TwoPulse, **extra: Any) -> None:
    if path is not None:
        atomic_write_json(path, {"params": signal.as_dict(), **extra})


def _steering(ctx: CellContext) -> SteeringParams:
    return SteeringParams(freeplay_rad=ctx.freeplay_rad, friction_nm=ctx.friction_nm,
                          friction_static_nm=static_friction_nm(ctx.friction_nm,
                                                                ctx.static_ratio))


def optimise_cells(contexts: Iterable[CellContext], kind: str = "optimum-cell") -> None:
    """Optimise the two-pulse signal of every cell that has neither a Fig. 12 optimum nor a
    cached one, concurrently (one kernel call per generation), default ``OptimiseConfig``;
    results cached in each context's ``cache_dir``."""
    from baselines.optimise import (
        OptimiseConfig,
        Problem,
        default_family,
        make_spec,
        optimise_many,
    )

    todo: list[CellContext] = []
    for ctx in contexts:
        if _paper_cell(ctx) is None and _load_signal(signal_cache_path(ctx, kind, True)) is None \
                and ctx not in todo:
            todo.append(ctx)
    if not todo:
        return
    cfg = OptimiseConfig()
    problems = []
    for ctx in todo:
        spec = make_spec(ctx.track, ctx.speed_kmh, _steering(ctx))
        problems.append(Problem(spec=spec, family=default_family(spec), seed=cfg.seed,
                                label=f"{ctx.track} fp {ctx.freeplay_rad:g} fr "
                                      f"{ctx.friction_nm:g}"))
    results = optimise_many(problems, cfg, resimulate=False)
    for ctx, r in zip(todo, results, strict=True):
        sig = TwoPulse.from_array(r.params)
        _save_signal(signal_cache_path(ctx, kind, True), sig,
                     jw=r.jw if r.feasible else None, terms=r.terms, failure=r.failure,
                     source="baselines.optimise.optimise_many, default OptimiseConfig",
                     config=cfg.as_dict())


def _paper_cell(ctx: CellContext) -> dict[str, Any] | None:
    """The Fig. 12 optimum of the context's cell (``paper_cell_optima``), or None."""
    if not _close(ctx.static_ratio, 1.0):
        return None
    for (fp, fr), c in paper_cell_optima(ctx.track, ctx.paper_dir).items():
        if _close(fp, ctx.freeplay_rad) and _close(fr, ctx.friction_nm) and \
                _close(c["speed_kmh"], ctx.speed_kmh):
            return c
    return None


def cell_optimum_signal(ctx: CellContext) -> tuple[TwoPulse, dict[str, Any]]:
    """The optimised two-pulse signal of a cell and where it came from."""
    c = _paper_cell(ctx)
    if c is not None:
        return c["signal"], {"source": c["source"], "jw": c["jw"]}
    path = signal_cache_path(ctx, "optimum-cell", True)
    data = _load_signal(path)
    if data is None:
        optimise_cells([ctx])
        data = _load_signal(path)
    if data is None:  # no cache directory: optimise without caching
        from baselines.optimise import optimise

        r = optimise(ctx.track, ctx.speed_kmh, steering=_steering(ctx))
        return TwoPulse.from_array(r.params), {"source": "baselines.optimise.optimise",
                                               "jw": r.jw}
    return data["signal"], {k: v for k, v in data.items() if k not in ("signal", "params")}


class _OptimumCell:
    """Factory of ``optimum-cell``: each cell's own optimised signal."""

    ship_controller = True  # small objects; their signals come from the driver's files

    def prepare(self, contexts: Iterable[CellContext]) -> None:
        optimise_cells([c for c in contexts if c.cache_dir is not None])

    def cache_paths(self, contexts: Iterable[CellContext]) -> set[Path]:
        """The signal caches this factory reads for these cells."""
        return {p for c in contexts if (p := signal_cache_path(c, "optimum-cell", True))}

    def __call__(self, ctx: CellContext) -> Controller:
        sig, meta = cell_optimum_signal(ctx)
        return OpenLoopSignal(sig, name="optimum-cell", meta={**meta, "params": sig.as_dict()})


class _OptimumNominal:
    """Factory of ``optimum-nominal``: the nominal model's optimised signal on every cell."""

    ship_controller = True  # small objects; their signals come from the driver's files

    def prepare(self, contexts: Iterable[CellContext]) -> None:
        optimise_cells([_nominal(c) for c in contexts if c.cache_dir is not None])

    def cache_paths(self, contexts: Iterable[CellContext]) -> set[Path]:
        """The signal caches this factory reads for these cells."""
        return {p for c in contexts if (p := signal_cache_path(_nominal(c), "optimum-cell", True))}

    def __call__(self, ctx: CellContext) -> Controller:
        sig, meta = cell_optimum_signal(_nominal(ctx))
        return OpenLoopSignal(sig, name="optimum-nominal",
                              meta={**meta, "params": sig.as_dict()})


def _nominal(ctx: CellContext) -> CellContext:
    return CellContext(ctx.track, ctx.speed_kmh, 0.0, 0.0, 1.0, ctx.cache_dir, ctx.paper_dir)


class _Robust:
    """Factory of ``robust-worst`` / ``robust-mean``: one signal for the paper's whole grid."""

    ship_controller = True  # small objects; their signals come from the driver's files

    def __init__(self, objective: str) -> None:
        self.objective = objective

    def signal(self, ctx: CellContext) -> tuple[TwoPulse, dict[str, Any]]:
        from baselines.driver import default_signal
        from baselines.robust import robust_signal

        # screened as starting points: the track's stored signal and the Fig. 12 optima
        x0 = [TwoPulse(*default_signal(ctx.track))]
        x0 += [c["signal"] for c in paper_cell_optima(ctx.track, ctx.paper_dir).values()
               if _close(c["speed_kmh"], ctx.speed_kmh)]
        return robust_signal(ctx.track, ctx.speed_kmh, self.objective, ctx.cache_dir, x0=x0)

    def cache_paths(self, contexts: Iterable[CellContext]) -> set[Path]:
        """The signal caches this factory reads for these cells."""
        from baselines.robust import robust_cache_path

        return {robust_cache_path(c.cache_dir, c.track, c.speed_kmh, self.objective)
                for c in contexts if c.cache_dir is not None}

    def prepare(self, contexts: Iterable[CellContext]) -> None:
        seen = set()
        for c in contexts:
            key = (c.track, c.speed_kmh)
            if key not in seen:
                seen.add(key)
                self.signal(c)

    def __call__(self, ctx: CellContext) -> Controller:
        sig, meta = self.signal(ctx)
        return OpenLoopSignal(sig, name=f"robust-{self.objective}",
                              meta={**meta, "params": sig.as_dict()})


class _Driver:
    """Factory of ``driver``: the preview LQR driver (gains depend on the speed only)."""

    ship_controller = True  # a small object (gains are computed at reset)

    def __call__(self, ctx: CellContext) -> Controller:
        from baselines.driver import PreviewDriver

        return PreviewDriver()


NAMED_CONTROLLERS: dict[str, ControllerFactory] = {
    "optimum-nominal": _OptimumNominal(),
    "optimum-cell": _OptimumCell(),
    "robust-worst": _Robust("worst"),
    "robust-mean": _Robust("mean"),
    "driver": _Driver(),
}
# what a sweep runs unless told otherwise (``steer-env grid``, ``steer-env reproduce``)
DEFAULT_CONTROLLERS = tuple(NAMED_CONTROLLERS)
ALIASES: dict[str, str] = {"optimum": "optimum-nominal"}


__all__ = ["ALIASES", "DEFAULT_CONTROLLERS", "NAMED_CONTROLLERS", "PAPER_DIR", "PAPER_MANOEUVRES",
           "cell_optimum_signal", "optimise_cells", "paper_cell_optima", "paper_optimum_jw",
           "signal_cache_path"]
