"""A sweep's figures: heatmaps per controller and metric, the overview, the frontier.

Heatmaps over freeplay x friction, the controllers side by side (``grid_overview.png``) and
the robustness frontier; each saved atomically. Kept apart from the tables so that matplotlib
is imported only to draw.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np

from experiments.controllers import controller_slug
from experiments.grid.result import GridResult
from steer_env.io import atomic_savefig
from steer_env.provenance import png_metadata

METRICS = ("success_rate", "jw", "regret")


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _matrix(result: GridResult, name: str, metric: str, speed: float, ratio: float
            ) -> np.ndarray:
    """One controller's metric over the freeplay x friction table of a slice (NaN: none)."""
    spec = result.spec
    m = np.full((len(spec.freeplay_rad), len(spec.friction_nm)), np.nan)
    for i, fp in enumerate(spec.freeplay_rad):
        for j, fr in enumerate(spec.friction_nm):
            v = result.row(name, speed, ratio, fp, fr)[metric]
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


def write_figures(result: GridResult, out: Path, fr_rows: list[dict[str, Any]],
                  command: str | None = None) -> dict[str, Path]:
    """The heatmaps (``out/heatmaps``), the overview per slice and (for more than one freeplay)
    the frontier figure, each naming ``command`` (default: this process's) and the commit in
    its text chunks. Returns the paths by kind."""
    plt = _plt()
    meta = png_metadata(command)
    spec = result.spec
    paths: dict[str, Path] = {}
    for speed, ratio in result.slices:
        suffix = "" if len(result.slices) == 1 else f"_{speed:g}kmh_ratio{ratio:g}"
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
                                   f"{controller_slug(name)}_{metric}{suffix}.png", dpi=110,
                                   metadata=meta)
                plt.close(fig)
                paths[f"heatmap {name} {metric}{suffix}"] = p
        paths[f"overview{suffix}"] = _overview(result, out / f"grid_overview{suffix}.png",
                                               speed, ratio, meta)
    if len(spec.freeplay_rad) > 1:
        paths["frontier"] = _frontier_plot(result, fr_rows, out / "frontier.png", meta)
    return paths


# controllers per row of the overview (wider figures shrink their text on a page)
OVERVIEW_COLUMNS = 4


def _overview(result: GridResult, path: Path, speed: float, ratio: float,
              meta: dict[str, str]) -> Path:
    """Controllers in rows of ``OVERVIEW_COLUMNS``, each a pair of panels: success rate (upper)
    and Jw (lower), one shared Jw scale."""
    plt = _plt()
    spec = result.spec
    n = len(result.controllers)
    cols = min(n, OVERVIEW_COLUMNS)
    bands = math.ceil(n / cols)
    fig, axes = plt.subplots(2 * bands, cols, figsize=(3.6 * cols + 1.6, 6.4 * bands),
                             squeeze=False)
    jws = [r["jw"] for r in result.rows if r["speed_kmh"] == speed and
           r["static_ratio"] == ratio and math.isfinite(r["jw"])]
    vmax = max(jws) if jws else None
    img_s = img_j = None
    for k, name in enumerate(result.controllers):
        band, col = divmod(k, cols)
        top, bottom = axes[2 * band, col], axes[2 * band + 1, col]
        ms = _matrix(result, name, "success_rate", speed, ratio)
        mj = _matrix(result, name, "jw", speed, ratio)
        img_s = _heat(top, result, ms, "success_rate", annotate=True)
        img_j = _heat(bottom, result, mj, "jw", annotate=True, vmax=vmax)
        mean_ok = float(np.mean(ms))
        top.set_title(f"{name}\nsuccess {mean_ok:.0%} of cells", fontsize=11)
        if col:
            for ax in (top, bottom):
                ax.set_ylabel("")
    for k in range(n, bands * cols):  # the empty panels of the last row
        band, col = divmod(k, cols)
        axes[2 * band, col].set_axis_off()
        axes[2 * band + 1, col].set_axis_off()
    fig.suptitle(f"{spec.track} at {speed:g} km/h: success rate (upper) and Jw (lower, log "
                 "scale; grey = infeasible)", fontsize=13)
    fig.tight_layout(rect=(0, 0, 0.92, 0.96))
    if img_s is not None:
        fig.colorbar(img_s, ax=axes[0::2, :].ravel().tolist(), label="success [%]",
                     fraction=0.02)
        fig.colorbar(img_j, ax=axes[1::2, :].ravel().tolist(), label="log10 Jw",
                     fraction=0.02)
    p = atomic_savefig(fig, path, dpi=110, metadata=meta)
    plt.close(fig)
    return p


def _frontier_plot(result: GridResult, fr_rows: list[dict[str, Any]], path: Path,
                   meta: dict[str, str]) -> Path:
    """Per controller, the freeplay at which success first drops below the threshold, against
    friction; a controller robust over a whole column is drawn at the grid's top edge with an
    upward marker."""
    plt = _plt()
    spec = result.spec
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    top = spec.freeplay_rad[-1]
    markers = itertools.cycle("osD^vP*X")
    pairs = list(itertools.product(result.slices, result.controllers))
    for k, ((speed, ratio), name) in enumerate(pairs):
        dy = 0.012 * top * k  # lines apart where they coincide (upwards: never below 0 rad)
        rows = [r for r in fr_rows if r["controller"] == name and r["speed_kmh"] == speed
                and r["static_ratio"] == ratio]
        x = [r["friction_nm"] for r in rows]
        y = [dy + (top if r["first_failing_freeplay_rad"] is None
                   else r["first_failing_freeplay_rad"]) for r in rows]
        label = name if len(result.slices) == 1 else f"{name} ({speed:g} km/h, ratio {ratio:g})"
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
                 f"grid, up to {top:g} rad;\nlines offset upwards by up to "
                 f"{1.2 * (len(pairs) - 1):.1f} % of {top:g} rad to keep them apart)",
                 fontsize=9)
    ax.set_ylim(-0.06 * top, top * 1.12)
    ax.legend(fontsize=8)
    fig.tight_layout()
    p = atomic_savefig(fig, path, dpi=120, metadata=meta)
    plt.close(fig)
    return p


__all__ = ["METRICS", "write_figures"]
