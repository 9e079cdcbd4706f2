"""The paper's optimised points: Fig. 10 (the optimal two-pulse signal over corridor length x
speed, overtaking) and the speed check (is avoiding feasible at each speed?), both on the
nominal model with the budgets of ``experiments.paper.protocol``, checkpointed per point.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.evaluation import make_spec
from baselines.optimise import OptimiseConfig, OptimResult, Problem, optimise_many
from baselines.sinusoid import SignalBounds, TwoPulseFamily
from experiments.paper.cells import fmt_jw, parse_jw
from experiments.paper.checkpoint import (
    Checkpoint,
    flag,
    jw_text,
    number,
    read_json_object,
    settings_key,
    terms,
    text_or_none,
    vector,
)
from experiments.paper.protocol import (
    FIG10_CONFIG,
    FIG10_CORRIDORS_M,
    FIG10_KEY,
    FIG10_SPEEDS_KMH,
    FIG12_CONFIGS,
    PROTOCOL_VERSION,
    SPEED_CHECK_KMH,
    SPEEDS_KEY,
    manoeuvre_spec,
    problem_seed,
    with_seed,
)
from steer_env.batch import RunSpec
from steer_env.params import VehicleParams
from steer_env.tracks import overtaking

_POINT_FIELDS = {"params": vector(len(TwoPulseFamily.names)), "jw": jw_text, "terms": terms,
                 "a_y_max": number, "feasible": flag}


def _optimise_points(
    part: str,
    out_dir: str | Path,
    points: Mapping[str, tuple[RunSpec, int, str]],
    record: Callable[[str, OptimResult], dict[str, Any]],
    fields: Mapping[str, Callable[[Any], Any]],
    what: str,
    config: OptimiseConfig,
    seed: int,
    progress: bool,
    force: bool,
    log: Callable[[str], None],
) -> dict[str, dict[str, Any]]:
    """Optimise the two-pulse signal for each of ``points`` (name -> (run, problem seed,
    label)) on the nominal model, the missing ones concurrently, checkpointed in
    ``<out>/cache/<part>.json`` (one record a point: the result's Jw, terms, a_ymax,
    feasibility and parameters and ``record(name, result)``, whose ``fields`` a cached record
    must have; ``what`` names the points in the log). Returns the records by name."""
    cfg = with_seed(config, seed)
    ck = Checkpoint(Path(out_dir) / "cache" / f"{part}.json",
                    settings_key(part=part, version=PROTOCOL_VERSION, seed=seed,
                                 config=cfg.as_dict()), seed, log)
    done = {} if force else ck.points({**_POINT_FIELDS, **fields})
    todo = [name for name in points if name not in done]
    if todo:
        problems = [Problem(spec=spec, family=TwoPulseFamily(SignalBounds.for_spec(spec)),
                            seed=pseed, label=label)
                    for spec, pseed, label in (points[name] for name in todo)]
        res = optimise_many(problems, cfg, progress=part if progress else False,
                            resimulate=False)
        for name, r in zip(todo, res, strict=True):
            done[name] = {"jw": fmt_jw(r.jw, 9), "terms": r.terms, "a_y_max": r.a_y_max,
                          "feasible": r.feasible, "params": [float(v) for v in r.params],
                          **record(name, r)}
        ck.save(points=done, wall_s=res[0].wall_s)
        log(f"{part}: optimised {len(todo)} {what} in {res[0].wall_s:.1f} s")
    return {name: done[name] for name in points}


@dataclass
class Fig10Point:
    """The optimum on one (corridor length [m], speed [km/h]) point of Fig. 10."""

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
    vehicle: VehicleParams | None = None,
) -> tuple[list[Fig10Point], float]:
    """Optimal two-pulse signals for overtaking on the nominal model over corridor L x speed V.

    Checkpointed per point; missing points are optimised concurrently. Returns the points
    (corridor-major) and the wall time [s].
    """
    t0 = time.perf_counter()
    grid = {f"{L:g}@{V:g}": (float(L), float(V)) for L in corridors_m for V in speeds_kmh}
    points = {name: (make_spec(overtaking(corridor_m=L), V, vehicle=vehicle),
                     # keyed by L [mm] and V [m/h]
                     problem_seed(seed, FIG10_KEY, round(1000 * L), round(1000 * V)),
                     f"L {L:g} m, V {V:g} km/h")
              for name, (L, V) in grid.items()}
    recs = _optimise_points(
        "fig10", out_dir, points,
        lambda name, _r: {"corridor_m": grid[name][0], "speed_kmh": grid[name][1]},
        {"corridor_m": number, "speed_kmh": number}, "points", config, seed, progress, force,
        log)
    out = [Fig10Point(L, V, np.asarray(p["params"]), parse_jw(p["jw"]), dict(p["terms"]),
                      float(p["a_y_max"]), bool(p["feasible"]))
           for (L, V), p in zip(grid.values(), recs.values(), strict=True)]
    return out, time.perf_counter() - t0


def run_speed_check(
    out_dir: str | Path,
    speeds_kmh: Sequence[float] = SPEED_CHECK_KMH,
    seed: int = 0,
    config: OptimiseConfig = FIG12_CONFIGS["avoiding"],
    progress: bool = False,
    force: bool = False,
    log: Callable[[str], None] = print,
    vehicle: VehicleParams | None = None,
) -> tuple[list[dict[str, Any]], float]:
    """Is avoiding (ISO 3888-2) feasible on the nominal model at each speed [km/h]? The best
    record found per speed (checkpointed) and the wall time [s]."""
    t0 = time.perf_counter()
    speeds = {f"{float(v):g}": float(v) for v in speeds_kmh}
    points = {name: (manoeuvre_spec("avoiding", None, v, vehicle),
                     problem_seed(seed, SPEEDS_KEY, round(1000 * v)),
                     f"{v:g} km/h") for name, v in speeds.items()}
    recs = _optimise_points(
        "speeds", out_dir, points,
        lambda name, r: {"speed_kmh": speeds[name], "failure": r.failure, "miss": r.miss},
        {"speed_kmh": number, "failure": text_or_none, "miss": number}, "speeds", config,
        seed, progress, force, log)
    return list(recs.values()), time.perf_counter() - t0


def compute_walls(out_dir: str | Path) -> dict[str, float]:
    """Wall times [s] recorded in the fig10 / speeds checkpoints when they were computed."""
    out = {}
    for name in ("fig10", "speeds"):
        data = read_json_object(Path(out_dir) / "cache" / f"{name}.json")
        w = None if data is None else data.get("wall_s")
        if isinstance(w, (int, float)) and not isinstance(w, bool):
            out[name] = float(w)
    return out


__all__ = ["Fig10Point", "compute_walls", "run_fig10", "run_speed_check"]
