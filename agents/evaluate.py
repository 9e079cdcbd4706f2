"""``steer-env evaluate``: a trained run on a freeplay x friction grid and on random draws,
through the one cell evaluator of the benchmark (``baselines.rollout``).

The run's deterministic policy (``agents.controller``: weights only, the run's env id,
keywords and observation normalisation) plays each grid cell as the grid sweep plays it: the
cell's freeplay, friction (static = kinetic) and the track's speed fixed through reset options,
one episode per seed (seeds ``seed + k``, k < ``episodes``; one episode when the env is
deterministic, as with fixed parameters and no start offset it is). ``draws`` episodes more
sample freeplay and friction from the run's training ranges (seeds ``seed + 1_000_000 + k``).
Reported per cell: the grid's summary (``summarise_cell``: success rate, mean Jw over the
feasible episodes ``jw_feasible_mean``, worst Jw, the terms, failures) and the mean return;
the worst cell's path is plotted. Written as Markdown, CSV and JSON, atomically.
"""

from __future__ import annotations

import csv
import io
import json
import math
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.controller import controller_factory
from agents.policy_io import read_meta
from baselines.controller import CellContext, PolicyController
from baselines.rollout import make_env, run_cell, run_episode, summarise_cell
from steer_env.envs.registry import ENV_IDS
from steer_env.io import atomic_savefig, atomic_write_json, atomic_write_text, output_dir
from steer_env.provenance import provenance, provenance_line
from steer_env.quantities import FREEPLAY, FRICTION, Cell
from steer_env.tracks import DEFAULT_SPEED_KMH

# the draws' seeds start this far above the cells'
DRAW_SEED_OFFSET = 1_000_000


@dataclass(frozen=True)
class CellResult:
    """One grid cell's outcome: freeplay [rad], kinetic friction [Nm], episodes run, success
    rate, mean return, mean Jw of the feasible episodes (inf: none) and failures by cause."""

    freeplay_rad: float
    friction_nm: float
    episodes: int
    success_rate: float
    mean_return: float
    jw_feasible_mean: float
    failures: dict[str, int]


def _summary(result: dict[str, Any]) -> dict[str, Any]:
    eps = result["episodes"]
    return {"episodes": len(eps), "success_rate": result["success_rate"],
            "mean_return": float(np.mean([e["ret"] for e in eps])),
            "jw_feasible_mean": result["jw_feasible_mean"], "failures": result["failures"]}


