"""The paper reproduction's figures: the optimal signals (Fig. 11 style), paths, Fig. 10.

Each is saved atomically with the command that made it in a footer.

Kept apart from the tables (``experiments.paper.report``, which calls these) so that matplotlib is
imported only when a figure is drawn.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from experiments.paper.cells import MANOEUVRES, fmt_jw, signal_params
from experiments.paper.points import Fig10Point
from experiments.paper.protocol import Fig12Result
from steer_env.io import atomic_savefig


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _finish(fig: Any, path: Path, command: str, commit: str) -> Path:
    """Footer (command and commit), layout, atomic save, close."""
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    fig.text(0.01, 0.002, f"made by: {command}  (commit {commit})", fontsize=6,
             color="0.4", ha="left", va="bottom")
    out = atomic_savefig(fig, path, dpi=110, metadata={"Description": f"made by: {command}",
                                                       "Software": "steer-env"})
    _plt().close(fig)
    return out


def plot_fig11(res: Fig12Result, path: Path, command: str, commit: str) -> Path:
    """Fig. 11 style: the nine optimal signals psi(t) (and p*phi on the own model) in a 3x3."""
    plt = _plt()
    fig, axes = plt.subplots(3, 3, figsize=(12, 8.5), sharex=True, sharey=True)
    for s, (cell, run) in enumerate(zip(res.cells, res.runs, strict=True)):
        ax = axes[s // 3][s % 3]
        p = run.spec.steering.gear_ratio
        ax.plot(run.t, run.psi, lw=1.4, label="psi (steering wheel)")
        ax.plot(run.t, p * run.phi, lw=1.0, ls="--", label="p*phi (wheels, own model)")
        ax.axhline(0.0, color="0.6", lw=0.5)
        ax.set_title(f"No {cell.no}: fp {cell.freeplay_rad:.2f} rad, fr {cell.friction_nm:.2f} "
                     f"Nm\nJw = {fmt_jw(res.table.jw[s, s])}", fontsize=8)
        ax.grid(alpha=0.3)
        if s // 3 == 2:
            ax.set_xlabel("t [s]")
        if s % 3 == 0:
            ax.set_ylabel("[rad]")
    axes[0][0].legend(fontsize=7, loc="best")
    fig.suptitle(f"Optimal steering signals, {res.manoeuvre} ({MANOEUVRES[res.manoeuvre]}, "
                 f"{res.speed_kmh:g} km/h)", fontsize=11)
    return _finish(fig, path, command, commit)


def plot_paths(res: Fig12Result, path: Path, command: str, commit: str) -> Path:
    """The nine optimal paths, each on its own model, over the track, plus a_y(t)."""
    from steer_env.render.figures import draw_track

    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(11, 8), gridspec_kw={"height_ratios": [1.4, 1]})
    track = res.runs[0].spec.track
    assert track is not None
    draw_track(axes[0], track)
    for cell, run in zip(res.cells, res.runs, strict=True):
        lab = f"No {cell.no} (Jw {fmt_jw(run.jw)})"
        axes[0].plot(run.x, run.y, lw=1.0, label=lab)
        axes[1].plot(run.t, run.a_y, lw=1.0, label=lab)
    lim = res.runs[0].spec.criterion.a_y_limit_mps2
    for sgn in (1, -1):
        axes[1].axhline(sgn * lim, color="r", lw=0.8, ls=":")
    axes[0].set(xlabel="X [m]", ylabel="Y [m]")
    axes[1].set(xlabel="t [s]", ylabel="a_y [m/s^2]")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3, loc="best")
    fig.suptitle(f"Optimal paths on their own models, {res.manoeuvre} "
                 f"({res.speed_kmh:g} km/h)", fontsize=11)
    return _finish(fig, path, command, commit)


def plot_fig10(points: Sequence[Fig10Point], path: Path, command: str, commit: str) -> Path:
    """Fig. 10: the optimal first-pulse amplitude A1 [rad] and frequency f1 [Hz] against the
    corridor length L (one line per speed) and the speed V (one line per L)."""
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    for col, group, along, marker, label in (
        (0, "speed_kmh", "corridor_m", "o-", "V {:g} km/h"),
        (1, "corridor_m", "speed_kmh", "s-", "L {:g} m"),
    ):
        for g in sorted({getattr(p, group) for p in points}):
            pts = [p for p in points if getattr(p, group) == g and p.feasible]
            if not pts:
                continue
            xs = [getattr(p, along) for p in pts]
            for row, name in ((0, "a1_rad"), (1, "f1_hz")):
                axes[row][col].plot(xs, [signal_params(p.params)[name] for p in pts], marker,
                                    label=label.format(g))
    axes[0][0].set(ylabel="A1 [rad]", title="amplitude vs corridor length")
    axes[1][0].set(ylabel="f1 [Hz]", xlabel="corridor L [m]", title="frequency vs corridor length")
    axes[0][1].set(ylabel="A1 [rad]", title="amplitude vs speed")
    axes[1][1].set(ylabel="f1 [Hz]", xlabel="speed V [km/h]", title="frequency vs speed")
    for row in axes:
        for ax in row:
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
    fig.suptitle("Fig. 10: optimal first-pulse amplitude and frequency, overtaking, nominal "
                 "model (infeasible points left out)", fontsize=10)
    return _finish(fig, path, command, commit)


__all__ = ["plot_fig10", "plot_fig11", "plot_paths"]
