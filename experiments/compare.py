"""Several controllers' paths over one track on one picture (``steer-env render --compare``).

Each controller (``experiments.controllers``: a named one such as ``optimum`` or ``driver``, or a
``steer-env train`` run directory) drives one episode on the same cell (freeplay, friction,
the track's default speed) exactly as ``steer-env grid`` plays it (its env id and keywords,
``reset(options=...)``); its CG path is recorded after every control step and drawn with
matplotlib over the track's bounds, with the episode's Jw or failure in the legend and, where
an episode ended on a boundary violation, the body at that moment and its deepest contact
(``steer_env.render.frames.deepest_contact``).
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.controller import CellContext, Controller
from baselines.rollout import grid_env_id, make_env, run_episode
from experiments.controllers import resolve_controller
from steer_env.io import atomic_savefig
from steer_env.provenance import git_commit
from steer_env.tracks import DEFAULT_SPEED_KMH

# matplotlib's cycle without the cones' orange (C1) and the contact's red (C3)
PATH_COLORS = ("C0", "C2", "C4", "C5", "C6", "C9", "C7", "C8")


@dataclass(frozen=True)
class PathRun:
    """One controller's episode: the CG path ``x_m``, ``y_m`` and heading ``yaw_rad`` at the
    start and after every control step (track frame, m and rad), the episode's Jw (inf unless
    it succeeded), failure name and control rate [Hz]."""

    name: str
    x_m: NDArray[np.float64]
    y_m: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]
    jw: float
    failure: str | None
    control_hz: float


def run_path(ctrl: Controller, track: str, freeplay_rad: float, friction_nm: float,
             seed: int = 0) -> PathRun:
    """One episode of ``ctrl`` on ``track`` at its default speed with this freeplay [rad] and
    kinetic friction [Nm] (static = kinetic), its path recorded."""
    env = make_env(getattr(ctrl, "env_id", None) or grid_env_id(track), ctrl.env_kwargs)
    states: list[tuple[float, float, float]] = []

    def record(env: Any) -> None:
        st = env.unwrapped.core.kb.frame_state(0)
        states.append((st["x_m"], st["y_m"], st["yaw_rad"]))

    try:
        if env.unwrapped.config.track != track:
            raise ValueError(f"controller {ctrl.name!r} drives track "
                             f"{env.unwrapped.config.track!r}, not {track!r}")
        ep = run_episode(env, ctrl, seed, {"freeplay_rad": freeplay_rad,
                                           "friction_nm": friction_nm,
                                           "speed_kmh": DEFAULT_SPEED_KMH[track]},
                         on_step=record)
        x, y, yaw = (np.array(v) for v in zip(*states, strict=True))
        return PathRun(ctrl.name, x, y, yaw, ep.jw, ep.failure,
                       float(env.unwrapped.config.control_hz))
    finally:
        env.close()


def compare_runs(specs: Sequence[str], track: str, freeplay_rad: float, friction_nm: float,
                 signals_dir: Path | None = None, seed: int = 0) -> list[PathRun]:
    """``run_path`` for every controller spec (a name of ``experiments.controllers`` or a run
    directory), built for this cell as the grid builds it (``signals_dir``: the cache of
    optimised signals, e.g. ``results/grid/<track>/signals``)."""
    ctx = CellContext(track, DEFAULT_SPEED_KMH[track], freeplay_rad, friction_nm,
                      cache_dir=signals_dir)
    runs = []
    for spec in specs:
        _, factory = resolve_controller(spec)
        runs.append(run_path(factory(ctx), track, freeplay_rad, friction_nm, seed))
    return runs


def plot_compare(runs: Sequence[PathRun], track: Any, vehicle: Any, title: str,
                 out: str | Path, command: str) -> Path:
    """The paths over the track's bounds (gates: cone lines, road edges: grey), lateral scale
    exaggerated, as a PNG at ``out``; ``command`` and the git commit are printed under it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from steer_env.render.frames import deepest_contact

    fig, ax = plt.subplots(figsize=(13, 4.4), layout="constrained")
    for seg in track.segments:
        xs = [seg.x_start_m, seg.x_end_m]
        for y in (seg.y_right_m, seg.y_left_m):
            if seg.is_gate:
                ax.plot(xs, [y, y], color="tab:orange", lw=1.5, zorder=2)
                ax.plot(xs, [y, y], "o", color="tab:orange", ms=4, zorder=2)
            else:
                ax.plot(xs, [y, y], color="0.45", lw=1.0, ls="--", zorder=1)
    for k, r in enumerate(runs):
        color = PATH_COLORS[k % len(PATH_COLORS)]
        outcome = f"Jw {r.jw:.3g}" if math.isfinite(r.jw) else f"failed: {r.failure}"
        ax.plot(r.x_m, r.y_m, color=color, lw=1.6, marker=".", ms=3, zorder=3,
                label=f"{r.name} ({outcome}; {r.control_hz:g} Hz steps)")
        if r.failure is None:
            continue
        c, s = math.cos(r.yaw_rad[-1]), math.sin(r.yaw_rad[-1])
        hl, hw = 0.5 * vehicle.length_m, 0.5 * vehicle.width_m
        body = [(r.x_m[-1] + c * dx - s * dy, r.y_m[-1] + s * dx + c * dy)
                for dx, dy in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))]
        ax.fill(*zip(*body, strict=True), facecolor="none", edgecolor=color, lw=1.5, zorder=4)
        contact = deepest_contact(track, body) if r.failure == "boundary" else None
        if contact is not None:
            ax.plot(*zip(*contact.edge, strict=True), color="red", lw=3, zorder=4)
            ax.plot(*contact.point, "o", ms=12, mfc="none", mec="red", mew=2, zorder=5)
    ax.set_xlabel("X along the track [m]")
    ax.set_ylabel("Y, left [m] (scale exaggerated)")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    # a figure-level label, so the constrained layout keeps room for it under the axes
    fig.supxlabel(textwrap.fill(f"Made by {command} (commit {git_commit()})", 190),
                  x=0.005, ha="left", fontsize=7, color="0.4")
    path = Path(out)
    atomic_savefig(fig, path, dpi=120)
    plt.close(fig)
    return path
