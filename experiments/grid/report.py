"""A sweep's files: grid.json, grid.csv, grid.md, grid_run.json and (through ``plots``) the
figures.

``grid.json``: rows, spec, frontier, provenance (command, commit, versions, machine): nothing of
the invocation, so the same sweep at the same commit rewrites it bitwise; ``grid_run.json``:
the invocation (its time, wall times, how many units were computed and why, the stale figures
removed); ``grid.csv``: the rows, long form, after a provenance line; ``grid.md``: tables per
controller; all written atomically. Figures of controllers (or slices) no longer in the sweep
are removed, and listed in ``grid_run.json``.
"""

from __future__ import annotations

import csv
import io
import math
from collections import Counter
from pathlib import Path

import numpy as np

from experiments.grid.cache import json_safe
from experiments.grid.plots import write_figures
from experiments.grid.result import SUCCESS_THRESHOLD, GridResult, frontier
from experiments.tables import fmt_cm, fmt_value
from steer_env.io import atomic_write_json, atomic_write_text
from steer_env.provenance import provenance, provenance_line


def markdown(result: GridResult, title: str | None = None, command: str | None = None) -> str:
    """Tables per controller (rows freeplay, columns friction): success rate and Jw; the
    regret where the per-cell optimum exists; failures; the frontier."""
    spec = result.spec
    lines = [f"# {title or f'Controller robustness on {spec.track}'}", ""]
    if command:
        lines += [f"Written by `{command}` (provenance in `grid.json`).", ""]
    lines += [f"Track `{spec.track}`; freeplay {list(spec.freeplay_rad)} rad x friction "
              f"{list(spec.friction_nm)} Nm; speeds {list(spec.speed_kmh)} km/h; static / "
              f"kinetic friction {list(spec.static_ratio)}; seeds {list(spec.seeds)} "
              "(deterministic controllers run the first only). Jw = ∞: infeasible. Regret: Jw "
              "minus the per-cell optimised open-loop Jw (Fig. 12's diagonal), where "
              "`results/paper` has the cell.", ""]
    header = "| freeplay [rad] \\ friction [Nm] | " + " | ".join(f"{f:g}" for f in
                                                                 spec.friction_nm) + " |"
    sep = "|---:|" + "---:|" * len(spec.friction_nm)
    for speed, ratio in result.slices:
        if len(result.slices) > 1:
            lines += [f"## {speed:g} km/h, static/kinetic {ratio:g}", ""]
        lines += ["### Summary", "", "Over the cells every episode of which is feasible: the "
                  "mean Jw, the smallest clearance d_min and the largest a_ymax.", "",
                  "| controller | cells | success (mean) | cells with 100 % | mean Jw | "
                  "smallest d_min [cm] | largest a_ymax [m/s^2] | worst Jw |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|"]
        for name in result.controllers:
            rs = [result.row(name, speed, ratio, fp, fr) for fp in spec.freeplay_rad
                  for fr in spec.friction_nm]
            fin = [r for r in rs if math.isfinite(r["jw"])]
            lines.append(f"| {name} | {len(rs)} | {np.mean([r['success_rate'] for r in rs]):.0%} "
                         f"| {sum(r['success_rate'] >= 1.0 for r in rs)} | "
                         f"{fmt_value(float(np.mean([r['jw'] for r in fin])) if fin else math.inf)}"
                         f" | {fmt_cm(min(r['d_min_m'] for r in fin) if fin else None)} | "
                         f"{fmt_value(max(r['a_y_max_mps2'] for r in fin) if fin else None, 2)} "
                         f"| {fmt_value(max(r['jw'] for r in rs))} |")
        lines.append("")
        for name in result.controllers:
            for metric, label in (("success_rate", "success rate"), ("jw", "Jw"),
                                  ("d_min_m", "clearance d_min [cm], mean of the feasible "
                                   "episodes"), ("regret", "regret")):
                vals = [result.row(name, speed, ratio, fp, fr)[metric] for fp in spec.freeplay_rad
                        for fr in spec.friction_nm]
                if metric == "regret" and all(v is None for v in vals):
                    continue
                lines += [f"### {name}: {label}", "", header, sep]
                for fp in spec.freeplay_rad:
                    cells = []
                    for fr in spec.friction_nm:
                        v = result.row(name, speed, ratio, fp, fr)[metric]
                        cells.append(f"{v:.0%}" if metric == "success_rate" else
                                     fmt_cm(v) if metric == "d_min_m" else fmt_value(v))
                    lines.append(f"| {fp:g} | " + " | ".join(cells) + " |")
                lines.append("")
            fails = Counter()
            for fp in spec.freeplay_rad:
                for fr in spec.friction_nm:
                    fails.update(result.row(name, speed, ratio, fp, fr)["failures"])
            if fails:
                lines += [f"Failures of {name}: " + ", ".join(f"{k} {v}" for k, v in
                                                              sorted(fails.items())), ""]
    fr_rows = frontier(result)
    if len(spec.freeplay_rad) > 1:
        lines += [f"## Frontier: the freeplay at which success first drops below "
                  f"{SUCCESS_THRESHOLD:.0%}", "",
                  "`> max` = not within the grid (every freeplay up to the grid's largest "
                  "succeeds).", ""]
        for speed, ratio in result.slices:
            lines += [f"{speed:g} km/h, static/kinetic {ratio:g}:", "",
                      "| friction [Nm] | " + " | ".join(result.controllers) + " |",
                      "|---:|" + "---:|" * len(result.controllers)]
            for fr in spec.friction_nm:
                cells = []
                for name in result.controllers:
                    f = next(r for r in fr_rows if r["controller"] == name and
                             r["speed_kmh"] == speed and r["static_ratio"] == ratio and
                             r["friction_nm"] == fr)
                    v = f["first_failing_freeplay_rad"]
                    cells.append(f"> {spec.freeplay_rad[-1]:g}" if v is None else f"{v:g}")
                lines.append(f"| {fr:g} | " + " | ".join(cells) + " |")
            lines.append("")
    return "\n".join(lines) + "\n"


