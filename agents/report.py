"""The report of the shipped agents (``results/agents/README.md`` and its figures): learning
curves, the 3x3 grid per agent, and the cell-by-cell comparison with the optimised open-loop
signals as ``steer-env grid`` measured them (``results/grid/<track>/grid.json``: the
``optimum-cell`` controller, Fig. 12's diagonal where ``results/paper`` has the cell, and
``optimum-nominal``, the nominal optimum played on every cell).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.train import read_curves
from steer_env.io import atomic_savefig, atomic_write_text
from steer_env.provenance import provenance
from steer_env.quantities import FREEPLAY, FRICTION

GRID = Path(__file__).resolve().parent.parent / "results" / "grid"
TRACK_OF = {"steer_env/Overtaking-v1": "overtaking", "steer_env/ISO3888-1-v1": "iso3888-1",
            "steer_env/ISO3888-2-v1": "iso3888-2"}
CELLS = [(fp, fr) for fp in FREEPLAY.paper_grid for fr in FRICTION.paper_grid]


def _jw(v: Any) -> float:
    if v is None:
        return math.inf
    if isinstance(v, str):
        return math.inf if v in ("∞", "inf") else float(v)
    return float(v)


def fmt(v: float, digits: int = 3) -> str:
    return "∞" if not math.isfinite(v) else f"{v:.{digits}g}"


def open_loop(track: str) -> dict[str, Any] | None:
    """Per cell (``CELLS`` order): ``optimum`` (the signal optimised for that cell, on it) and
    ``nominal`` (the nominal model's optimum played on that cell), from the track's grid sweep;
    None when the sweep or a cell is missing."""
    path = GRID / track / "grid.json"
    if not path.is_file():
        return None
    rows = json.loads(path.read_text())["rows"]
    out: dict[str, Any] = {"source": f"results/grid/{track}/grid.json"}
    for key, name in (("optimum", "optimum-cell"), ("nominal", "optimum-nominal")):
        by_cell = {(r["freeplay_rad"], r["friction_nm"]): _jw(r["jw"]) for r in rows
                   if r["controller"] == name}
        if any(c not in by_cell for c in CELLS):
            return None
        out[key] = [by_cell[c] for c in CELLS]
    return out


def _eval(run_dir: Path) -> dict[str, Any] | None:
    p = run_dir / "eval.json"
    return json.loads(p.read_text()) if p.is_file() else None


def plot_curves(groups: dict[str, list[Path]], path: Path, command: str) -> None:
    """Evaluation success rate and mean Jw of the successes vs timesteps, one line per run."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    curves = {k: [(run, rows) for run in v if (rows := read_curves(run))]
              for k, v in groups.items()}
    curves = {k: v for k, v in curves.items() if v}
    if not curves:
        return
    fig, axes = plt.subplots(2, len(curves), figsize=(4.2 * len(curves), 6.0), squeeze=False)
    for j, (title, runs) in enumerate(curves.items()):
        for run, rows in runs:
            t = np.array([r["timesteps"] for r in rows]) / 1e3
            axes[0, j].plot(t, [r["eval_success_rate"] for r in rows], lw=1.2, label=run.name)
            jw = np.array([r["eval_mean_jw_success"] for r in rows])
            axes[1, j].plot(t, np.where(np.isfinite(jw), jw, np.nan), lw=1.2)
        axes[0, j].set_title(title, fontsize=9)
        axes[0, j].set_ylim(-0.05, 1.05)
        axes[0, j].set_ylabel("eval success rate")
        axes[1, j].set_yscale("log")
        axes[1, j].set_ylabel("mean Jw of successes")
        axes[1, j].set_xlabel("timesteps [k]")
        axes[0, j].legend(fontsize=6)
    fig.suptitle(f"made by: {command}", fontsize=7)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=100)
    plt.close(fig)


