"""The one cell evaluator: a controller's episodes on one cell (``steer_env.quantities.Cell``)
and their summary, for the grid sweeps, ``steer-env evaluate`` and every other page that scores
a controller on fixed parameters.

The episodes run in the controller's env (by default the track's paper-exact id,
``steer_env/<Track>-Paper-v0``, whose reward is the paper's criterion) with the cell's
freeplay, friction, static friction and speed fixed through ``reset(options=...)``, one
episode per seed.
"""

from __future__ import annotations

import json
import math
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from baselines.controller import Controller
from steer_env.envs.registry import env_id
from steer_env.quantities import Cell

# the grid's env version: v0, the paper-exact ids steer_env/<Track>-Paper-v0 (the paper's
# criterion as the reward)
GRID_VERSION = "v0"


def grid_env_id(track: str) -> str:
    """The env id a controller without an ``env_id`` of its own runs on (with the ``steer_env:``
    prefix, which imports the package wherever the id is made)."""
    return "steer_env:" + env_id(track, GRID_VERSION)


@dataclass(frozen=True)
class Episode:
    """One episode's outcome: the paper's feasibility (``success``), Jw (inf when infeasible)
    and its three terms, the clearance ``d_min_m`` [m] (the smallest distance of the body to a
    gate's edges or cones, the d of kappa_max = 1/d) and ``a_y_max_mps2`` [m/s^2], the failure
    cause, progress 0..1, duration [s], return and steps."""

    seed: int
    success: bool
    jw: float
    steering: float
    precision: float
    comfort: float
    d_min_m: float
    a_y_max_mps2: float
    failure: str | None
    progress: float
    t_s: float
    ret: float
    steps: int


def run_episode(env: Any, controller: Controller, seed: int, options: Mapping[str, Any],
                on_step: Callable[[Any], None] | None = None) -> Episode:
    """One episode of ``controller`` in ``env`` with the reset ``options`` (the cell);
    ``on_step(env)``, if given, is called after the reset and after every step."""
    from steer_env.envs.config import failure_name

    obs, info = env.reset(seed=seed, options=dict(options))
    controller.reset(env, info)
    if on_step is not None:
        on_step(env)
    ret = 0.0
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(controller.act(obs))
        ret += float(reward)
        steps += 1
        if on_step is not None:
            on_step(env)
        if terminated or truncated:
            break
    success = bool(info["is_success"])
    return Episode(seed=seed, success=success,
                   jw=float(info["jw"]),  # the env's Jw: inf unless the episode succeeded
                   steering=float(info["jw_steering"]), precision=float(info["jw_precision"]),
                   comfort=float(info["jw_comfort"]), d_min_m=float(info["d_min_m"]),
                   a_y_max_mps2=float(info["a_y_max_mps2"]),
                   failure=failure_name(info["failure_code"]),
                   progress=float(info["progress"]), t_s=float(info["t_s"]), ret=ret,
                   steps=steps)


def summarise_cell(episodes: Sequence[Episode]) -> dict[str, Any]:
    """Success rate, mean / worst Jw, and the mean terms, clearance and a_ymax over the feasible
    episodes (None without one), failures, mean progress and mean return."""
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
        "mean_return": float(np.mean([e.ret for e in episodes])),
    }
    for term in ("steering", "precision", "comfort"):
        out[f"jw_{term}"] = float(np.mean([getattr(e, term) for e in ok])) if ok else None
    for key in ("d_min_m", "a_y_max_mps2"):
        out[key] = float(np.mean([getattr(e, key) for e in ok])) if ok else None
    return out



def make_env(env_id: str, kwargs: Mapping[str, Any]) -> Any:
    import warnings

    import gymnasium as gym

    import steer_env  # noqa: F401  (registers the ids)

    with warnings.catch_warnings():
        # a shipped agent plays on the id it was trained on (a -v1 one: the first learning
        # benchmark, kept as history); gymnasium warns that a -v2 exists
        warnings.filterwarnings("ignore", message=".*is out of date.*")
        # the env ends its episodes at its own limit (twice the manoeuvre time at the cell's
        # speed and rate); the spec's TimeLimit is the id's default configuration's
        return gym.make(env_id, max_episode_steps=-1, **dict(kwargs))


def controller_meta(ctrl: Controller) -> dict[str, Any]:
    meta = getattr(ctrl, "meta", None)
    if callable(meta):
        meta = meta()
    return dict(meta) if isinstance(meta, Mapping) else {}


def _deterministic(ctrl: Controller, env: Any) -> bool:
    """Whether every episode of ``ctrl`` on a fixed cell is the same: the controller says so and
    the env draws nothing once the cell's parameters are fixed (no start offset)."""
    return bool(getattr(ctrl, "deterministic", False)) and \
        getattr(env.unwrapped.config, "start_offset_range_m", 0.0) == 0.0


def run_cell(ctrl: Controller, track: str, cell: Cell, seeds: Sequence[int],
             envs: dict[tuple[str, str], Any]) -> dict[str, Any]:
    """All episodes of one controller on one cell of ``track`` (envs cached in ``envs``): the
    summary (``summarise_cell``), the episodes and the wall time [s]. A deterministic
    controller in an env that draws nothing on a fixed cell runs the first seed only."""
    env_id = getattr(ctrl, "env_id", None) or grid_env_id(track)
    kwargs = dict(ctrl.env_kwargs)
    ekey = (env_id, json.dumps(kwargs, sort_keys=True, default=str))
    if ekey not in envs:
        env = make_env(env_id, kwargs)
        env_track = getattr(env.unwrapped.config, "track", track)
        if env_track != track:
            raise ValueError(f"controller {ctrl.name!r} uses env {env_id!r} on track "
                             f"{env_track!r}; the grid's track is {track!r}")
        envs[ekey] = env
    env = envs[ekey]
    options = Cell(*cell).options()
    run_seeds = list(seeds)[:1] if _deterministic(ctrl, env) else list(seeds)
    t0 = time.perf_counter()
    eps = [run_episode(env, ctrl, s, options) for s in run_seeds]
    return {**summarise_cell(eps), "episodes": [asdict(e) for e in eps],
            "wall_s": time.perf_counter() - t0}


__all__ = ["GRID_VERSION", "Episode", "controller_meta", "grid_env_id", "make_env", "run_cell",
           "run_episode", "summarise_cell"]
