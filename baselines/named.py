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
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from baselines.controller import CellContext, Controller, ControllerFactory, OpenLoopSignal
from baselines.sinusoid import TwoPulse
from steer_env import records as rec
from steer_env.io import atomic_write_json
from steer_env.params import SteeringParams
from steer_env.provenance import provenance
from steer_env.quantities import static_friction_nm

# results/paper beside the package (a source checkout); absent in an installed wheel
PAPER_DIR = Path(__file__).resolve().parents[1] / "results" / "paper"
# the paper's two manoeuvres (results/paper/fig12_<manoeuvre>.json) and the track each runs on
PAPER_MANOEUVRES = {"avoiding": "iso3888-2", "overtaking": "overtaking"}
_MANOEUVRE_OF = {track: name for name, track in PAPER_MANOEUVRES.items()}
# 2: a cell's signal file holds its key (the cell and the optimiser's config) and provenance
SIGNAL_VERSION = 2
# cells optimised together (one kernel call per generation) between two checkpoints: each
# chunk's signals are written as soon as it ends, so an interrupted sweep keeps them
SIGNAL_CHUNK = 8
# a signal file without a key (written before SIGNAL_VERSION 2) is used only if its stored Jw
# and terms replay on its cell to this relative tolerance (a file of another cell does not)
REPLAY_RTOL = 1e-6
# the per-cell optimisation's config (None: the default ``OptimiseConfig``; tests set a tiny one)
CELL_CONFIG: Any = None
_TWO_PULSE_FIELDS = rec.record({k: rec.number() for k in ("t1_s", "a1_rad", "f1_hz", "t2_s",
                                                         "a2_rad", "f2_hz")})


def two_pulse_params(v: Any) -> dict[str, float]:
    """A two-pulse signal's parameters: six finite numbers within ``TwoPulse``'s bounds."""
    params = _TWO_PULSE_FIELDS(v)
    TwoPulse(**params)  # its own range checks, naming the field
    return params


def _json(v: Any) -> Any:
    return json.loads(json.dumps(v, sort_keys=True, default=str))


def _stat(path: Path) -> tuple[int, int]:
    st = path.stat()
    return st.st_mtime_ns, st.st_size


