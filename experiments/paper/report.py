"""The paper reproduction's files: the tables, the figures (``plots``) and ``README.md``.

Fig. 12's tables (markdown, CSV, long CSV, JSON), Fig. 10's and the speed check's CSV, and
``README.md`` filled into the templates of ``experiments/paper/templates`` from
``experiments.paper.analysis``.

Every file records the command that made it; every file is written atomically.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from string import Template
from typing import Any

import numpy as np

from experiments.paper import protocol
from experiments.paper.analysis import (
    N_MODELS,
    N_OTHER_EVALUATIONS,
    N_ZERO_EVALUATIONS,
    N_ZERO_FREEPLAY,
    N_ZERO_ON_FREEPLAY,
    N_ZERO_ON_ZERO,
    NEAR_LIMIT_MPS2,
    PAPER_NOMINAL_JW,
    PAPER_NOMINAL_SIGNAL,
    ManoeuvreFacts,
    PaperFacts,
    pattern_stats,
)
from experiments.paper.cells import INF_SIGN, MANOEUVRES, fmt_jw, model_index, parse_jw
from experiments.paper.plots import plot_fig10, plot_fig11, plot_paths
from experiments.paper.points import Fig10Point
from experiments.paper.protocol import OUTLIER_FACTOR, Fig12Result
from experiments.paper.variants import DEFAULT
from steer_env.io import atomic_write_json, atomic_write_text
from steer_env.provenance import provenance
from steer_env.quantities import FREEPLAY, FRICTION
from steer_env.simulate import TERM_NAMES

TEMPLATES = Path(__file__).resolve().parent / "templates"
_FAMILY_TEXT = {"full": "the full two-pulse family",
                "symmetric": "its symmetric subfamily (A2 = A1, f2 = f1)"}
_RUN_LINE = Template(
    "- $manoeuvre: `$track` at **$speed km/h** (the manoeuvre's default speed); constraints: "
    "no gate or road edge touched, a_ymax <= $a_y_limit m/s^2. Budget per model: $n_screen "
    "random screening points, then $n_starts CMA-ES instances of population $popsize for at "
    "most $max_generations generations, over $families (the polish rounds then work in the "
    "full family).")
_WORDS = ("zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
          "eleven", "twelve")


def short_commit() -> str:
    """The current commit, 12 characters."""
    return str(provenance()["commit"])[:12]


def _word(n: int) -> str:
    return _WORDS[n] if 0 <= n < len(_WORDS) else str(n)


def _grid_label(v: float) -> str:
    """A grid value as the tables name it: 0, else two decimals."""
    return "0" if v == 0 else f"{v:.2f}"


def _csv_text(header_lines: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    buf = io.StringIO()
    for h in header_lines:
        buf.write(f"# {h}\n")
    w = csv.writer(buf, lineterminator="\n")
    for r in rows:
        w.writerow(r)
    return buf.getvalue()


def _csv_header(command: str, seed: int, *what: Any) -> list[str]:
    prov = provenance(command, seed)
    return [f"made by: {command}", f"seed: {seed}; commit: {prov['commit']}; created "
            f"{prov['created_utc']}", "versions: " + ", ".join(f"{k} {v}" for k, v in
                                                            prov["versions"].items()),
            "what: " + " ".join(str(w) for w in what)]


def _signal_text(res: Fig12Result, p: Sequence[float]) -> str:
    """A two-pulse signal's parameters with their units (rad, or Nm in torque excitation)."""
    t1, a1, f1, t2, a2, f2 = (float(v) for v in p)
    unit = {"rad": "rad", "nm": "Nm"}[res.family.names[1].rpartition("_")[2]]
    return (f"t1 {t1:.3f} s, A1 {a1:.3f} {unit}, f1 {f1:.3f} Hz; "
            f"t2 {t2:.3f} s, A2 {a2:.3f} {unit}, f2 {f2:.3f} Hz")


