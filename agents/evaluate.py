"""Evaluate a trained agent on a freeplay x friction grid and on random draws.

Each grid cell runs ``episodes`` episodes (seeds ``seed + k``) with the deterministic policy on
the run's env id, freeplay and friction fixed to the cell's values. With those fixed the env is
deterministic (fixed start, unless the run randomised the speed or the start offset), so one
episode per cell is the default. ``draws`` episodes more sample freeplay and friction from the
training ranges. Reported per cell: success rate, mean return, mean Jw over the successful
episodes (the env's exact criterion, ``info["jw"]``), and the failure causes; the worst cell's
trajectory is plotted. Results are written as Markdown, CSV and JSON, atomically.
"""

from __future__ import annotations

import csv
import io
import json
import warnings
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.policy_io import (
    RANDOMISED_KEYS,
    load_run_policy,
    read_meta,
    with_run_normalisation,
)
from steer_env.io import atomic_savefig, atomic_write_json, atomic_write_text
from steer_env.params import FREEPLAY_GRID_RAD, FRICTION_GRID_NM
from steer_env.provenance import provenance


@dataclass(frozen=True)
class CellResult:
    freeplay_rad: float
    friction_nm: float
    episodes: int
    success_rate: float
    mean_return: float
    mean_jw_success: float
    failures: dict[str, int]


def rollout(model: Any, venv: Any, max_steps: int = 100_000) -> dict[str, Any]:
    """One episode per sub-env of ``venv`` with the deterministic policy (recurrent policies
    keep their state); returns arrays ``returns``, ``success``, ``jw`` (exact, inf unless
    successful), ``d_min`` and the list ``failures``."""
    n = venv.num_envs
    obs = venv.reset()
    returns = np.zeros(n)
    finished = np.zeros(n, dtype=bool)
    success = np.zeros(n, dtype=bool)
    jw = np.full(n, np.inf)
    d_min = np.full(n, np.inf)
    failures: list[str | None] = [None] * n
    state = None
    starts = np.ones(n, dtype=bool)
    for _ in range(max_steps):
        action, state = model.predict(obs, state=state, episode_start=starts,
                                      deterministic=True)
        obs, rew, done, infos = venv.step(action)
        starts = np.asarray(done)
        live = ~finished
        returns[live] += np.asarray(rew)[live]
        for i in np.flatnonzero(live):
            d_min[i] = min(d_min[i], float(infos[i]["d_m"]))
        for i in np.flatnonzero(live & starts):
            finished[i] = True
            success[i] = bool(infos[i].get("is_success", False))
            failures[i] = infos[i].get("failure")
            jw[i] = float(infos[i]["jw"])
        if finished.all():
            break
    return {"returns": returns, "success": success, "jw": jw, "d_min": d_min,
            "failures": failures}


def _venv(meta: dict[str, Any], run: Path, kwargs: dict[str, Any], n: int, seed: int) -> Any:
    from steer_env.envs.sb3 import make_sb3_vec_env

    raw = make_sb3_vec_env(meta["env_id"], n_envs=n, seed=seed, **kwargs)
    return with_run_normalisation(run, meta, raw)


def evaluate(
    run_dir: str | Path,
    *,
    episodes: int = 1,
    seed: int = 10_000,
    freeplay_grid: tuple[float, ...] = FREEPLAY_GRID_RAD,
    friction_grid: tuple[float, ...] = FRICTION_GRID_NM,
    draws: int = 0,
    out_dir: str | Path | None = None,
    plot: bool = True,
) -> list[CellResult]:
    """Evaluate the run in ``run_dir`` on the grid (and ``draws`` random draws from its
    training ranges); writes ``eval.{md,csv,json}`` (and ``eval_worst.png``) to ``out_dir``
    (default: the run directory)."""
    run = Path(run_dir)
    meta = read_meta(run)
    if not 1 <= episodes <= 4096:
        raise ValueError(f"episodes = {episodes} is out of range: allowed [1, 4096]")
    if not 0 <= draws <= 100_000:
        raise ValueError(f"draws = {draws} is out of range: allowed [0, 100000]")
    if not freeplay_grid or not friction_grid:
        raise ValueError("the freeplay and friction grids must not be empty")
    if not meta.get("complete", False):
        warnings.warn(f"{run}: the run is incomplete ({meta.get('timesteps_done', 0)} of "
                      f"{meta.get('timesteps_total')} steps); evaluating its last checkpoint",
                      stacklevel=2)
    base = {k: v for k, v in meta["env_kwargs"].items() if k not in RANDOMISED_KEYS}
    model = None
    cells = []
    worst: tuple[tuple[float, float], dict[str, Any]] | None = None
    for fp in freeplay_grid:
        for fr in friction_grid:
            kw = {**base, "freeplay_rad": fp, "friction_nm": fr}
            venv = _venv(meta, run, kw, episodes, seed)
            if model is None:
                model = load_run_policy(run, venv)
            res = rollout(model, venv)
            venv.close()
            ok = res["success"]
            cell = CellResult(
                freeplay_rad=fp, friction_nm=fr, episodes=episodes,
                success_rate=float(ok.mean()), mean_return=float(res["returns"].mean()),
                mean_jw_success=float(res["jw"][ok].mean()) if ok.any() else float("inf"),
                failures=dict(Counter(f for f in res["failures"] if f is not None)),
            )
            cells.append(cell)
            key = (cell.success_rate, -cell.mean_jw_success)
            if worst is None or key < worst[0]:
                worst = (key, kw)
    draw_summary = None
    if draws:
        venv = _venv(meta, run, dict(meta["env_kwargs"]), draws, seed + 1_000_000)
        res = rollout(model, venv)
        venv.close()
        ok = res["success"]
        draw_summary = {"draws": draws, "success_rate": float(ok.mean()),
                        "mean_jw_success": float(res["jw"][ok].mean()) if ok.any() else None,
                        "failures": dict(Counter(f for f in res["failures"] if f)),
                        "seed": seed + 1_000_000}
    out = Path(out_dir) if out_dir is not None else run
    write_tables(cells, meta, out, seed, episodes, draw_summary)
    if plot and worst is not None:
        plot_episode(run, meta, worst[1], out / "eval_worst.png", seed)
    return cells