# --- stored optimised signals ---------------------------------------------------------------------
def _close(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-9 * max(1.0, abs(a), abs(b))


_FIG12_CELL = rec.record({"params": two_pulse_params, "freeplay_rad": rec.number(0.0),
                          "friction_nm": rec.number(0.0),
                          "own_terms": rec.mapping_of(rec.number(0.0))})
_PAPER_READ: dict[str, tuple[tuple[int, int], dict[tuple[float, float], dict[str, Any]]]] = {}


def _check_fig12(data: Any) -> dict[str, Any]:
    d = rec.check(data, {"speed_kmh": rec.number(0.0), "cells": rec.list_of(_FIG12_CELL)})
    for i, c in enumerate(d["cells"]):
        try:
            jw = _parse_float(c.get("own_jw"))
        except (TypeError, ValueError):
            raise rec.BadRecord(f"cells[{i}].own_jw = {c.get('own_jw')!r} is not a Jw") from None
        if math.isnan(jw) or jw < 0.0:
            raise rec.BadRecord(f"cells[{i}].own_jw = {c.get('own_jw')!r} is not a Jw")
    return d


def paper_cell_optima(track: str, paper_dir: Path | None = None) -> dict[tuple[float, float],
                                                                        dict[str, Any]]:
    """The Fig. 12 optima of a track (its own model's Jw on the diagonal), from
    ``results/paper/fig12_<manoeuvre>.json``: {(freeplay_rad, friction_nm): {"signal": TwoPulse,
    "jw": float, "terms": dict, "speed_kmh": float}}; empty when the file does not exist, or
    (after a warning naming it) when it is not a sound Fig. 12 file."""
    man = _MANOEUVRE_OF.get(track)
    path = (paper_dir or PAPER_DIR) / f"fig12_{man}.json"
    if man is None or not path.is_file():
        return {}
    stamp = _stat(path)
    hit = _PAPER_READ.get(str(path))
    if hit is not None and hit[0] == stamp:  # read (and warned about) once per version
        return hit[1]
    data = rec.read_checked(path, _check_fig12, "Fig. 12 file", then="its cells' optima are "
                            "optimised instead")
    out: dict[tuple[float, float], dict[str, Any]] = {}
    for c in (data or {}).get("cells", []):
        out[(float(c["freeplay_rad"]), float(c["friction_nm"]))] = {
            "signal": TwoPulse(**c["params"]),
            "jw": _parse_float(c["own_jw"]),
            "terms": dict(c["own_terms"]),
            "speed_kmh": float(data["speed_kmh"]),
            "source": str(path),
        }
    _PAPER_READ[str(path)] = (stamp, out)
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


def cell_config() -> Any:
    """The per-cell optimisation's ``OptimiseConfig`` (``CELL_CONFIG`` or the default)."""
    from baselines.optimise import OptimiseConfig

    return CELL_CONFIG if CELL_CONFIG is not None else OptimiseConfig()


def signal_key(ctx: CellContext, kind: str, config: Any) -> dict[str, Any]:
    """What a cell's signal file holds the answer to: the cell and the optimiser's config."""
    return _json({"version": SIGNAL_VERSION, "kind": kind, "track": ctx.track,
                  "speed_kmh": ctx.speed_kmh, "freeplay_rad": ctx.freeplay_rad,
                  "friction_nm": ctx.friction_nm, "static_ratio": ctx.static_ratio,
                  "config": config.as_dict()})


_SIGNAL_FILE = {"params": two_pulse_params, "jw": rec.nullable(rec.number(0.0)),
                "terms": rec.mapping_of(rec.number(0.0))}
# files read and checked this process: path -> ((mtime, size), the data)
_VERIFIED: dict[str, tuple[tuple[int, int], dict[str, Any]]] = {}


def _steering(ctx: CellContext) -> SteeringParams:
    return SteeringParams(freeplay_rad=ctx.freeplay_rad, friction_nm=ctx.friction_nm,
                          friction_static_nm=static_friction_nm(ctx.friction_nm,
                                                                ctx.static_ratio))


def _replays(items: Sequence[tuple[CellContext, dict[str, Any]]]) -> list[bool]:
    """Whether each (cell, file data) pair's stored Jw and terms are what its signal gives on
    that cell (one kernel call per track and speed)."""
    import numpy as np

    from baselines.evaluation import evaluate, make_spec
    from steer_env.batch import control_segments
    from steer_env.simulate import TERM_NAMES

    ok = [False] * len(items)
    groups: dict[tuple[str, float, float, float], list[int]] = {}
    for i, (ctx, data) in enumerate(items):
        cfg = data.get("config") or {}
        key = (ctx.track, ctx.speed_kmh, float(cfg.get("signal_dt", 0.01)),
               float(cfg.get("dt", 1e-3)))
        groups.setdefault(key, []).append(i)
    for (track, speed, sdt, dt), idx in groups.items():
        specs = [make_spec(track, speed, _steering(items[i][0])) for i in idx]
        t = np.arange(control_segments(specs, sdt) + 1) * sdt
        rows = np.stack([TwoPulse(**items[i][1]["params"])(t) for i in idx])
        ev = evaluate(rows, specs, sdt, dt)
        for k, i in enumerate(idx):
            data = items[i][1]
            stored = [_parse_float(data["jw"]), *(float(data["terms"].get(n, math.nan))
                                                  for n in TERM_NAMES)]
            got = [float(ev.jw[k]), *(float(v) for v in ev.terms[k])]
            ok[i] = all(a == b or math.isclose(a, b, rel_tol=REPLAY_RTOL, abs_tol=1e-300)
                        for a, b in zip(stored, got, strict=True))
    return ok


def _read_signals(contexts: Sequence[CellContext], kind: str,
                  warn: Callable[[str], None] = print) -> list[dict[str, Any] | None]:
    """Each context's cached signal (its file's data with ``"signal"``), or None where there is
    none, or (after a warning naming the file) where the file is not sound: unreadable, a field
    missing or out of range, the key of another cell or config, or, for a file without a key,
    a stored Jw that its signal does not replay on the cell."""
    out: list[dict[str, Any] | None] = [None] * len(contexts)
    legacy: list[tuple[int, Path, tuple[int, int], dict[str, Any]]] = []
    cfg = None
    for i, ctx in enumerate(contexts):
        path = signal_cache_path(ctx, kind, True)
        if path is None or not path.is_file():
            continue
        stamp = _stat(path)
        hit = _VERIFIED.get(str(path))
        if hit is not None and hit[0] == stamp:
            out[i] = hit[1]
            continue
        data = rec.read_checked(path, lambda d: rec.check(d, _SIGNAL_FILE), "cached signal",
                                warn, then="re-optimising it")
        if data is None:
            continue
        if "key" not in data:
            legacy.append((i, path, stamp, data))
            continue
        cfg = cfg or cell_config()
        want = signal_key(ctx, kind, cfg)
        if data["key"] != want:
            diff = sorted(k for k in want if data["key"].get(k) != want[k]) \
                if isinstance(data["key"], dict) else ["key"]
            warn(f"warning: {path} holds the signal of another problem (its {', '.join(diff)} "
                 "differ); re-optimising it")
            continue
        out[i] = _accept(path, stamp, data)
    if legacy:
        for (i, path, stamp, data), good in zip(legacy, _replays(
                [(contexts[i], d) for i, _, _, d in legacy]), strict=True):
            if not good:
                warn(f"warning: {path} is not a sound cached signal (its stored Jw does not "
                     "replay on its cell: a file of another cell?); re-optimising it")
                continue
            out[i] = _accept(path, stamp, data)
    return out


def _accept(path: Path, stamp: tuple[int, int], data: dict[str, Any]) -> dict[str, Any]:
    """A verified signal file's data with its ``"signal"``, remembered by path and stamp."""
    data["signal"] = TwoPulse(**data["params"])
    _VERIFIED[str(path)] = (stamp, data)
    return data


def _save_signal(path: Path | None, signal: TwoPulse, **extra: Any) -> None:
    if path is not None:
        atomic_write_json(path, {"params": signal.as_dict(), **extra,
                                 "provenance": provenance()})


def optimise_cells(contexts: Iterable[CellContext], kind: str = "optimum-cell",
                   log: Callable[[str], None] | None = None) -> int:
    """Optimise the two-pulse signal of every cell that has neither a Fig. 12 optimum nor a
    sound cached one (``cell_config()``), ``SIGNAL_CHUNK`` cells at a time (one kernel call
    per generation for a chunk), each chunk's signals cached in the contexts' ``cache_dir`` as
    soon as it ends: an interrupted sweep keeps every finished chunk. The numbers do not depend
    on the chunking (each problem's CMA-ES has its own seeds; kernel rows are independent).
    Returns how many signals were optimised."""
    from baselines.optimise import Problem, default_family, make_spec, optimise_many

    todo: list[CellContext] = []
    for ctx in contexts:
        if _paper_cell(ctx) is None and ctx not in todo:
            todo.append(ctx)
    todo = [c for c, d in zip(todo, _read_signals(todo, kind), strict=True) if d is None]
    if not todo:
        return 0
    cfg = cell_config()
    for k in range(0, len(todo), SIGNAL_CHUNK):
        chunk = todo[k:k + SIGNAL_CHUNK]
        if log is not None:
            log(f"optimising signals {k + 1}-{k + len(chunk)} of {len(todo)} ({kind})")
        problems = []
        for ctx in chunk:
            spec = make_spec(ctx.track, ctx.speed_kmh, _steering(ctx))
            problems.append(Problem(spec=spec, family=default_family(spec), seed=cfg.seed,
                                    label=f"{ctx.track} fp {ctx.freeplay_rad:g} fr "
                                          f"{ctx.friction_nm:g}"))
        results = optimise_many(problems, cfg, resimulate=False)
        for ctx, r in zip(chunk, results, strict=True):
            _save_signal(signal_cache_path(ctx, kind, True), TwoPulse.from_array(r.params),
                         key=signal_key(ctx, kind, cfg), jw=r.jw if r.feasible else None,
                         terms=r.terms, failure=r.failure,
                         source="baselines.optimise.optimise_many", config=cfg.as_dict())
    return len(todo)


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
    data = _read_signals([ctx], "optimum-cell")[0]
    if data is None and ctx.cache_dir is not None:
        optimise_cells([ctx])
        data = _read_signals([ctx], "optimum-cell")[0]
    if data is None:  # no cache directory: optimise without caching
        from baselines.optimise import optimise

        r = optimise(ctx.track, ctx.speed_kmh, steering=_steering(ctx), config=cell_config())
        return TwoPulse.from_array(r.params), {"source": "baselines.optimise.optimise",
                                               "jw": r.jw}
    return data["signal"], {k: v for k, v in data.items()
                            if k not in ("signal", "params", "key", "provenance", "config")}


def _signal_identity(kind: str, sig: TwoPulse) -> dict[str, Any]:
    """A signal controller's identity for the unit caches (``experiments.grid.cache``): what it
    plays. Played by ``OpenLoopSignal`` at its default rate (the code version covers that)."""
    return {"kind": kind, "signal": sig.as_dict()}


class _OptimumCell:
    """Factory of ``optimum-cell``: each cell's own optimised signal."""

    ship_controller = True  # small objects; their signals come from the driver's files

    def prepare(self, contexts: Iterable[CellContext]) -> None:
        optimise_cells([c for c in contexts if c.cache_dir is not None])

    def cache_paths(self, contexts: Iterable[CellContext]) -> set[Path]:
        """The signal caches this factory reads for these cells."""
        return {p for c in contexts if (p := signal_cache_path(c, "optimum-cell", True))}

    def identity(self, ctx: CellContext) -> dict[str, Any]:
        return _signal_identity("optimum-cell", cell_optimum_signal(ctx)[0])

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

    def identity(self, ctx: CellContext) -> dict[str, Any]:
        return _signal_identity("optimum-nominal", cell_optimum_signal(_nominal(ctx))[0])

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

    def identity(self, ctx: CellContext) -> dict[str, Any]:
        return _signal_identity(f"robust-{self.objective}", self.signal(ctx)[0])

    def __call__(self, ctx: CellContext) -> Controller:
        sig, meta = self.signal(ctx)
        return OpenLoopSignal(sig, name=f"robust-{self.objective}",
                              meta={**meta, "params": sig.as_dict()})


class _Driver:
    """Factory of ``driver``: the preview LQR driver (gains depend on the speed only)."""

    ship_controller = True  # a small object (gains are computed at reset)

    def identity(self, ctx: CellContext) -> dict[str, Any]:
        from baselines.driver import PreviewDriver

        meta = PreviewDriver().meta
        return {"kind": "driver", "config": meta["config"], "reference": meta["reference"]}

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
           "SIGNAL_CHUNK", "cell_config", "cell_optimum_signal", "optimise_cells",
           "paper_cell_optima", "paper_optimum_jw", "signal_cache_path", "signal_key"]
