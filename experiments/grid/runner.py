"""The sweep: each uncached (controller, cell) unit run on a backend and cached; all rows.

Each unit is written to the cache as it finishes (``experiments.grid.cache``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from baselines.controller import CellContext, ControllerFactory
from baselines.named import paper_optimum_jw
from experiments.controllers import resolve_controller
from experiments.grid.backend import Backend, Contexts, Done, Unit
from experiments.grid.cache import cell_key, cell_path, from_json, json_safe, load_cell
from experiments.grid.local import run_local
from experiments.grid.result import GridResult
from experiments.grid.spec import GridSpec
from steer_env.io import atomic_write_json
from steer_env.quantities import Cell


def _run_ray(todo: Sequence[Unit], spec: GridSpec, out_dir: Path, contexts: Contexts,
             done: Done, **options: Any) -> None:
    """The ray backend (``experiments.grid.ray``; Ray imported only when it runs). ``options``:
    ``address`` (None: ``ray.init()``'s own resolution), ``max_in_flight``."""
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
) -> GridResult:
    """Run (or resume) the sweep and return its rows; see the module docstring.

    ``controllers``: registry names (``experiments.controllers.CONTROLLERS``, aliases) or SB3 run
    directories. ``force``: recompute every unit. ``on_unit_done(name, cell)``: called after each
    unit is written (tests use it to interrupt a sweep). ``signals_dir``: where optimised
    signals (robust, per-cell) are cached (default ``out_dir/signals``; share it between
    sweeps of the same track to optimise once). ``backend``: ``"local"`` (this process) or
    ``"ray"`` (Ray tasks, ``experiments.grid.ray``; the same numbers); ``backend_options``:
    keywords of the backend (ray: ``address``, ``max_in_flight``)."""
    t_start = time.perf_counter()
    if backend not in BACKENDS:
        raise ValueError(f"--backend = {backend!r} is not available: allowed {sorted(BACKENDS)}")
    if not controllers:
        raise ValueError("--controllers: no controllers given")
    out = Path(out_dir)
    resolved: list[tuple[str, ControllerFactory]] = []
    for c in controllers:
        name, factory = resolve_controller(str(c))
        if name in [n for n, _ in resolved]:
            raise ValueError(f"--controllers: {c!r} is given twice")
        resolved.append((name, factory))
    signals_dir = out / "signals" if signals_dir is None else Path(signals_dir)

    def context(cell: Cell) -> CellContext:
        speed, ratio, fp, fr = cell
        return CellContext(spec.track, speed, fp, fr, ratio, signals_dir, paper_dir)

    todo: list[Unit] = []
    rows_data: dict[tuple[str, Cell], dict[str, Any]] = {}
    meta: dict[str, Any] = {}
    for name, factory in resolved:
        for cell in spec.cells:
            data = None if force else load_cell(cell_path(out, name, spec, cell),
                                                cell_key(name, spec, cell))
            if data is None:
                todo.append((name, factory, cell))
            else:
                rows_data[(name, cell)] = data
                meta.setdefault(name, data.get("controller_meta", {}))
    cached = len(rows_data)
    t_prep = time.perf_counter()
    for name, factory in resolved:
        cells = [c for n, _, c in todo if n == name]
        prepare = getattr(factory, "prepare", None)
        if cells and prepare is not None:
            prepare([context(c) for c in cells])
    prepare_s = time.perf_counter() - t_prep

    bar = None
    if progress and todo:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(todo), desc=f"grid {spec.track}", unit="cell")

    def done(name: str, cell: Cell, result: dict[str, Any],
             cmeta: dict[str, Any]) -> None:
        data = {"key": cell_key(name, spec, cell), "result": json_safe(result),
                "controller_meta": json_safe(cmeta)}
        atomic_write_json(cell_path(out, name, spec, cell), data)
        rows_data[(name, cell)] = data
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
    rows = [_row(name, spec, cell, rows_data[(name, cell)], paper_dir)
            for name, _ in resolved for cell in spec.cells]
    return GridResult(spec=spec, controllers=[n for n, _ in resolved], rows=rows,
                      computed=len(todo), cached=cached, wall_s=time.perf_counter() - t_start,
                      controller_meta=meta, prepare_s=prepare_s)



__all__ = ["BACKENDS", "run_grid"]
