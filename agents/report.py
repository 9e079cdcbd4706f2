"""The report of the shipped agents (``results/agents/README.md`` and its figures).

v2 (the benchmark's agents): per task, the learning curves of every method with their spread
over seeds (the mean success rate, the median Jw of the successes, each with the band between
the best and the worst seed) against the open-loop
reference, and each method's budget, wall time and final evaluation; their scores are the
leaderboard's (``results/leaderboard.md``). v1 (history): learning curves, the 3x3 grid per
agent, and the cell-by-cell comparison with the optimised open-loop signals as ``steer-env
grid`` measured them (``results/grid/<track>/grid.json``: the ``optimum-cell`` controller and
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
REFERENCE = GRID.parent / "reference"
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


def reference_jw(track: str) -> float | None:
    """The median reference Jw (``results/reference/<track>.json``, the best open-loop
    signal per cell) over its cells inside the training box: the level the training-distribution
    curves compare with."""
    path = REFERENCE / f"{track}.json"
    if not path.is_file():
        return None
    (f0, f1), (r0, r1) = FREEPLAY.default_range, FRICTION.default_range
    refs = [c["jw_ref"] for c in json.loads(path.read_text())["cells"]
            if f0 <= c["freeplay_rad"] <= f1 and r0 <= c["friction_nm"] <= r1
            and c.get("jw_ref") is not None]
    return float(np.median(refs)) if refs else None


def _band(runs: list[list[dict[str, float]]], key: str, centre: Any = np.nanmedian
           ) -> tuple[Any, Any, Any, Any]:
    """Timesteps and ``centre`` (the median, or the mean), min and max over runs of ``key`` at
    the evaluations all runs share (inf as NaN)."""
    n = min(len(r) for r in runs)
    t = np.array([r["timesteps"] for r in runs[0][:n]]) / 1e3
    v = np.array([[row[key] for row in r[:n]] for r in runs], dtype=np.float64)
    v[~np.isfinite(v)] = np.nan
    import warnings

    with warnings.catch_warnings():  # an evaluation where no seed succeeded: all NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        return t, centre(v, 0), np.nanmin(v, 0), np.nanmax(v, 0)


def plot_method_curves(methods: dict[str, list[Path]], path: Path, title: str, command: str,
                       jw_ref: float | None) -> bool:
    """Per method the mean over seeds of the evaluation success rate and the median of the mean
    Jw of the successes (heavy-tailed; a seed without successes has none), each with the band
    from the worst to the best seed; the reference Jw dashed."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    curves = {m: [rows for run in runs if (rows := read_curves(run))]
              for m, runs in methods.items()}
    curves = {m: c for m, c in curves.items() if c}
    if not curves:
        return False
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.2))
    for i, (m, runs) in enumerate(curves.items()):
        colour = f"C{i % 10}"
        for ax, key in zip(axes, ("eval_success_rate", "eval_mean_jw_success"), strict=True):
            t, med, lo, hi = _band(runs, key, np.nanmean if key == "eval_success_rate"
                                   else np.nanmedian)
            seeds = f"{len(runs)} seed" + ("s" if len(runs) > 1 else "")
            ax.plot(t, med, color=colour, lw=1.5, label=f"{m} ({seeds})")
            ax.fill_between(t, lo, hi, color=colour, alpha=0.18, lw=0)
    if jw_ref is not None:
        axes[1].axhline(jw_ref, color="k", ls="--", lw=1.0,
                        label=f"open-loop reference, median {jw_ref:.3g}")
    axes[0].set_ylim(-0.05, 1.05)
    axes[0].set_ylabel("evaluation success rate (32 episodes)")
    axes[1].set_yscale("log")
    axes[1].set_ylabel("mean Jw of the successes")
    for ax in axes:
        ax.set_xlabel("env steps [k]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[1].legend(fontsize=7)
    fig.suptitle(f"{title}: mean success and median Jw over seeds, band worst to best seed "
                 f"(made by: {command})",
                 fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=100)
    plt.close(fig)
    return True


def _final(rows: list[dict[str, float]]) -> float:
    return rows[-1]["eval_success_rate"]


def _complete(run: Path) -> bool:
    meta = run / "train.json"
    return meta.is_file() and bool(json.loads(meta.read_text()).get("complete"))


def v2_section(runs: Sequence[Any], root: Path, command: str) -> list[str]:
    """The v2 part of the page: per task its curves figure and a table per method."""
    from steer_env.envs.registry import ENV_IDS

    tasks: dict[str, list[Any]] = {}
    for r in runs:
        if r.env_id.endswith("-v2"):
            tasks.setdefault(r.env_id, []).append(r)
    lines = ["## v2: the benchmark's agents", "",
             "One budget in env steps per id for every method; the curves evaluate the "
             "deterministic policy every 10k steps on 32 episodes drawn from the training "
             "distribution (freeplay and friction as in training; a nominal method is "
             "evaluated on its own nominal model). Jw, scores and clearances on the protocol's "
             "four splits, with intervals over seeds: `results/leaderboard.md`.", ""]
    for env_id, group in tasks.items():
        track = ENV_IDS[env_id]
        methods: dict[str, list[Path]] = {}
        for r in group:
            methods.setdefault(r.method, []).append(root / r.name)
        slug = env_id.split("/")[-1].lower()
        png = f"curves_{slug}.png"
        finished = {m: [p for p in ps if _complete(p)] for m, ps in methods.items()}
        drawn = plot_method_curves(finished, root / png, env_id, command, reference_jw(track))
        lines += [f"### {env_id}", ""] + ([f"![learning curves]({png})", ""] if drawn else [])
        lines += ["| method | algo | regime | mode | seeds trained / planned | steps each | "
                  "wall [s] (2 cores, shared) | final eval success (median; min-max) |",
                  "|---|---|---|---|---:|---:|---:|---:|"]
        for m, paths in methods.items():
            r0 = next(r for r in group if r.method == m)
            done = [(json.loads((p / "train.json").read_text()), read_curves(p))
                    for p in finished[m]]
            walls = [d[0]["wall_time_s"] for d in done if d[0].get("wall_time_s")]
            finals = [_final(c) for _, c in done if c]
            succ = finals
            lines.append(
                f"| {m} | {r0.algo} | {r0.regime} | {r0.mode} | {len(done)} / {len(paths)} | "
                f"{r0.timesteps:,} | "
                + (f"{min(walls):.0f}-{max(walls):.0f}" if walls else "-") + " | "
                + (f"{np.median(succ):.0%}; {min(succ):.0%}-{max(succ):.0%}" if succ else "-")
                + " |")
        lines.append("")
    return lines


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
    lines += v2_section(runs, root, command)
    lines += ["## v1 (history)", "", "The agents of the v1 ids (v1's reward is blind below "
              "10 cm of clearance: the v2 ids replace them), kept as they were trained.", ""]
    by_track: dict[str, list[Any]] = {}
    for r in runs:
        if r.env_id in TRACK_OF:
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
        lines += [f"### {group[0].env_id}", "", f"![learning curves]({png})", ""]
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
    lines += ["### Summary (v1)", "", "Wall time and env steps/s of the whole training (learner "
              "included) on 2 cores, one torch and numba thread per run:", "", *summary, ""]
    path = root / "README.md"
    atomic_write_text(path, "\n".join(lines) + "\n")
    return path
