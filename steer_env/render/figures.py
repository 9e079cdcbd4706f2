"""Matplotlib figures of runs: the track with its cones and the car's path, and the signals."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from steer_env.io import atomic_savefig
from steer_env.simulate import SimResult
from steer_env.tracks import Track


def _figure(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float] | None = None,
            **kwargs: Any) -> Any:
    """(figure, axes) like ``pyplot.subplots``, on a figure of its own: no pyplot import
    (a quarter of a second) and nothing to close."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def draw_track(ax: Any, track: Track) -> None:
    """Gates as cone rows (filled markers at 1 m spacing), road edges as lines."""
    for s in track.segments:
        xs = np.array([s.x_start_m, s.x_end_m])
        if s.is_gate:
            n = max(2, round(s.x_end_m - s.x_start_m) + 1)
            xc = np.linspace(s.x_start_m, s.x_end_m, n)
            for yv in (s.y_right_m, s.y_left_m):
                ax.plot(xc, np.full_like(xc, yv), ls="none", marker="^", ms=3, color="tab:orange")
        else:
            for yv in (s.y_right_m, s.y_left_m):
                ax.plot(xs, [yv, yv], color="0.4", lw=1.0)


def jw_title(r: SimResult) -> str:
    t = r.terms
    jw = "inf" if not np.isfinite(r.jw) else f"{r.jw:.3f}"
    fail = "" if r.failure is None else f"  [{r.failure}]"
    return (f"Jw = {jw} = steering {t['steering']:.3f} + precision {t['precision']:.3f} + "
            f"comfort {t['comfort']:.3f}{fail}")


def plot_runs(
    runs: Sequence[SimResult],
    path: str | os.PathLike[str],
    labels: Sequence[str] | None = None,
    title: str | None = None,
) -> Path:
    """Path on the track, psi(t) and p*phi(t), a_y(t); written atomically to ``path``."""
    labels = list(labels) if labels is not None else [f"run {i}" for i in range(len(runs))]
    fig, axes = _figure(4, 1, figsize=(10, 11), gridspec_kw={"height_ratios": [1.6, 1, 1, 1]})
    first = runs[0]
    if first.spec.track is not None:
        draw_track(axes[0], first.spec.track)
    for r, lab in zip(runs, labels, strict=True):
        p = r.spec.steering.gear_ratio
        line = axes[0].plot(r.x, r.y, lw=1.5, label=lab)[0]
        col = line.get_color()
        axes[1].plot(r.t, r.psi, color=col, label=f"{lab}: psi")
        axes[1].plot(r.t, p * r.phi, color=col, ls="--", label=f"{lab}: p*phi")
        axes[2].plot(r.t, r.phi, color=col, label=lab)
        axes[3].plot(r.t, r.a_y, color=col, label=lab)
    lim = first.spec.criterion.a_y_limit_mps2
    axes[3].axhline(lim, color="r", lw=0.8, ls=":")
    axes[3].axhline(-lim, color="r", lw=0.8, ls=":")
    axes[0].set(xlabel="X [m]", ylabel="Y [m]")
    axes[0].set_aspect("auto")
    axes[1].set(ylabel="steering wheel [rad]")
    axes[2].set(ylabel="phi [rad]")
    axes[3].set(xlabel="t [s]", ylabel="a_y [m/s^2]")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[1].legend(loc="best", fontsize=7, ncol=2)
    head = title or ""
    fig.suptitle((head + "\n" if head else "") + jw_title(first), fontsize=10)
    # fixed margins (the figure's size and labels are fixed): tight_layout would lay out every
    # tick label first, a third of this plot's time
    fig.subplots_adjust(left=0.08, right=0.985, bottom=0.05, top=0.935, hspace=0.32)
    return atomic_savefig(fig, path, dpi=110)