def write_report(runs: Sequence[Any], root: Path) -> Path:
    """Write ``root/README.md`` and ``root/curves_*.png`` from the run directories."""
    command = "python -m agents.shipped report"
    prov = provenance(seed=None)
    lines = [f"<!-- made by: {command}; commit {prov['commit']}; {prov['created_utc']} -->",
             "# Shipped agents", "",
             "Every run directory here was made by `python -m agents.shipped train` (the table "
             "in `agents/shipped.py`; each run's `train.json` holds its exact `steer-env train` "
             "settings and provenance) and evaluated by `python -m agents.shipped evaluate` "
             "(`steer-env evaluate RUN --draws 200`: the paper's 3x3 freeplay x friction grid, "
             "one deterministic episode per cell, and 200 random draws from the training "
             "ranges). Policies load from `params.pt` with `torch.load(weights_only=True)`: "
             "`steer-env evaluate results/agents/NAME`, `steer-env render --model "
             "results/agents/NAME`.", ""]
    by_track: dict[str, list[Any]] = {}
    for r in runs:
        by_track.setdefault(TRACK_OF[r.env_id], []).append(r)
    summary = ["| run | algo | regime | mode | steps | wall [s] | env steps/s | grid cells "
               "finished | draws finished | mean Jw / cell optimum |",
               "|---|---|---|---|---:|---:|---:|---:|---:|---:|"]
    for track, group in by_track.items():
        ol = open_loop(track)
        groups: dict[str, list[Path]] = {}
        for r in group:
            key = f"{r.algo} {r.regime} {r.mode} on {r.env_id}"
            groups.setdefault(key, []).append(root / r.name)
        png = f"curves_{track}.png"
        if any((root / r.name / "curves.csv").is_file() for r in group):
            plot_curves(groups, root / png, command)
        lines += [f"## {group[0].env_id}", "", f"![learning curves]({png})", ""]
        head = "| freeplay [rad] | friction [Nm] |"
        sep = "|---:|---:|"
        if ol:
            head += " open-loop optimum for the cell | nominal optimum on the cell |"
            sep += "---:|---:|"
        evals = {r.name: _eval(root / r.name) for r in group}
        shown = [r for r in group if evals[r.name]]
        for r in shown:
            head += f" {r.name} |"
            sep += "---:|"
        rows = [head, sep]
        for i, (fp, fr) in enumerate(CELLS):
            row = f"| {fp:g} | {fr:g} |"
            if ol:
                row += f" {fmt(ol['optimum'][i])} | {fmt(ol['nominal'][i])} |"
            for r in shown:
                c = evals[r.name]["cells"][i]
                jw = _jw(c["jw_feasible_mean"])
                ratio = (f" ({jw / ol['optimum'][i]:.1f}x)" if ol and math.isfinite(jw)
                         and math.isfinite(ol["optimum"][i]) else "")
                row += f" {fmt(jw)}{ratio} |"
            rows.append(row)
        lines += ["Jw per grid cell (∞ = infeasible: the episode violated a bound or a_y "
                  "<= 4 m/s^2; in brackets the ratio to the cell's open-loop optimum)"
                  + (f"; open-loop columns from `{ol['source']}`" if ol else "") + ":", "",
                  *rows, ""]
        for r in group:
            ev = evals[r.name]
            meta_p = root / r.name / "train.json"
            if not meta_p.is_file():
                continue
            meta = json.loads(meta_p.read_text())
            wall = float(meta.get("wall_time_s", float("nan")))
            done = int(meta.get("timesteps_done", 0))
            if ev:
                cells = ev["cells"]
                n_ok = sum(c["success_rate"] == 1.0 for c in cells)
                ratios = [_jw(c["jw_feasible_mean"]) / ol["optimum"][i]
                          for i, c in enumerate(cells) if ol and math.isfinite(
                              _jw(c["jw_feasible_mean"])) and math.isfinite(ol["optimum"][i])]
                d = ev.get("draws") or {}
                draws = f"{d['success_rate']:.1%} of {d['draws']}" if d else "-"
                mean_ratio = f"{np.mean(ratios):.2f}x" if ratios else "-"
            else:
                n_ok, draws, mean_ratio = "-", "-", "-"
            summary.append(f"| {r.name} | {r.algo} | {r.regime} | {r.mode} | {done:,} | "
                           f"{wall:.0f} | {done / wall if wall else float('nan'):,.0f} | "
                           f"{n_ok}/9 | {draws} | {mean_ratio} |")
    lines += ["## Summary", "", "Wall time and env steps/s of the whole training (learner "
              "included) on 2 cores, one torch and numba thread per run:", "", *summary, ""]
    path = root / "README.md"
    atomic_write_text(path, "\n".join(lines) + "\n")
    return path
