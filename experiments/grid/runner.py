"""The sweep: the controllers' preparations (optimised signals), each unit's content-addressed
key, each unit not cached under its key run on a backend and cached as it finishes; all rows.

Stages, each resumable: (1) preparation: the signals every open-loop controller plays, optimised
where no sound cached signal exists (``baselines.named.optimise_cells`` checkpoints them a chunk
of cells at a time); (2) keys: every unit's key (``experiments.grid.cache``), the cached units
read through the validated reader; (3) units: the rest, each written atomically as it finishes.
The out-dir is held with a lock for the whole sweep (``steer_env.io.dir_lock``): a second sweep
on it is refused. SIGINT at any stage raises ``SweepInterrupted`` saying what is kept.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from baselines.controller import CellContext, ControllerFactory
from baselines.named import paper_optimum_jw
from experiments.controllers import resolve_controller
from experiments.errors import SweepInterrupted
from experiments.grid.backend import Backend, Contexts, Done, Unit
from experiments.grid.cache import (
    FORCED,
    cell_path,
    code_version,
    controller_identity,
    from_json,
    json_safe,
    load_unit,
    unit_key,
)
from experiments.grid.local import run_local
from experiments.grid.result import GridResult
from experiments.grid.spec import GridSpec
from steer_env.io import atomic_write_json, dir_lock, output_dir
from steer_env.provenance import current_command
from steer_env.quantities import Cell


def _run_ray(todo: Sequence[Unit], spec: GridSpec, out_dir: Path, contexts: Contexts,
             done: Done, **options: Any) -> None:
    """The ray backend (``experiments.grid.ray``; Ray imported only when it runs). ``options``:
    ``address`` (None: ``ray.init()``'s own resolution), ``max_in_flight``, ``max_retries``."""
    from experiments.grid.ray import run_ray

    run_ray(todo, spec, out_dir, contexts, done, **options)


BACKENDS: dict[str, Backend] = {"local": run_local, "ray": _run_ray}


def _row(name: str, spec: GridSpec, cell: Cell,
         data: Mapping[str, Any], paper_dir: Path | None) -> dict[str, Any]:
    """A result row from a cached unit, with the per-cell optimum and the regret."""
    speed, ratio, fp, fr = cell
    res = data["result"]
    jw = from_json(res["jw"])
    opt = paper_optimum_jw(spec.track, speed, fp, fr, ratio, paper_dir)
    regret = None if opt is None else (jw - opt if math.isfinite(jw) else math.inf)
    return {
        "controller": name, "track": spec.track, "speed_kmh": speed, "static_ratio": ratio,
        "freeplay_rad": fp, "friction_nm": fr,
        "friction_static_nm": cell.friction_static_nm,
        "n_episodes": res["n_episodes"], "success_rate": res["success_rate"], "jw": jw,
        "jw_feasible_mean": from_json(res["jw_feasible_mean"]),
        "jw_worst": from_json(res["jw_worst"]),
        "jw_steering": res["jw_steering"], "jw_precision": res["jw_precision"],
        "jw_comfort": res["jw_comfort"], "d_min_m": res["d_min_m"],
        "a_y_max_mps2": res["a_y_max_mps2"], "failures": dict(res["failures"]),
        "mean_progress": res["mean_progress"], "jw_optimum_cell": opt, "regret": regret,
        "wall_s": res["wall_s"],
    }


def _resolve(controllers: Sequence[str]) -> list[tuple[str, ControllerFactory]]:
    if not controllers:
        raise ValueError("--controllers: no controllers given")
    resolved: list[tuple[str, ControllerFactory]] = []
    for c in controllers:
        name, factory = resolve_controller(str(c))
        if name in [n for n, _ in resolved]:
            raise ValueError(f"--controllers: {c!r} is given twice")
        resolved.append((name, factory))
    return resolved


def run_grid(
    spec: GridSpec,
    controllers: Sequence[str],
    out_dir: str | Path,
    backend: str = "local",
    progress: bool = True,
    force: bool = False,
    paper_dir: Path | None = None,
    on_unit_done: Callable[[str, Cell], None] | None = None,
    signals_dir: str | Path | None = None,
    backend_options: Mapping[str, Any] | None = None,
    log: Callable[[str], None] = print,
) -> GridResult:
    """Run (or resume) the sweep and return its rows; see the module docstring.

    ``controllers``: registry names (``experiments.controllers.CONTROLLERS``, aliases) or SB3 run
    directories. ``force``: recompute every unit. ``on_unit_done(name, cell)``: called after each
    unit is written (tests use it to interrupt a sweep). ``signals_dir``: where optimised
    signals (robust, per-cell) are cached (default ``out_dir/signals``; share it between
    sweeps of the same track to optimise once). ``backend``: ``"local"`` (this process) or
    ``"ray"`` (Ray tasks, ``experiments.grid.ray``; the same numbers); ``backend_options``:
    keywords of the backend (ray: ``address``, ``max_in_flight``, ``max_retries``). ``log``
    gets the warnings about bad cache files."""
    t_start = time.perf_counter()
    if backend not in BACKENDS:
        raise ValueError(f"--backend = {backend!r} is not available: allowed {sorted(BACKENDS)}")
    resolved = _resolve(controllers)
    out = output_dir("--out-dir", out_dir)
    signals = out / "signals" if signals_dir is None else output_dir("--signals-dir",
                                                                      signals_dir)

    def context(cell: Cell) -> CellContext:
        speed, ratio, fp, fr = cell
        return CellContext(spec.track, speed, fp, fr, ratio, signals, paper_dir)

    stage = "preparing the controllers' signals"
    todo: list[Unit] = []
    rows_data: dict[tuple[str, Cell], dict[str, Any]] = {}
    with dir_lock(out, "--out-dir", "another sweep"):
        try:
            t_prep = time.perf_counter()
            for _, factory in resolved:  # every cell: a unit's key names the signal it plays
                prepare = getattr(factory, "prepare", None)
                if prepare is not None:
                    prepare([context(c) for c in spec.cells])
            prepare_s = time.perf_counter() - t_prep
            stage = "reading the cache"
            code = code_version()
            keys: dict[tuple[str, Cell], dict[str, Any]] = {}
            reasons: Counter[str] = Counter()
            meta: dict[str, Any] = {}
            for name, factory in resolved:
                for cell in spec.cells:
                    key = unit_key(name, controller_identity(factory, context(cell)), spec, cell,
                                   code)
                    keys[(name, cell)] = key
                    data, why = (None, FORCED) if force else load_unit(
                        cell_path(out, name, spec, cell), key, log)
                    if data is None:
                        todo.append((name, factory, cell))
                        reasons[str(why)] += 1
                    else:
                        rows_data[(name, cell)] = data
                        meta.setdefault(name, data.get("controller_meta", {}))
            cached = len(rows_data)
            stage = "running the units"
            _run_units(todo, spec, out, context, keys, rows_data, meta, backend,
                       backend_options, progress, on_unit_done)
        except KeyboardInterrupt:
            n_done = len(rows_data)
            raise SweepInterrupted(
                f"interrupted while {stage}: {n_done} of {len(resolved) * len(spec.cells)} "
                f"units are cached in {out / 'cells'} and every optimised signal finished so "
                f"far in {signals}; rerun the same command to resume ({current_command()})"
            ) from None
    rows = [_row(name, spec, cell, rows_data[(name, cell)], paper_dir)
            for name, _ in resolved for cell in spec.cells]
    return GridResult(spec=spec, controllers=[n for n, _ in resolved], rows=rows,
                      computed=len(todo), cached=cached, wall_s=time.perf_counter() - t_start,
                      controller_meta=meta, prepare_s=prepare_s, recomputed=dict(reasons))


def _run_units(todo: list[Unit], spec: GridSpec, out: Path, context: Contexts,
               keys: Mapping[tuple[str, Cell], dict[str, Any]],
               rows_data: dict[tuple[str, Cell], dict[str, Any]], meta: dict[str, Any],
               backend: str, backend_options: Mapping[str, Any] | None, progress: bool,
               on_unit_done: Callable[[str, Cell], None] | None) -> None:
    """The units of ``todo`` on the backend, each cached as it finishes."""
    bar = None
    if progress and todo:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(todo), desc=f"grid {spec.track}", unit="cell")

    def done(name: str, cell: Cell, result: dict[str, Any],
             cmeta: dict[str, Any]) -> None:
        data = {"key": keys[(name, Cell(*cell))], "result": json_safe(result),
                "controller_meta": json_safe(cmeta)}
        atomic_write_json(cell_path(out, name, spec, cell), data)
        rows_data[(name, Cell(*cell))] = data
        meta.setdefault(name, data["controller_meta"])
        if bar is not None:
            bar.set_postfix_str(f"{name} fp {cell[2]:g} fr {cell[3]:g}: success "
                                f"{result['success_rate']:.0%}")
            bar.update(1)
        if on_unit_done is not None:
            on_unit_done(name, cell)

    try:
        BACKENDS[backend](todo, spec, out, context, done, **dict(backend_options or {}))
    finally:
        if bar is not None:
            bar.close()


def summary(result: GridResult) -> str:
    """``N units computed (why), M from the cache``: the why counts the reasons (not cached
    yet, the code changed, the controller changed, a bad cache file, --force, ...)."""
    why = ", ".join(f"{n} {r}" for r, n in sorted(result.recomputed.items(),
                                                  key=lambda kv: (-kv[1], kv[0])))
    return (f"{result.computed} units computed" + (f" ({why})" if why else "")
            + f", {result.cached} from the cache")


__all__ = ["BACKENDS", "run_grid", "summary"]