CSV_FIELDS = ("controller", "track", "speed_kmh", "static_ratio", "freeplay_rad", "friction_nm",
              "friction_static_nm", "n_episodes", "success_rate", "jw", "jw_feasible_mean",
              "jw_worst", "jw_steering", "jw_precision", "jw_comfort", "d_min_m",
              "a_y_max_mps2", "jw_optimum_cell", "regret", "failures", "mean_progress")
# in the unit caches and grid_run.json only: a unit's wall time differs from run to run
VOLATILE_ROW_FIELDS = ("wall_s",)


def csv_text(result: GridResult, command: str | None = None) -> str:
    """The rows as CSV (long form) after a provenance line (``# made by: ...; commit: ...``;
    ``pandas.read_csv(..., comment="#")``); inf as ``inf``, missing as empty, failures as
    ``cause:count;...``."""
    buf = io.StringIO()
    buf.write(provenance_line(command) + "\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_FIELDS)
    for r in result.rows:
        vals = []
        for k in CSV_FIELDS:
            v = r[k]
            if k == "failures":
                v = ";".join(f"{a}:{b}" for a, b in sorted(v.items()))
            elif v is None:
                v = ""
            elif isinstance(v, float):
                v = "inf" if math.isinf(v) else repr(v)
            vals.append(v)
        w.writerow(vals)
    return buf.getvalue()


def write_outputs(result: GridResult, out_dir: str | Path, command: str | None = None,
                  plots: bool = True) -> dict[str, Path]:
    """grid.json, grid.csv, grid.md, grid_run.json and (``plots``) the heatmaps, the overview
    and the frontier figure, all written atomically; figures this sweep does not draw (of
    controllers no longer in it) removed and listed in ``result.removed_stale`` and
    grid_run.json. Returns the paths by kind."""
    out = Path(out_dir)
    spec = result.spec
    paths: dict[str, Path] = {}
    fr_rows = frontier(result)
    rows = [{k: v for k, v in r.items() if k not in VOLATILE_ROW_FIELDS} for r in result.rows]
    data = {
        "provenance": provenance(command, spec.seeds[0], stamp=False),
        "spec": spec.as_dict(),
        "controllers": result.controllers,
        "controller_meta": json_safe(result.controller_meta),
        "success_threshold": SUCCESS_THRESHOLD,
        "rows": json_safe(rows),
        "frontier": fr_rows,
        "notes": "jw / jw_worst / regret: null = infinite (an infeasible episode); "
                 "jw_optimum_cell: null where results/paper has no per-cell optimum; this "
                 "invocation's time, wall times and cache counts: grid_run.json.",
    }
    paths["json"] = atomic_write_json(out / "grid.json", data)
    paths["csv"] = atomic_write_text(out / "grid.csv", csv_text(result, command))
    paths["md"] = atomic_write_text(out / "grid.md", markdown(result, command=command))
    if plots:
        figures = write_figures(result, out, fr_rows, command)
        paths.update(figures)
        result.removed_stale = remove_stale_figures(out, set(figures.values()))
    run = {"provenance": provenance(command, spec.seeds[0]),
           "units_computed": result.computed, "units_cached": result.cached,
           "recomputed": result.recomputed, "wall_s": result.wall_s,
           "prepare_s": result.prepare_s,
           "units_wall_s": float(sum(r["wall_s"] for r in result.rows)),
           "removed_stale": result.removed_stale,
           "notes": "wall_s / prepare_s: this invocation (cached units cost nothing); "
                    "units_wall_s: the episodes of every unit when it was computed; recomputed: "
                    "why each computed unit was not taken from the cache."}
    paths["run"] = atomic_write_json(out / "grid_run.json", run)
    return paths


def remove_stale_figures(out: Path, written: set[Path]) -> list[str]:
    """Remove the sweep's figures in ``out`` that this write did not draw (a heatmap of a
    controller no longer in the sweep, the frontier of a sweep that now has one freeplay);
    returns their paths relative to ``out``. Only our figure names are touched."""
    keep = {p.resolve() for p in written}
    candidates = [*sorted((out / "heatmaps").glob("*.png")),
                  *sorted(out.glob("grid_overview*.png")), out / "frontier.png"]
    removed = []
    for p in candidates:
        if p.is_file() and p.resolve() not in keep:
            p.unlink()
            removed.append(p.relative_to(out).as_posix())
    return removed


__all__ = ["CSV_FIELDS", "csv_text", "markdown", "remove_stale_figures", "write_outputs"]
