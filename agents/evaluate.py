"""Evaluate a trained agent on the paper's freeplay x friction grid.

Each grid cell runs ``episodes`` episodes (seeds ``seed + k``) with the deterministic policy on
the model's env id, with freeplay and friction fixed to the cell's values. With those fixed the
env is deterministic (unless the training run randomised the speed), so one episode per cell is
the default. Reported per cell:
success rate, mean return, mean Jw over the successful episodes (the env's exact criterion,
= -return up to the float32 rewards), and the failure causes. Results are written as
Markdown, CSV and JSON, atomically.
"""

from __future__ import annotations

import csv
import io
import json
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.config import algo_class
from agents.train import META, MODEL, NORM
from steer_env.io import atomic_write_json, atomic_write_text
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


def run_episodes(model: Any, env_id: str, env_kwargs: dict[str, Any], episodes: int, seed: int,
                 norm_path: Path | None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str | None]]:
    """One episode per sub-env, all in one SB3 VecEnv; returns (returns, success, Jw, failures)
    with Jw the env's exact running criterion at the episode's end (inf if infeasible)."""
    from stable_baselines3.common.vec_env import VecNormalize

    from steer_env.envs.sb3 import make_sb3_vec_env

    raw = make_sb3_vec_env(env_id, n_envs=episodes, seed=seed, **env_kwargs)
    venv: Any = raw
    if norm_path is not None and norm_path.is_file():
        venv = VecNormalize.load(str(norm_path), raw)
        venv.training = False
        venv.norm_reward = False
    obs = venv.reset()
    returns = np.zeros(episodes)
    finished = np.zeros(episodes, dtype=bool)
    success = np.zeros(episodes, dtype=bool)
    jw = np.full(episodes, np.inf)
    failures: list[str | None] = [None] * episodes
    while not finished.all():
        action, _ = model.predict(obs, deterministic=True)
        obs, rew, done, infos = venv.step(action)
        live = ~finished
        returns[live] += np.asarray(rew)[live]
        for i in np.flatnonzero(live & np.asarray(done)):
            finished[i] = True
            success[i] = bool(infos[i].get("is_success", False))
            failures[i] = infos[i].get("failure")
            if success[i]:
                jw[i] = float(infos[i]["jw_so_far"])
    venv.close()
    return returns, success, jw, failures


def evaluate(
    run_dir: str | Path,
    *,
    episodes: int = 1,
    seed: int = 10_000,
    freeplay_grid: tuple[float, ...] = FREEPLAY_GRID_RAD,
    friction_grid: tuple[float, ...] = FRICTION_GRID_NM,
    out_dir: str | Path | None = None,
) -> list[CellResult]:
    """Evaluate the run in ``run_dir`` on the grid; writes ``eval.{md,csv,json}`` to
    ``out_dir`` (default: the run directory)."""
    run = Path(run_dir)
    if not (run / META).is_file() or not (run / MODEL).is_file():
        raise ValueError(f"run_dir {str(run)!r} holds no trained model (train.json, model.zip)")
    if not 1 <= episodes <= 4096:
        raise ValueError(f"episodes = {episodes} is out of range: allowed [1, 4096]")
    meta = json.loads((run / META).read_text())
    model = algo_class(meta["algo"]).load(str(run / MODEL), device="cpu")
    base = {k: v for k, v in meta["env_kwargs"].items()
            if k not in ("freeplay_rad", "friction_nm", "freeplay_range_rad",
                         "friction_range_nm")}
    cells = []
    for fp in freeplay_grid:
        for fr in friction_grid:
            kw = {**base, "freeplay_rad": fp, "friction_nm": fr}
            ret, ok, jw, fails = run_episodes(model, meta["env_id"], kw, episodes, seed,
                                              run / NORM)
            cells.append(CellResult(
                freeplay_rad=fp, friction_nm=fr, episodes=episodes,
                success_rate=float(ok.mean()), mean_return=float(ret.mean()),
                mean_jw_success=float(jw[ok].mean()) if ok.any() else float("inf"),
                failures=dict(Counter(f for f in fails if f is not None)),
            ))
    out = Path(out_dir) if out_dir is not None else run
    write_tables(cells, meta, out, seed, episodes)
    return cells


def write_tables(cells: list[CellResult], meta: dict[str, Any], out: Path, seed: int,
                 episodes: int) -> None:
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
    atomic_write_json(out / "eval.json", {"cells": rows, "provenance": prov, "model": meta,
                                          "note": "mean_jw_success null = no success"})