# --- Fig. 12 -----------------------------------------------------------------------------------
def fig12_markdown(res: Fig12Result, command: str) -> str:
    """Fig. 12's layout: per optimal signal, a friction x freeplay block of Jw on every model."""
    t = res.table
    fp_head = " | ".join(f"{fp:.2f}" for fp in FREEPLAY.paper_grid)
    lines = [
        f"# Fig. 12, {res.manoeuvre} ({MANOEUVRES[res.manoeuvre]} at {res.speed_kmh:g} km/h)",
        "",
        f"Made by `{command}` (commit {short_commit()}). Jw of each optimal signal psi_No "
        "(optimised on model No) applied to every model of the grid: rows friction [Nm], "
        f"columns freeplay [rad]; **bold** = the signal's own model; {INF_SIGN} = infeasible "
        "(a gate or the road edge is touched, or a_ymax > "
        f"{res.runs[0].spec.criterion.a_y_limit_mps2:g} m/s^2).",
        "",
        f"| No | Freeplay [rad] | Friction [Nm] | Optimal steering signal | Friction \\ "
        f"Freeplay | {fp_head} |",
        "|---:|---:|---:|---|---:|" + "---:|" * len(FREEPLAY.paper_grid),
    ]
    for s, cell in enumerate(res.cells):
        for j, fr in enumerate(FRICTION.paper_grid):
            vals = []
            for i in range(len(FREEPLAY.paper_grid)):
                m = model_index(i, j)
                txt = fmt_jw(t.jw[s, m])
                vals.append(f"**{txt}**" if m == s else txt)
            head = (f"| {cell.no} | {cell.freeplay_rad:.2f} | {cell.friction_nm:.2f} | "
                    f"{_signal_text(res, res.params[s])} |") if j == 0 else "| | | | |"
            lines.append(f"{head} {fr:.2f} | " + " | ".join(vals) + " |")
    lines.append("")
    return "\n".join(lines)


def fig12_csv(res: Fig12Result, command: str) -> str:
    """The same layout as CSV: one row per (signal No, model friction), columns per freeplay."""
    t = res.table
    rows: list[list[Any]] = [["no", "freeplay_rad", "friction_nm", *res.family.names,
                              "model_friction_nm"]
                             + [f"jw_model_freeplay_{fp:.2f}" for fp in FREEPLAY.paper_grid]]
    for s, cell in enumerate(res.cells):
        for j, fr in enumerate(FRICTION.paper_grid):
            vals = [fmt_jw(t.jw[s, model_index(i, j)], 6) for i in range(len(FREEPLAY.paper_grid))]
            rows.append([cell.no, f"{cell.freeplay_rad:.2f}", f"{cell.friction_nm:.2f}"]
                        + [f"{v:.6f}" for v in res.params[s]] + [f"{fr:.2f}"] + vals)
    return _csv_text(_csv_header(command, res.config.seed, res.manoeuvre, res.speed_kmh), rows)


def fig12_long_csv(res: Fig12Result, command: str) -> str:
    """One row per (signal, model) with the three terms, feasibility, failure and miss."""
    t = res.table
    rows: list[list[Any]] = [["signal_no", "model_no", "model_freeplay_rad", "model_friction_nm",
                              "jw", *TERM_NAMES, "feasible", "failure", "miss",
                              "a_y_max_mps2"]]
    for s in range(len(res.cells)):
        for m, cell in enumerate(res.cells):
            rows.append([s + 1, cell.no, f"{cell.freeplay_rad:.2f}", f"{cell.friction_nm:.2f}",
                         fmt_jw(t.jw[s, m], 6)] + [f"{v:.6f}" for v in t.terms[s, m]]
                        + [bool(t.feasible[s, m]), t.failure[s][m] or "", f"{t.miss[s, m]:.6g}",
                           f"{t.a_y_max[s, m]:.4f}"])
    return _csv_text(_csv_header(command, res.config.seed, res.manoeuvre, res.speed_kmh), rows)


