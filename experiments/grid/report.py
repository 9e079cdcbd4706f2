"""A sweep's files: grid.json, grid.csv, grid.md and (through ``plots``) the figures.

``grid.json``: rows, spec, frontier, provenance, wall times; ``grid.csv``: the rows, long form;
``grid.md``: tables per controller; all written atomically.
"""

from __future__ import annotations

import csv
import io
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from experiments.grid.cache import json_safe
from experiments.grid.plots import write_figures
from experiments.grid.result import SUCCESS_THRESHOLD, GridResult, frontier
from steer_env.io import atomic_write_json, atomic_write_text
from steer_env.provenance import provenance


def _fmt(v: Any, digits: int = 3) -> str:
    """A table value: - for None, the infinity sign for inf, ``digits`` decimals (no -0)."""
    if v is None:
        return "-"
    if isinstance(v, float):
        if math.isinf(v):
            return "∞"
        if abs(v) < 0.5 * 10.0 ** -digits:
            v = 0.0  # no "-0.000"
        return f"{v:.{digits}f}"
    return str(v)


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
        lines += ["### Summary", "", "| controller | cells | success (mean) | cells with 100 % "
                  "| mean Jw (feasible cells) | worst Jw |", "|---|---:|---:|---:|---:|---:|"]
        for name in result.controllers:
            rs = [result.row(name, speed, ratio, fp, fr) for fp in spec.freeplay_rad
                  for fr in spec.friction_nm]
            fin = [r["jw"] for r in rs if math.isfinite(r["jw"])]
            lines.append(f"| {name} | {len(rs)} | {np.mean([r['success_rate'] for r in rs]):.0%} "
                         f"| {sum(r['success_rate'] >= 1.0 for r in rs)} | "
                         f"{_fmt(float(np.mean(fin)) if fin else math.inf)} | "
                         f"{_fmt(max(r['jw'] for r in rs))} |")
        lines.append("")
        for name in result.controllers:
            for metric, label in (("success_rate", "success rate"), ("jw", "Jw"),
                                  ("regret", "regret")):
                vals = [result.row(name, speed, ratio, fp, fr)[metric] for fp in spec.freeplay_rad
                        for fr in spec.friction_nm]
                if metric == "regret" and all(v is None for v in vals):
                    continue
                lines += [f"### {name}: {label}", "", header, sep]
                for fp in spec.freeplay_rad:
                    cells = []
                    for fr in spec.friction_nm:
                        v = result.row(name, speed, ratio, fp, fr)[metric]
                        cells.append(f"{v:.0%}" if metric == "success_rate" else _fmt(v))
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
              "a_y_max_mps2", "jw_optimum_cell", "regret", "failures", "mean_progress",
              "wall_s")


def csv_text(result: GridResult) -> str:
    """The rows as CSV (long form); inf as ``inf``, missing as empty, failures as
    ``cause:count;...``."""
    buf = io.StringIO()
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
    """grid.json, grid.csv, grid.md and (``plots``) the heatmaps, the overview and the
    frontier figure, all written atomically. Returns the paths by kind."""
    out = Path(out_dir)
    spec = result.spec
    paths: dict[str, Path] = {}
    fr_rows = frontier(result)
    data = {
        "provenance": provenance(command, spec.seeds[0]),
        "spec": spec.as_dict(),
        "controllers": result.controllers,
        "controller_meta": json_safe(result.controller_meta),
        "success_threshold": SUCCESS_THRESHOLD,
        "rows": json_safe(result.rows),
        "frontier": fr_rows,
        "units_computed": result.computed,
        "units_cached": result.cached,
        "wall_s": result.wall_s,
        "prepare_s": result.prepare_s,
        "units_wall_s": float(sum(r["wall_s"] for r in result.rows)),
        "notes": "jw / jw_worst / regret: null = infinite (an infeasible episode); "
                 "jw_optimum_cell: null where results/paper has no per-cell optimum; wall_s / "
                 "prepare_s: this invocation (cached units cost nothing), units_wall_s: the "
                 "episodes of every unit when it was computed.",
    }
    paths["json"] = atomic_write_json(out / "grid.json", data)
    paths["csv"] = atomic_write_text(out / "grid.csv", csv_text(result))
    paths["md"] = atomic_write_text(out / "grid.md", markdown(result, command=command))
    if plots:
        paths.update(write_figures(result, out, fr_rows))
    return paths


__all__ = ["CSV_FIELDS", "csv_text", "markdown", "write_outputs"]