def evaluate(
    run_dir: str | Path,
    *,
    episodes: int = 1,
    seed: int = 10_000,
    freeplay_grid: tuple[float, ...] = FREEPLAY.paper_grid,  # type: ignore[assignment]
    friction_grid: tuple[float, ...] = FRICTION.paper_grid,  # type: ignore[assignment]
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
    for q, grid in ((FREEPLAY, freeplay_grid), (FRICTION, friction_grid)):
        twice = sorted({float(v) for v in grid if list(grid).count(v) > 1})
        if twice:  # a value given twice would run (and be reported) twice
            raise ValueError(f"{q.flag}: {twice} given twice")
    out = run if out_dir is None else output_dir("--out-dir", out_dir)
    if not meta.get("complete", False):
        warnings.warn(f"{run}: the run is incomplete ({meta.get('timesteps_done', 0)} of "
                      f"{meta.get('timesteps_total')} steps); evaluating its last checkpoint",
                      stacklevel=2)
    track = ENV_IDS[meta["env_id"]]
    speed = DEFAULT_SPEED_KMH[track]
    ctrl = controller_factory(run)(CellContext(track, speed))
    seeds = [seed + k for k in range(episodes)]
    envs: dict[tuple[str, str], Any] = {}
    cells: list[CellResult] = []
    worst: tuple[tuple[float, float], Cell] | None = None
    for fp in freeplay_grid:
        for fr in friction_grid:
            cell = Cell(speed, 1.0, float(fp), float(fr))
            res = _summary(run_cell(ctrl, track, cell, seeds, envs))
            c = CellResult(freeplay_rad=cell.freeplay_rad, friction_nm=cell.friction_nm, **res)
            cells.append(c)
            key = (c.success_rate, -c.jw_feasible_mean)
            if worst is None or key < worst[0]:
                worst = (key, cell)
    draw_summary = None
    if draws:
        trained = PolicyController(ctrl.policy, name=ctrl.name, env_kwargs=meta["env_kwargs"],
                                   on_reset=ctrl.on_reset, env_id=meta["env_id"])
        env = make_env(meta["env_id"], trained.env_kwargs)
        first = seed + DRAW_SEED_OFFSET
        eps = [run_episode(env, trained, first + k, {}) for k in range(draws)]
        env.close()
        s = summarise_cell(eps)
        draw_summary = {"draws": draws, "success_rate": s["success_rate"],
                        "jw_feasible_mean": _finite_or_none(s["jw_feasible_mean"]),
                        "failures": s["failures"], "seed": first}
    for env in envs.values():
        env.close()
    write_tables(cells, meta, out, seed, episodes, draw_summary)
    if plot and worst is not None:
        plot_episode(ctrl, meta, worst[1], out / "eval_worst.png", seed)
    return cells


def _finite_or_none(v: float) -> float | None:
    return v if math.isfinite(v) else None


def plot_episode(ctrl: PolicyController, meta: dict[str, Any], cell: Cell, path: Path,
                 seed: int) -> None:
    """The path of one deterministic episode (the worst cell) over the track."""
    from steer_env.render.figures import _figure, draw_track

    env = make_env(meta["env_id"], ctrl.env_kwargs)
    xs: list[float] = []
    ys: list[float] = []

    def record(env: Any) -> None:
        kb = env.unwrapped.core.kb
        if not kb.done[0]:
            xs.append(float(kb.x_m[0]))
            ys.append(float(kb.y_m[0]))

    ep = run_episode(env, ctrl, seed, cell.options(), on_step=record)
    track = env.unwrapped.track
    env.close()
    fig, ax = _figure(figsize=(10, 3.2))
    draw_track(ax, track)
    ax.plot(xs, ys, color="tab:blue", lw=1.5)
    outcome = "success" if ep.success else f"failure: {ep.failure}"
    ax.set_title(f"{meta['algo']} on {meta['env_id']}, freeplay {cell.freeplay_rad:g} rad, "
                 f"friction {cell.friction_nm:g} Nm: {outcome}, Jw {ep.jw:.4g}")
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
             "| freeplay [rad] | friction [Nm] | success | mean return | mean Jw (feasible) "
             "| failures |", "|---:|---:|---:|---:|---:|---|"]
    for c in cells:
        jw = "∞" if not math.isfinite(c.jw_feasible_mean) else f"{c.jw_feasible_mean:.3f}"
        fails = ", ".join(f"{k} {v}" for k, v in sorted(c.failures.items())) or "-"
        lines.append(f"| {c.freeplay_rad:g} | {c.friction_nm:g} | {c.success_rate:.0%} | "
                     f"{c.mean_return:.3f} | {jw} | {fails} |")
    if draws:
        jw = draws["jw_feasible_mean"]
        lines += ["", f"Random draws from the training ranges: {draws['draws']} episodes, "
                  f"success {draws['success_rate']:.1%}, mean Jw of the feasible ones "
                  f"{'∞' if jw is None else f'{jw:.3f}'}."]
    atomic_write_text(out / "eval.md", "\n".join(lines) + "\n")
    buf = io.StringIO()
    buf.write(provenance_line(prov["command"]) + "\n")
    w = csv.writer(buf)
    w.writerow(["freeplay_rad", "friction_nm", "episodes", "success_rate", "mean_return",
                "jw_feasible_mean"])
    for c in cells:
        w.writerow([c.freeplay_rad, c.friction_nm, c.episodes, c.success_rate, c.mean_return,
                    c.jw_feasible_mean if math.isfinite(c.jw_feasible_mean) else "inf"])
    atomic_write_text(out / "eval.csv", buf.getvalue())
    rows = [{**asdict(c), "jw_feasible_mean": _finite_or_none(c.jw_feasible_mean)}
            for c in cells]
    atomic_write_json(out / "eval.json", {"cells": rows, "draws": draws, "provenance": prov,
                                          "model": meta,
                                          "note": "jw_feasible_mean null = no feasible episode"})