def fig12_json(res: Fig12Result, command: str) -> dict[str, Any]:
    """Everything of one manoeuvre's result, with the pattern statistics."""
    t = res.table
    variant = {} if res.variant == DEFAULT else {"variant": res.variant.describe()}
    return {
        "provenance": provenance(command, res.config.seed),
        **variant,
        "manoeuvre": res.manoeuvre,
        "track": MANOEUVRES[res.manoeuvre],
        "speed_kmh": res.speed_kmh,
        "signal_dt_s": res.config.signal_dt,
        "dt_s": res.config.dt,
        "optimise_config": res.config.as_dict(),
        "bounds": res.family.bounds.__dict__,
        "cells": [{"no": c.no, "freeplay_rad": c.freeplay_rad, "friction_nm": c.friction_nm,
                   "params": res.family.describe(p),
                   "own_jw": fmt_jw(t.jw[k, k], 9),
                   "own_terms": dict(zip(TERM_NAMES, (float(v) for v in t.terms[k, k]),
                                         strict=True)),
                   "own_a_y_max_mps2": float(t.a_y_max[k, k]),
                   "own_d_min_m": float(res.runs[k].d_min)}
                  for k, (c, p) in enumerate(zip(res.cells, res.params, strict=True))],
        "jw_signal_by_model": [[fmt_jw(v, 9) for v in row] for row in t.jw],
        "stages": [{k: v for k, v in st.items() if k != "cells"} for st in res.stages],
        "pattern": pattern_stats(res),
        "wall_s": res.wall_s,
    }


def write_fig12(res: Fig12Result, out_dir: str | Path, command: str,
                plots: bool = True) -> list[Path]:
    """Tables (md, csv, long csv), the two plots (with ``plots``) and a JSON of one
    manoeuvre."""
    out = Path(out_dir)
    m = res.manoeuvre
    commit = short_commit()
    paths = [atomic_write_text(out / f"fig12_{m}.md", fig12_markdown(res, command)),
             atomic_write_text(out / f"fig12_{m}.csv", fig12_csv(res, command)),
             atomic_write_text(out / f"fig12_{m}_long.csv", fig12_long_csv(res, command))]
    if plots:
        paths += [plot_fig11(res, out / f"fig11_{m}.png", command, commit),
                  plot_paths(res, out / f"paths_{m}.png", command, commit)]
    return [*paths, atomic_write_json(out / f"fig12_{m}.json", fig12_json(res, command))]


# --- Fig. 10 and the speed check -----------------------------------------------------------------
def write_fig10(points: Sequence[Fig10Point], out_dir: str | Path, command: str,
                seed: int) -> list[Path]:
    """fig10.csv and fig10.png: optimal amplitudes and frequencies against L and V."""
    out = Path(out_dir)
    rows: list[list[Any]] = [["corridor_m", "speed_kmh", "t1_s", "a1_rad", "f1_hz", "t2_s",
                              "a2_rad", "f2_hz", "jw", *TERM_NAMES, "a_y_max_mps2", "feasible"]]
    for p in points:
        rows.append([f"{p.corridor_m:g}", f"{p.speed_kmh:g}"] + [f"{v:.6f}" for v in p.params]
                    + [fmt_jw(p.jw, 6)] + [f"{p.terms[n]:.6f}" for n in TERM_NAMES]
                    + [f"{p.a_y_max:.4f}", p.feasible])
    csv_path = atomic_write_text(out / "fig10.csv", _csv_text(
        _csv_header(command, seed, "overtaking, nominal model: optimal two-pulse parameters"),
        rows))
    return [csv_path, plot_fig10(points, out / "fig10.png", command, short_commit())]


def write_speed_check(rows_in: Sequence[Mapping[str, Any]], out_dir: str | Path, command: str,
                      seed: int) -> Path:
    """speeds.csv: the best Jw found on the nominal model per avoiding speed."""
    rows: list[list[Any]] = [["track", "speed_kmh", "best_jw", "feasible", "failure", "miss",
                              "a_y_max_mps2"]]
    for p in rows_in:
        rows.append([MANOEUVRES["avoiding"], f"{p['speed_kmh']:g}", p["jw"], p["feasible"],
                     p["failure"] or "", f"{p['miss']:.6g}", f"{p['a_y_max']:.4f}"])
    return atomic_write_text(Path(out_dir) / "speeds.csv", _csv_text(
        _csv_header(command, seed, "avoiding: best Jw found on the nominal model per speed"),
        rows))


# --- README ------------------------------------------------------------------------------------
def _pct(v: float) -> str:
    return "n/a" if not math.isfinite(v) else f"{100 * v:.2f} %"