def plot_episode(run: Path, meta: dict[str, Any], kwargs: dict[str, Any], path: Path,
                 seed: int) -> None:
    """The path of one deterministic episode (the worst cell) over the track."""
    from steer_env.plotting import _figure, draw_track

    venv = _venv(meta, run, kwargs, 1, seed)
    model = load_run_policy(run, venv)
    core = venv.unwrapped.batch
    obs = venv.reset()
    xs, ys = [core.kb.x_m[0]], [core.kb.y_m[0]]
    state, start = None, np.ones(1, dtype=bool)
    info: dict[str, Any] = {}
    for _ in range(100_000):
        action, state = model.predict(obs, state=state, episode_start=start, deterministic=True)
        obs, _, done, infos = venv.step(action)
        start = np.asarray(done)
        info = infos[0]
        if done[0]:
            break
        xs.append(core.kb.x_m[0])
        ys.append(core.kb.y_m[0])
    venv.close()
    fig, ax = _figure(figsize=(10, 3.2))
    draw_track(ax, core.track)
    ax.plot(xs, ys, color="tab:blue", lw=1.5)
    outcome = "success" if info.get("is_success") else f"failure: {info.get('failure')}"
    jw = info.get("jw", float("inf"))
    ax.set_title(f"{meta['algo']} on {meta['env_id']}, freeplay {kwargs['freeplay_rad']:g} rad, "
                 f"friction {kwargs['friction_nm']:g} Nm: {outcome}, Jw {jw:.4g}")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)


def write_tables(cells: list[CellResult], meta: dict[str, Any], out: Path, seed: int,
                 episodes: int, draws: dict[str, Any] | None = None) -> None:
    prov = provenance(seed=seed)
    head = (f"Evaluation of {meta['algo']} on {meta['env_id']} (trained with "
            f"{json.dumps(meta['env_kwargs'])}), {episodes} episodes per cell from seed {seed}, "
            "deterministic policy. Made by: " + prov["command"])
    lines = [f"<!-- {head} -->", "",
             "| freeplay [rad] | friction [Nm] | success | mean return | mean Jw (successes) "
             "| failures |", "|---:|---:|---:|---:|---:|---|"]
    for c in cells:
        jw = "∞" if not np.isfinite(c.mean_jw_success) else f"{c.mean_jw_success:.3f}"
        fails = ", ".join(f"{k} {v}" for k, v in sorted(c.failures.items())) or "-"
        lines.append(f"| {c.freeplay_rad:g} | {c.friction_nm:g} | {c.success_rate:.0%} | "
                     f"{c.mean_return:.3f} | {jw} | {fails} |")
    if draws:
        jw = draws["mean_jw_success"]
        lines += ["", f"Random draws from the training ranges: {draws['draws']} episodes, "
                  f"success {draws['success_rate']:.1%}, mean Jw of the successes "
                  f"{'∞' if jw is None else f'{jw:.3f}'}."]
    atomic_write_text(out / "eval.md", "\n".join(lines) + "\n")
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["freeplay_rad", "friction_nm", "episodes", "success_rate", "mean_return",
                "mean_jw_success"])
    for c in cells:
        w.writerow([c.freeplay_rad, c.friction_nm, c.episodes, c.success_rate, c.mean_return,
                    "inf" if not np.isfinite(c.mean_jw_success) else c.mean_jw_success])
    atomic_write_text(out / "eval.csv", buf.getvalue())
    rows = [{**asdict(c), "mean_jw_success": c.mean_jw_success
             if np.isfinite(c.mean_jw_success) else None} for c in cells]
    atomic_write_json(out / "eval.json", {"cells": rows, "draws": draws, "provenance": prov,
                                          "model": meta,
                                          "note": "mean_jw_success null = no success"})
