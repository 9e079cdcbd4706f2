"""The robustness benchmark: controllers x a freeplay x friction grid (x speeds x static/kinetic
friction ratios) x seeds, on one track.

Every (controller, cell) is one unit of work: its episodes run in the track's env with the
cell's freeplay [rad], kinetic friction [Nm], static friction (= ratio x kinetic) and speed
[km/h] fixed through ``reset(options=...)``, one episode per seed (one only when the controller
is deterministic: the env is then deterministic too). Each finished unit is written at once,
atomically, to ``DIR/cells/<controller>/<cell>.json``; a later run with the same ``DIR`` reuses
every unit whose key (controller, track, cell, seeds) matches, so a killed sweep continues where
it stopped, with no unit done twice and no half-written file. Units run on a backend
(``BACKENDS``): ``local`` (this process) or ``ray`` (Ray tasks, ``baselines.grid_ray``; the
same numbers, resumable the same way). Results (``write_outputs``):

- ``grid.json``: ``rows[]`` (one per controller and cell: ``controller``, ``freeplay_rad``,
  ``friction_nm``, ``speed_kmh``, ``static_ratio``, ``success_rate``, ``jw`` (mean Jw over the
  episodes; null = infinite, i.e. some episode infeasible), ``jw_feasible_mean``, ``jw_worst``,
  the three terms ``jw_steering`` / ``jw_precision`` / ``jw_comfort`` (means over the feasible
  episodes), ``failures`` (cause -> count), ``jw_optimum_cell`` (the per-cell optimised open-loop
  Jw, Fig. 12's diagonal, where ``results/paper`` has the cell) and ``regret`` (``jw -
  jw_optimum_cell``), the spec, the frontier, provenance and wall times;
- ``grid.csv`` (the rows, long form; inf written as ``inf``), ``grid.md`` (tables per
  controller), ``heatmaps/<controller>_<metric>.png``, ``grid_overview.png`` (controllers side
  by side: success rate and Jw over the grid), ``frontier.png`` (per controller and friction,
  the freeplay at which success first drops below 95 %).
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from baselines.controllers import (
    CellContext,
    Controller,
    ControllerFactory,
    controller_slug,
    paper_optimum_jw,
    resolve_controller,
)
from steer_env.io import atomic_savefig, atomic_write_json, atomic_write_text
from steer_env.params import FREEPLAY_GRID_RAD, FRICTION_GRID_NM, SPEED_RANGE_KMH
from steer_env.tracks import DEFAULT_SPEED_KMH

CACHE_VERSION = 1
SUCCESS_THRESHOLD = 0.95
TRACKS = ("iso3888-2", "iso3888-1", "overtaking")
ENV_IDS = {"iso3888-2": "steer_env:steer_env/ISO3888-2-v0",
           "iso3888-1": "steer_env:steer_env/ISO3888-1-v0",
           "overtaking": "steer_env:steer_env/Overtaking-v0"}
# the model's ranges (SteeringParams, the env's reset options)
FREEPLAY_LIMITS_RAD = (0.0, 0.5)
FRICTION_LIMITS_NM = (0.0, 500.0)
STATIC_RATIO_LIMITS = (1.0, 10.0)
MAX_AXIS_POINTS = 1001
METRICS = ("success_rate", "jw", "regret")


# --- grid specification ---------------------------------------------------------------------------
def parse_axis(option: str, tokens: Sequence[str | float], lo: float, hi: float) -> tuple[float,
                                                                                          ...]:
    """Values of one grid axis from command-line tokens: numbers, or ``start:stop:num`` ranges
    (``num`` points from start to stop inclusive, like ``numpy.linspace``), in any mix.

    Raises ValueError naming ``option`` when the axis is empty, a token is not a number or not
    finite, a range is reversed or has ``num < 1``, a value lies outside [lo, hi], or the
    values are not strictly increasing."""
    toks = list(tokens)
    if not toks:
        raise ValueError(f"{option}: no values given (allowed: numbers in [{lo}, {hi}] or "
                         "start:stop:num ranges)")
    vals: list[float] = []
    for tok in toks:
        text = str(tok).strip()
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError(f"{option}: range {text!r} must be start:stop:num")
            start, stop = (_number(option, p) for p in parts[:2])
            try:
                num = int(parts[2])
            except ValueError:
                raise ValueError(f"{option}: range {text!r}: num must be an integer >= 1") \
                    from None
            if num < 1 or num > MAX_AXIS_POINTS:
                raise ValueError(f"{option}: range {text!r}: num = {num} is out of range: "
                                 f"allowed [1, {MAX_AXIS_POINTS}]")
            if stop < start:
                raise ValueError(f"{option}: range {text!r} is reversed (stop < start)")
            if num == 1 and stop != start:
                raise ValueError(f"{option}: range {text!r} has one point but start != stop")
            vals += [float(v) for v in np.linspace(start, stop, num)]
        else:
            vals.append(_number(option, text))
    for v in vals:
        if v < lo or v > hi:
            raise ValueError(f"{option} = {v:g} is out of range: allowed [{lo}, {hi}]")
    if any(b <= a for a, b in itertools.pairwise(vals)):
        raise ValueError(f"{option} = {[float(f'{v:.6g}') for v in vals]}: values must be "
                         "strictly increasing (no repeats, not reversed)")
    if len(vals) > MAX_AXIS_POINTS:
        raise ValueError(f"{option}: {len(vals)} values; allowed at most {MAX_AXIS_POINTS}")
    return tuple(round(v, 12) for v in vals)


def _number(option: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ValueError(f"{option}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{option}: {text!r} is not a finite number")
    return v


@dataclass(frozen=True)
class GridSpec:
    """A benchmark grid on one track.

    Attributes:
        track: ``"iso3888-2"``, ``"iso3888-1"`` or ``"overtaking"``.
        freeplay_rad: freeplay values e0 [steering-wheel rad], strictly increasing, in [0, 0.5].
        friction_nm: kinetic king-pin friction values M_T0K [Nm], strictly increasing, >= 0,
            with ``max(static_ratio) * max(friction_nm) <= 500``.
        speed_kmh: speeds [km/h] (None: the track's default speed).
        static_ratio: static / kinetic friction ratios (>= 1; 1 = the paper's grid).
        seeds: episode seeds (non-negative, distinct); a deterministic controller runs the
            first only.
    """

    track: str = "overtaking"
    freeplay_rad: tuple[float, ...] = FREEPLAY_GRID_RAD
    friction_nm: tuple[float, ...] = FRICTION_GRID_NM
    speed_kmh: tuple[float, ...] | None = None
    static_ratio: tuple[float, ...] = (1.0,)
    seeds: tuple[int, ...] = (0,)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        key = str(self.track).lower().replace("_", "-")
        if key not in TRACKS:
            raise ValueError(f"--track = {self.track!r} is unknown: allowed {list(TRACKS)}")
        set_(self, "track", key)
        ratio = parse_axis("--static-ratio", list(self.static_ratio), *STATIC_RATIO_LIMITS)
        set_(self, "static_ratio", ratio)
        set_(self, "freeplay_rad", parse_axis("--freeplay-rad", list(self.freeplay_rad),
                                              *FREEPLAY_LIMITS_RAD))
        set_(self, "friction_nm", parse_axis("--friction-nm", list(self.friction_nm),
                                             FRICTION_LIMITS_NM[0],
                                             FRICTION_LIMITS_NM[1] / max(ratio)))
        speeds = (DEFAULT_SPEED_KMH[key],) if self.speed_kmh is None else self.speed_kmh
        set_(self, "speed_kmh", parse_axis("--speed-kmh", list(speeds), *SPEED_RANGE_KMH))
        seeds = tuple(self.seeds)
        if not seeds:
            raise ValueError("--seeds: no seeds given (allowed: distinct integers >= 0)")
        for s in seeds:
            if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
                raise ValueError(f"--seeds: {s!r} is not allowed: use integers >= 0")
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"--seeds = {list(seeds)}: seeds must be distinct")
        set_(self, "seeds", tuple(int(s) for s in seeds))

    @property
    def cells(self) -> list[tuple[float, float, float, float]]:
        """(speed_kmh, static_ratio, freeplay_rad, friction_nm) of every cell."""
        return list(itertools.product(self.speed_kmh, self.static_ratio, self.freeplay_rad,
                                      self.friction_nm))

    def as_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


# --- episodes -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Episode:
    """One episode's outcome: Jw (inf when infeasible) and its three terms, the failure cause,
    progress 0..1, duration [s], return."""

    seed: int
    success: bool
    jw: float
    steering: float
    precision: float
    comfort: float
    failure: str | None
    progress: float
    t_s: float
    ret: float
    steps: int


def run_episode(env: Any, controller: Controller, seed: int, options: Mapping[str, Any]
                ) -> Episode:
    """One episode of ``controller`` in ``env`` with the reset ``options`` (the cell)."""
    obs, info = env.reset(seed=seed, options=dict(options))
    controller.reset(env, info)
    ret = 0.0
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(controller.act(obs))
        ret += float(reward)
        steps += 1
        if terminated or truncated:
            break
    success = bool(info["is_success"])
    return Episode(seed=seed, success=success,
                   jw=float(info["jw"]),  # the env's Jw: inf unless the episode succeeded
                   steering=float(info["jw_steering"]), precision=float(info["jw_precision"]),
                   comfort=float(info["jw_comfort"]), failure=info["failure"],
                   progress=float(info["progress"]), t_s=float(info["t_s"]), ret=ret,
                   steps=steps)


def summarise_cell(episodes: Sequence[Episode]) -> dict[str, Any]:
    """Success rate, mean / worst Jw and the mean terms over the feasible episodes, failures."""
    n = len(episodes)
    ok = [e for e in episodes if e.success]
    jws = [e.jw for e in episodes]
    out: dict[str, Any] = {
        "n_episodes": n,
        "success_rate": len(ok) / n,
        "jw": float(np.mean(jws)) if ok and len(ok) == n else math.inf,
        "jw_feasible_mean": float(np.mean([e.jw for e in ok])) if ok else math.inf,
        "jw_worst": float(max(jws)),
        "failures": dict(Counter(e.failure or "none" for e in episodes if not e.success)),
        "mean_progress": float(np.mean([e.progress for e in episodes])),
    }
    for term in ("steering", "precision", "comfort"):
        out[f"jw_{term}"] = float(np.mean([getattr(e, term) for e in ok])) if ok else None
    return out


# --- per-cell cache -------------------------------------------------------------------------------
def cell_key(controller: str, spec: GridSpec, cell: tuple[float, float, float, float]
             ) -> dict[str, Any]:
    speed, ratio, fp, fr = cell
    return {"version": CACHE_VERSION, "controller": controller, "track": spec.track,
            "speed_kmh": speed, "static_ratio": ratio, "freeplay_rad": fp, "friction_nm": fr,
            "seeds": list(spec.seeds)}


def cell_path(out_dir: Path, controller: str, spec: GridSpec,
              cell: tuple[float, float, float, float]) -> Path:
    speed, ratio, fp, fr = cell
    return (Path(out_dir) / "cells" / controller_slug(controller)
            / f"{spec.track}_{speed:g}kmh_ratio{ratio:.6g}_fp{fp:.6g}_fr{fr:.6g}.json")


def load_cell(path: Path, key: Mapping[str, Any]) -> dict[str, Any] | None:
    """A cached unit if it exists, parses and has this key; else None."""
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    return data if data.get("key") == dict(key) else None


def _json_safe(v: Any) -> Any:
    """inf / nan -> None, recursively."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_safe(x) for x in v]
    return v


def _from_json(v: Any) -> float:
    return math.inf if v is None else float(v)


# --- the runner -----------------------------------------------------------------------------------
@dataclass
class GridResult:
    """What ``run_grid`` did: the rows (one per controller and cell, Python floats, inf for
    infeasible), how many units were computed now and how many came from the cache, and the
    wall time [s]."""

    spec: GridSpec
    controllers: list[str]
    rows: list[dict[str, Any]]
    computed: int
    cached: int
    wall_s: float
    controller_meta: dict[str, Any] = field(default_factory=dict)
    prepare_s: float = 0.0


def _make_env(env_id: str, kwargs: Mapping[str, Any]) -> Any:
    import warnings

    import gymnasium as gym

    import steer_env  # noqa: F401  (registers the ids)

    with warnings.catch_warnings():
        # the -v0 ids are the benchmark's on purpose (the paper's criterion as the reward);
        # gymnasium warns that a -v1 exists
        warnings.filterwarnings("ignore", message=".*is out of date.*")
        return gym.make(env_id, **dict(kwargs))


def _controller_meta(ctrl: Controller) -> dict[str, Any]:
    meta = getattr(ctrl, "meta", None)
    if callable(meta):
        meta = meta()
    return dict(meta) if isinstance(meta, Mapping) else {}


def run_cell(ctrl: Controller, spec: GridSpec, cell: tuple[float, float, float, float],
             envs: dict[tuple[str, str], Any]) -> dict[str, Any]:
    """All episodes of one controller on one cell (envs cached in ``envs``)."""
    speed, ratio, fp, fr = cell
    env_id = getattr(ctrl, "env_id", None) or ENV_IDS[spec.track]
    kwargs = dict(ctrl.env_kwargs)
    ekey = (env_id, json.dumps(kwargs, sort_keys=True, default=str))
    if ekey not in envs:
        env = _make_env(env_id, kwargs)
        track = getattr(env.unwrapped.config, "track", spec.track)
        if track != spec.track:
            raise ValueError(f"controller {ctrl.name!r} uses env {env_id!r} on track {track!r}; "
                             f"the grid's track is {spec.track!r}")
        envs[ekey] = env
    env = envs[ekey]
    options = {"freeplay_rad": fp, "friction_nm": fr,
               "friction_static_nm": min(fr * ratio, FRICTION_LIMITS_NM[1]), "speed_kmh": speed}
    seeds = spec.seeds[:1] if getattr(ctrl, "deterministic", False) else spec.seeds
    t0 = time.perf_counter()
    eps = [run_episode(env, ctrl, s, options) for s in seeds]
    return {**summarise_cell(eps), "episodes": [asdict(e) for e in eps],
            "wall_s": time.perf_counter() - t0}


def _row(name: str, spec: GridSpec, cell: tuple[float, float, float, float],
         data: Mapping[str, Any], paper_dir: Path | None) -> dict[str, Any]:
    speed, ratio, fp, fr = cell
    res = data["result"]
    jw = _from_json(res["jw"])
    opt = paper_optimum_jw(spec.track, speed, fp, fr, ratio, paper_dir)
    regret = None if opt is None else (jw - opt if math.isfinite(jw) else math.inf)
    return {
        "controller": name, "track": spec.track, "speed_kmh": speed, "static_ratio": ratio,
        "freeplay_rad": fp, "friction_nm": fr,
        "friction_static_nm": min(fr * ratio, FRICTION_LIMITS_NM[1]),
        "n_episodes": res["n_episodes"], "success_rate": res["success_rate"], "jw": jw,
        "jw_feasible_mean": _from_json(res["jw_feasible_mean"]),
        "jw_worst": _from_json(res["jw_worst"]),
        "jw_steering": res["jw_steering"], "jw_precision": res["jw_precision"],
        "jw_comfort": res["jw_comfort"], "failures": dict(res["failures"]),
        "mean_progress": res["mean_progress"], "jw_optimum_cell": opt, "regret": regret,
        "wall_s": res["wall_s"],
    }


BACKENDS: dict[str, Callable[..., None]] = {}


def _run_local(todo: Sequence[tuple[str, ControllerFactory, tuple[float, float, float, float]]],
               spec: GridSpec, out_dir: Path, contexts: Callable[[tuple[float, ...]],
                                                                 CellContext],
               done: Callable[[str, tuple[float, float, float, float], dict[str, Any],
                               dict[str, Any]], None], **options: Any) -> None:
    """The local backend: every unit in this process, one after another (no options), with
    torch and numba on one thread (``_OneThread``)."""
    if options:
        raise ValueError(f"the local backend takes no options; got {sorted(options)}")
    envs: dict[tuple[str, str], Any] = {}
    threads = _OneThread()
    try:
        for name, factory, cell in todo:
            ctrl = factory(contexts(cell))
            threads.limit()
            result = run_cell(ctrl, spec, cell, envs)
            done(name, cell, result, _controller_meta(ctrl))
    finally:
        threads.restore()
        for env in envs.values():
            env.close()


class _OneThread:
    """Torch's and numba's thread counts set to 1 while a sweep runs, restored after.

    Episodes run one at a time with a batch of one, so the thread pools only compete with the
    episode: after a torch call its idle OpenMP threads keep spinning (measured on 2 cores: an
    Overtaking sweep of 45 open-loop units after one policy episode took 2.1 s with torch's
    default threads, 1.5 s with one; 45 policy units 3.7 s against 2.2 s). Ray's workers run
    with one thread already (``OMP_NUM_THREADS=1`` for one-CPU tasks). The numbers do not
    depend on it (the kernel's rows are bitwise identical on any thread count).
    ``limit()`` is cheap and called before every unit, since torch is imported lazily by the
    first policy controller."""

    def __init__(self) -> None:
        self.saved: dict[str, int] = {}

    def limit(self) -> None:
        import sys

        torch = sys.modules.get("torch")
        if torch is not None and "torch" not in self.saved:
            self.saved["torch"] = torch.get_num_threads()
            torch.set_num_threads(1)
        numba = sys.modules.get("numba")
        if numba is not None and "numba" not in self.saved:
            self.saved["numba"] = numba.get_num_threads()
            numba.set_num_threads(1)

    def restore(self) -> None:
        import sys

        if "torch" in self.saved:
            sys.modules["torch"].set_num_threads(self.saved["torch"])
        if "numba" in self.saved:
            sys.modules["numba"].set_num_threads(self.saved["numba"])
        self.saved.clear()


def _run_ray(todo: Sequence[tuple[str, ControllerFactory, tuple[float, float, float, float]]],
             spec: GridSpec, out_dir: Path, contexts: Callable[[tuple[float, ...]], CellContext],
             done: Callable[[str, tuple[float, float, float, float], dict[str, Any],
                             dict[str, Any]], None], **options: Any) -> None:
    """The ray backend: every unit a Ray task (``baselines.grid_ray``; Ray imported only
    here). ``options``: ``address`` (None: ``ray.init()``'s own resolution), ``max_in_flight``."""
    from baselines.grid_ray import run_ray

    run_ray(todo, spec, out_dir, contexts, done, **options)


BACKENDS["local"] = _run_local
BACKENDS["ray"] = _run_ray


def run_grid(
    spec: GridSpec,
    controllers: Sequence[str],
    out_dir: str | Path,
    backend: str = "local",
    progress: bool = True,
    force: bool = False,
    paper_dir: Path | None = None,
    on_unit_done: Callable[[str, tuple[float, float, float, float]], None] | None = None,
    signals_dir: str | Path | None = None,
    backend_options: Mapping[str, Any] | None = None,
) -> GridResult:
    """Run (or resume) the sweep and return its rows; see the module docstring.

    ``controllers``: registry names (``baselines.controllers.CONTROLLERS``, aliases) or SB3 run
    directories. ``force``: recompute every unit. ``on_unit_done(name, cell)``: called after each
    unit is written (tests use it to interrupt a sweep). ``signals_dir``: where optimised
    signals (robust, per-cell) are cached (default ``out_dir/signals``; share it between
    sweeps of the same track to optimise once). ``backend``: ``"local"`` (this process) or
    ``"ray"`` (Ray tasks, ``baselines.grid_ray``; the same numbers); ``backend_options``:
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

    def context(cell: tuple[float, ...]) -> CellContext:
        speed, ratio, fp, fr = cell
        return CellContext(spec.track, speed, fp, fr, ratio, signals_dir, paper_dir)

    todo = []
    rows_data: dict[tuple[str, tuple[float, float, float, float]], dict[str, Any]] = {}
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

    def done(name: str, cell: tuple[float, float, float, float], result: dict[str, Any],
             cmeta: dict[str, Any]) -> None:
        data = {"key": cell_key(name, spec, cell), "result": _json_safe(result),
                "controller_meta": _json_safe(cmeta)}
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


# --- the frontier ---------------------------------------------------------------------------------
def frontier(result: GridResult, threshold: float = SUCCESS_THRESHOLD) -> list[dict[str, Any]]:
    """Per controller, speed, ratio and friction: the smallest freeplay [rad] of the grid at
    which the success rate first drops below ``threshold`` (None: not within the grid), and the
    largest freeplay up to which every cell succeeds that often."""
    out = []
    spec = result.spec
    by = {(r["controller"], r["speed_kmh"], r["static_ratio"], r["freeplay_rad"],
           r["friction_nm"]): r for r in result.rows}
    for name in result.controllers:
        for speed, ratio, fr in itertools.product(spec.speed_kmh, spec.static_ratio,
                                                  spec.friction_nm):
            first = None
            last_ok = None
            for fp in spec.freeplay_rad:
                if by[(name, speed, ratio, fp, fr)]["success_rate"] < threshold:
                    first = fp
                    break
                last_ok = fp
            out.append({"controller": name, "speed_kmh": speed, "static_ratio": ratio,
                        "friction_nm": fr, "first_failing_freeplay_rad": first,
                        "max_robust_freeplay_rad": last_ok})
    return out


# --- outputs --------------------------------------------------------------------------------------
def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if math.isinf(v):
            return "∞"
        if abs(v) < 0.5 * 10.0 ** -digits:
            v = 0.0  # no "-0.000"
        return f"{v:.{digits}f}"
    return str(v)


def _slices(spec: GridSpec) -> list[tuple[float, float]]:
    return list(itertools.product(spec.speed_kmh, spec.static_ratio))


def markdown(result: GridResult, title: str | None = None, command: str | None = None) -> str:
    """Tables per controller (rows freeplay, columns friction): success rate and Jw; the
    regret where the per-cell optimum exists; failures; the frontier."""
    spec = result.spec
    by = {(r["controller"], r["speed_kmh"], r["static_ratio"], r["freeplay_rad"],
           r["friction_nm"]): r for r in result.rows}
    lines = [f"# {title or f'Controller robustness on {spec.track}'}", ""]
    if command:
        lines += [f"Written by `{command}` (provenance in `grid.json`).", ""]
    lines += [f"Track `{spec.track}`; freeplay {list(spec.freeplay_rad)} rad x friction "
              f"{list(spec.friction_nm)} Nm; speeds {list(spec.speed_kmh)} km/h; static / "
              f"kinetic friction {list(spec.static_ratio)}; seeds {list(spec.seeds)} "
              "(deterministic controllers run the first only). Jw = ∞: infeasible. Regret: Jw "
              "minus the per-cell optimised open-loop Jw (Fig. 12's diagonal), where "
              "`results/paper` has the cell.", ""]
    header = "| freeplay [rad] \\ friction [Nm] | " + " | ".join(f"{f:g}" for f in
                                                                 spec.friction_nm) + " |"
    sep = "|---:|" + "---:|" * len(spec.friction_nm)
    for speed, ratio in _slices(spec):
        if len(_slices(spec)) > 1:
            lines += [f"## {speed:g} km/h, static/kinetic {ratio:g}", ""]
        lines += ["### Summary", "", "| controller | cells | success (mean) | cells with 100 % "
                  "| mean Jw (feasible cells) | worst Jw |", "|---|---:|---:|---:|---:|---:|"]
        for name in result.controllers:
            rs = [by[(name, speed, ratio, fp, fr)] for fp in spec.freeplay_rad
                  for fr in spec.friction_nm]
            fin = [r["jw"] for r in rs if math.isfinite(r["jw"])]
            lines.append(f"| {name} | {len(rs)} | {np.mean([r['success_rate'] for r in rs]):.0%} "
                         f"| {sum(r['success_rate'] >= 1.0 for r in rs)} | "
                         f"{_fmt(float(np.mean(fin)) if fin else math.inf)} | "
                         f"{_fmt(max(r['jw'] for r in rs))} |")
        lines.append("")
        for name in result.controllers:
            for metric, label in (("success_rate", "success rate"), ("jw", "Jw"),
                                  ("regret", "regret")):
                vals = [by[(name, speed, ratio, fp, fr)][metric] for fp in spec.freeplay_rad
                        for fr in spec.friction_nm]
                if metric == "regret" and all(v is None for v in vals):
                    continue
                lines += [f"### {name}: {label}", "", header, sep]
                for fp in spec.freeplay_rad:
                    cells = []
                    for fr in spec.friction_nm:
                        v = by[(name, speed, ratio, fp, fr)][metric]
                        cells.append(f"{v:.0%}" if metric == "success_rate" else _fmt(v))
                    lines.append(f"| {fp:g} | " + " | ".join(cells) + " |")
                lines.append("")
            fails = Counter()
            for fp in spec.freeplay_rad:
                for fr in spec.friction_nm:
                    fails.update(by[(name, speed, ratio, fp, fr)]["failures"])
            if fails:
                lines += [f"Failures of {name}: " + ", ".join(f"{k} {v}" for k, v in
                                                              sorted(fails.items())), ""]
    fr_rows = frontier(result)
    if len(spec.freeplay_rad) > 1:
        lines += [f"## Frontier: the freeplay at which success first drops below "
                  f"{SUCCESS_THRESHOLD:.0%}", "",
                  "`> max` = not within the grid (every freeplay up to the grid's largest "
                  "succeeds).", ""]
        for speed, ratio in _slices(spec):
            lines += [f"{speed:g} km/h, static/kinetic {ratio:g}:", "",
                      "| friction [Nm] | " + " | ".join(result.controllers) + " |",
                      "|---:|" + "---:|" * len(result.controllers)]
            for fr in spec.friction_nm:
                cells = []
                for name in result.controllers:
                    f = next(r for r in fr_rows if r["controller"] == name and
                             r["speed_kmh"] == speed and r["static_ratio"] == ratio and
                             r["friction_nm"] == fr)
                    v = f["first_failing_freeplay_rad"]
                    cells.append(f"> {spec.freeplay_rad[-1]:g}" if v is None else f"{v:g}")
                lines.append(f"| {fr:g} | " + " | ".join(cells) + " |")
            lines.append("")
    return "\n".join(lines) + "\n"


CSV_FIELDS = ("controller", "track", "speed_kmh", "static_ratio", "freeplay_rad", "friction_nm",
              "friction_static_nm", "n_episodes", "success_rate", "jw", "jw_feasible_mean",
              "jw_worst", "jw_steering", "jw_precision", "jw_comfort", "jw_optimum_cell",
              "regret", "failures", "mean_progress", "wall_s")


def csv_text(result: GridResult) -> str:
    """The rows as CSV (long form); inf as ``inf``, missing as empty, failures as
    ``cause:count;...``."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_FIELDS)
    for r in result.rows:
        vals = []
        for k in CSV_FIELDS:
            v = r[k]
            if k == "failures":
                v = ";".join(f"{a}:{b}" for a, b in sorted(v.items()))
            elif v is None:
                v = ""
            elif isinstance(v, float):
                v = "inf" if math.isinf(v) else repr(v)
            vals.append(v)
        w.writerow(vals)
    return buf.getvalue()


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _matrix(result: GridResult, name: str, metric: str, speed: float, ratio: float
            ) -> np.ndarray:
    spec = result.spec
    by = {(r["controller"], r["speed_kmh"], r["static_ratio"], r["freeplay_rad"],
           r["friction_nm"]): r for r in result.rows}
    m = np.full((len(spec.freeplay_rad), len(spec.friction_nm)), np.nan)
    for i, fp in enumerate(spec.freeplay_rad):
        for j, fr in enumerate(spec.friction_nm):
            v = by[(name, speed, ratio, fp, fr)][metric]
            m[i, j] = np.nan if v is None else float(v)
    return m


def _heat(ax: Any, result: GridResult, m: np.ndarray, metric: str, annotate: bool,
          vmax: float | None = None) -> Any:
    """One heatmap; infinite Jw / regret shown hatched grey."""
    spec = result.spec
    if metric == "success_rate":
        shown = m * 100.0
        img = ax.imshow(shown, origin="lower", aspect="auto", cmap="RdYlGn", vmin=0, vmax=100)
    else:
        fin = np.where(np.isfinite(m), m, np.nan)
        shown = np.log10(np.maximum(fin, 1e-3)) if metric == "jw" else fin
        img = ax.imshow(shown, origin="lower", aspect="auto", cmap="viridis_r",
                        vmax=None if vmax is None else (math.log10(vmax) if metric == "jw"
                                                        else vmax))
        inf = np.isinf(m)
        if inf.any():
            ax.imshow(np.where(inf, 1.0, np.nan), origin="lower", aspect="auto", cmap="Greys",
                      vmin=0, vmax=2.5)
    nx, ny = len(spec.friction_nm), len(spec.freeplay_rad)
    step_x = max(1, math.ceil(nx / 6))
    step_y = max(1, math.ceil(ny / 7))
    ax.set_xticks(range(0, nx, step_x), [f"{v:g}" for v in spec.friction_nm[::step_x]])
    ax.set_yticks(range(0, ny, step_y), [f"{v:g}" for v in spec.freeplay_rad[::step_y]])
    ax.set_xlabel("friction M_T0 [Nm]")
    ax.set_ylabel("freeplay e0 [rad]")
    if annotate and nx * ny <= 36:
        for i in range(ny):
            for j in range(nx):
                v = m[i, j]
                if metric == "success_rate":
                    s = f"{v:.0%}"
                elif np.isnan(v):
                    s = "-"
                elif np.isinf(v):
                    s = "∞"
                else:
                    s = f"{v:.3g}"
                colour = "black"
                if np.isfinite(shown[i, j]):
                    r, g, b, _ = img.cmap(img.norm(shown[i, j]))
                    colour = "white" if 0.299 * r + 0.587 * g + 0.114 * b < 0.45 else "black"
                ax.text(j, i, s, ha="center", va="center", fontsize=8, color=colour)
    return img


def write_outputs(result: GridResult, out_dir: str | Path, command: str | None = None,
                  plots: bool = True) -> dict[str, Path]:
    """grid.json, grid.csv, grid.md and (``plots``) the heatmaps, the overview and the
    frontier figure, all written atomically. Returns the paths by kind."""
    from steer_env.provenance import provenance

    out = Path(out_dir)
    spec = result.spec
    paths: dict[str, Path] = {}
    fr_rows = frontier(result)
    data = {
        "provenance": provenance(command, spec.seeds[0]),
        "spec": spec.as_dict(),
        "controllers": result.controllers,
        "controller_meta": _json_safe(result.controller_meta),
        "success_threshold": SUCCESS_THRESHOLD,
        "rows": _json_safe(result.rows),
        "frontier": fr_rows,
        "units_computed": result.computed,
        "units_cached": result.cached,
        "wall_s": result.wall_s,
        "prepare_s": result.prepare_s,
        "units_wall_s": float(sum(r["wall_s"] for r in result.rows)),
        "notes": "jw / jw_worst / regret: null = infinite (an infeasible episode); "
                 "jw_optimum_cell: null where results/paper has no per-cell optimum; wall_s / "
                 "prepare_s: this invocation (cached units cost nothing), units_wall_s: the "
                 "episodes of every unit when it was computed.",
    }
    paths["json"] = atomic_write_json(out / "grid.json", data)
    paths["csv"] = atomic_write_text(out / "grid.csv", csv_text(result))
    paths["md"] = atomic_write_text(out / "grid.md", markdown(result, command=command))
    if not plots:
        return paths
    plt = _plt()
    for speed, ratio in _slices(spec):
        suffix = "" if len(_slices(spec)) == 1 else f"_{speed:g}kmh_ratio{ratio:g}"
        for name in result.controllers:
            for metric in METRICS:
                m = _matrix(result, name, metric, speed, ratio)
                if np.all(np.isnan(m)):
                    continue
                fig, ax = plt.subplots(figsize=(5.0, 4.0))
                img = _heat(ax, result, m, metric, annotate=True)
                label = {"success_rate": "success [%]", "jw": "log10 Jw",
                         "regret": "regret (Jw - per-cell optimum)"}[metric]
                fig.colorbar(img, ax=ax, label=label)
                ax.set_title(f"{name}: {metric} ({spec.track}, {speed:g} km/h)", fontsize=9)
                fig.tight_layout()
                p = atomic_savefig(fig, out / "heatmaps" /
                                   f"{controller_slug(name)}_{metric}{suffix}.png", dpi=110)
                plt.close(fig)
                paths[f"heatmap {name} {metric}{suffix}"] = p
        paths[f"overview{suffix}"] = _overview(result, out / f"grid_overview{suffix}.png",
                                               speed, ratio)
    if len(spec.freeplay_rad) > 1:
        paths["frontier"] = _frontier_plot(result, fr_rows, out / "frontier.png")
    return paths


def _overview(result: GridResult, path: Path, speed: float, ratio: float) -> Path:
    """Controllers side by side: success rate (top) and Jw (bottom), one shared Jw scale."""
    plt = _plt()
    spec = result.spec
    n = len(result.controllers)
    fig, axes = plt.subplots(2, n, figsize=(2.9 * n + 1.2, 5.6), squeeze=False)
    jws = [r["jw"] for r in result.rows if r["speed_kmh"] == speed and
           r["static_ratio"] == ratio and math.isfinite(r["jw"])]
    vmax = max(jws) if jws else None
    img_s = img_j = None
    for k, name in enumerate(result.controllers):
        ms = _matrix(result, name, "success_rate", speed, ratio)
        mj = _matrix(result, name, "jw", speed, ratio)
        img_s = _heat(axes[0, k], result, ms, "success_rate", annotate=True)
        img_j = _heat(axes[1, k], result, mj, "jw", annotate=True, vmax=vmax)
        mean_ok = float(np.mean(ms))
        axes[0, k].set_title(f"{name}\nsuccess {mean_ok:.0%} of cells", fontsize=9)
        if k:
            for ax in axes[:, k]:
                ax.set_ylabel("")
    fig.suptitle(f"{spec.track} at {speed:g} km/h: success rate (top) and Jw (bottom, log "
                 "scale; grey = infeasible)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 0.93, 0.95))
    if img_s is not None:
        fig.colorbar(img_s, ax=axes[0, :].tolist(), label="success [%]", fraction=0.02)
        fig.colorbar(img_j, ax=axes[1, :].tolist(), label="log10 Jw", fraction=0.02)
    p = atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return p


def _frontier_plot(result: GridResult, fr_rows: list[dict[str, Any]], path: Path) -> Path:
    """Per controller, the freeplay at which success first drops below the threshold, against
    friction; a controller robust over a whole column is drawn at the grid's top edge with an
    upward marker."""
    plt = _plt()
    spec = result.spec
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    top = spec.freeplay_rad[-1]
    markers = itertools.cycle("osD^vP*X")
    pairs = list(itertools.product(_slices(spec), result.controllers))
    for k, ((speed, ratio), name) in enumerate(pairs):
        dy = 0.012 * top * (k - 0.5 * (len(pairs) - 1))  # lines apart where they coincide
        rows = [r for r in fr_rows if r["controller"] == name and r["speed_kmh"] == speed
                and r["static_ratio"] == ratio]
        x = [r["friction_nm"] for r in rows]
        y = [dy + (top if r["first_failing_freeplay_rad"] is None
                   else r["first_failing_freeplay_rad"]) for r in rows]
        label = name if len(_slices(spec)) == 1 else f"{name} ({speed:g} km/h, ratio {ratio:g})"
        line, = ax.step(x, y, where="mid", marker=next(markers), ms=4, label=label, alpha=0.85)
        beyond = [(a, b) for a, b, r in zip(x, y, rows, strict=True)
                  if r["first_failing_freeplay_rad"] is None]
        if beyond:
            ax.plot(*zip(*beyond, strict=True), ls="none", marker="^", ms=9, mfc="none",
                    color=line.get_color())
    ax.axhline(top, color="0.6", lw=0.8, ls=":")
    ax.set_xlabel("king-pin friction M_T0 [Nm]")
    ax.set_ylabel("freeplay where success first < 95 % [rad]")
    ax.set_title(f"Robustness frontier on {spec.track} (open triangle: no drop within the "
                 f"grid, up to {top:g} rad;\nlines offset by up to "
                 f"{0.6 * (len(pairs) - 1):.1f} % of {top:g} rad to keep them apart)",
                 fontsize=9)
    ax.set_ylim(-0.06 * top, top * 1.12)
    ax.legend(fontsize=8)
    fig.tight_layout()
    p = atomic_savefig(fig, path, dpi=120)
    plt.close(fig)
    return p


__all__ = [
    "BACKENDS",
    "ENV_IDS",
    "SUCCESS_THRESHOLD",
    "GridResult",
    "GridSpec",
    "csv_text",
    "frontier",
    "markdown",
    "parse_axis",
    "run_grid",
    "write_outputs",
]