def _span(v: tuple[float, float], digits: int = 3) -> str:
    return f"{v[0]:.{digits}f} - {v[1]:.{digits}f}"


def _template(name: str) -> Template:
    return Template((TEMPLATES / name).read_text(encoding="utf-8"))


def _outcomes(counts: Mapping[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))


def _centring(k_sc: float) -> str:
    return ("no self-centring torque (k_sc = 0)" if k_sc == 0
            else f"a self-centring torque (k_sc = {k_sc:g} N m/rad)")


def _manoeuvre_section(f: ManoeuvreFacts) -> str:
    st, ne, pap = f.pattern, f.neighbours, PAPER_NOMINAL_SIGNAL[f.manoeuvre]
    fe, fr = ne["freeplay"], ne["friction"]
    polished = (f"- The polish rounds improved cells {st['polished_cells']}.\n"
                if st["polished_cells"] else "")
    return _template("manoeuvre.md").substitute(
        manoeuvre=f.manoeuvre, n_models=N_MODELS, n_models_word=_word(N_MODELS),
        freeplay_labels=" / ".join(_grid_label(v) for v in FREEPLAY.paper_grid),
        friction_labels=" / ".join(_grid_label(v) for v in FRICTION.paper_grid),
        ours_freeplay=" / ".join(fmt_jw(v) for v in st["freeplay_effect_nominal_signal"]),
        ours_friction=" / ".join(fmt_jw(v) for v in st["friction_effect_nominal_signal"]),
        paper_freeplay=" / ".join(f"{v}" for v in pap["freeplay"]),
        paper_friction=" / ".join(f"{v}" for v in pap["friction"]),
        fp_flips=f"{fe['flips']:.0f}", fp_pairs=f"{fe['pairs']:.0f}",
        fp_both=f"{fe['both_feasible']:.0f}", fp_median=_pct(fe["median_rel_change"]),
        fr_flips=f"{fr['flips']:.0f}", fr_pairs=f"{fr['pairs']:.0f}",
        fr_both=f"{fr['both_feasible']:.0f}", fr_median=_pct(fr["median_rel_change"]),
        own_jw=", ".join(f"{k}: {fmt_jw(v)}" for k, v in st["own_jw"].items()),
        feasible_per_signal=", ".join(f"No {k}: {v}"
                                      for k, v in st["feasible_models_per_signal"].items()),
        n_zero_signals=N_ZERO_FREEPLAY, zero_feasible=st["zero_freeplay_signals_feasible"],
        n_zero_evals=N_ZERO_EVALUATIONS, n_other_signals_word=_word(N_MODELS - N_ZERO_FREEPLAY),
        other_feasible=st["other_signals_feasible"], n_other_evals=N_OTHER_EVALUATIONS,
        n_off_diagonal=f.off_diagonal, failures=_outcomes(f.failures),
        own_ay_min=f"{np.min(f.own_a_y_max):.4f}", own_ay_max=f"{np.max(f.own_a_y_max):.4f}",
        a_y_limit=f"{f.a_y_limit_mps2:g}", near_limit_margin=f"{NEAR_LIMIT_MPS2:g}",
        near_limit=f.near_limit,
        a1_by_freeplay=" / ".join(f"{v:.3f}" for v in f.a1_by_freeplay),
        zero_on_zero=f.zero_on_zero, n_zero_on_zero=N_ZERO_ON_ZERO,
        zero_on_freeplay=f.zero_on_freeplay, n_zero_on_freeplay=N_ZERO_ON_FREEPLAY,
        polished=polished)


def _run_line(f: ManoeuvreFacts) -> str:
    c = f.config
    return _RUN_LINE.substitute(
        manoeuvre=f.manoeuvre, track=f.track, speed=f"{f.speed_kmh:g}",
        a_y_limit=f"{f.a_y_limit_mps2:g}", n_screen=c.n_screen, n_starts=c.n_starts,
        popsize=c.popsize, max_generations=c.max_generations,
        families=" and, concurrently, ".join(_FAMILY_TEXT[k] for k in f.families))


def _fig10_row(row: Any) -> str:
    if row.a1 is None:
        return f"| {row.speed_kmh:g} | - | - | {INF_SIGN} | - |"
    return (f"| {row.speed_kmh:g} | {_span(row.a1)} | {_span(row.f1)} | {_span(row.jw)} | "
            f"{_span(row.t2_delay, 2)} |")


def readme_from_facts(facts: PaperFacts, walls: Mapping[str, float], command: str, seed: int,
                      compute_walls: Mapping[str, float] | None = None, discussion: str = "",
                      part_walls: Mapping[str, float] | None = None) -> str:
    """results/paper/README.md from the analysis: ``walls`` of this invocation [s],
    ``compute_walls`` those recorded when each cached part was computed [s], ``discussion``
    its generated discussion (``experiments.paper.discussion``) and ``part_walls`` the
    compute times [s] of the extra parts."""
    prov = provenance(command, seed)
    av, ot = facts.manoeuvres["avoiding"], facts.manoeuvres["overtaking"]
    wall_lines = [f"- Fig. 12 {m}, when computed: "
                  + " + ".join(f"{s} {w:.1f} s" for s, w in f.stage_walls) + "."
                  for m, f in facts.manoeuvres.items()]
    if compute_walls:
        wall_lines.append("- When computed: " + ", ".join(
            f"{k} {v:.1f} s" for k, v in compute_walls.items()) + ".")
    if part_walls:
        wall_lines.append("- The other parts (`--parts ...`), when computed (the sum of their "
                          "stages): " + ", ".join(f"{k} {v:.0f} s"
                                                  for k, v in part_walls.items()) + ".")
    wall_lines.append("- This invocation (cached stages cost almost nothing): "
                      + ", ".join(f"{k} {v:.1f} s" for k, v in walls.items()) + ".")
    c0 = av.config
    return _template("README.md").substitute(
        command=command, seed=seed, commit=prov["commit"], created=prov["created_utc"],
        versions=", ".join(f"{k} {v}" for k, v in prov["versions"].items()),
        freeplay_grid=list(FREEPLAY.paper_grid), friction_grid=list(FRICTION.paper_grid),
        centring=_centring(facts.centring_nm_per_rad),
        manoeuvre_runs="\n".join(_run_line(f) for f in facts.manoeuvres.values()),
        signal_dt=f"{c0.signal_dt:g}", dt=f"{c0.dt:g}", n_models=N_MODELS,
        n_models_word=_word(N_MODELS), protocol_module=protocol.__name__.replace(".", "/")
        + ".py", outlier_factor=OUTLIER_FACTOR,
        speed_rows="\n".join(
            f"| {p['speed_kmh']:g} | {fmt_jw(parse_jw(p['jw']))} | {p['failure'] or '-'} | "
            f"{p['a_y_max']:.3f} |" for p in facts.speeds),
        feasible_speeds=", ".join(f"{v:g}" for v in facts.feasible_speeds) or "no speed",
        avoiding_speed=f"{av.speed_kmh:g}", overtaking_speed=f"{ot.speed_kmh:g}",
        corridor=f"{facts.corridor_m:g}", fig10_feasible=facts.fig10_feasible,
        fig10_points=facts.fig10_points,
        nominal_rows="\n".join(
            f"| {f.manoeuvre} | {fmt_jw(f.nominal_jw)} | "
            + " | ".join(f"{v:.3f}" for v in f.nominal_terms)
            + f" | {f.nominal_a_y_max:.3f} | {f.nominal_d_min:.3f} | "
            f"{PAPER_NOMINAL_JW[f.manoeuvre]} |" for f in facts.manoeuvres.values()),
        manoeuvre_sections="".join(_manoeuvre_section(f)
                                   for f in facts.manoeuvres.values()).removesuffix("\n"),
        fig10_rows="\n".join(_fig10_row(r) for r in facts.fig10),
        fig10_corridors=", ".join(f"{x:g}" for x in facts.fig10_corridors_m),
        transition=f"{facts.transition_m:g}", discussion=discussion,
        wall_lines="\n".join(wall_lines))


__all__ = [
    "fig12_csv",
    "fig12_json",
    "fig12_long_csv",
    "fig12_markdown",
    "readme_from_facts",
    "short_commit",
    "write_fig10",
    "write_fig12",
    "write_speed_check",
]
