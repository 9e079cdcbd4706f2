"""``results/leaderboard.md``: per task (``experiments.protocol.TASKS``), one row per shipped
method, from the scorecards ``results/scores/<task>/score.json`` (``steer-env score``,
``experiments.score``).

What is shipped (``shipped_methods``): on the steering-angle tasks the named controllers that
do not learn (``baselines.named.DEFAULT_CONTROLLERS`` but ``optimum-cell``, each cell's own
optimum, which the reference already is: score 1), and on every task each trained method
of ``agents.shipped.RUNS`` on the task's env id, its seeds grouped (name less ``_s<seed>``);
runs of older versions stay in ``results/agents`` as history. Two methods whose every unit
outcome is the same are shown as one row, with the reason.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from experiments.protocol import MARGIN_M, SPLIT_TEXT, SPLITS, TASKS, docs, iqm_text, task
from steer_env.io import atomic_write_text
from steer_env.provenance import provenance
from steer_env.tracks import TRACK_NAMES

AGENTS_DIR = Path(__file__).resolve().parents[1] / "results" / "agents"


def task_runs(task_name: str) -> list[Any]:
    """The runs of ``agents.shipped.RUNS`` on a task's env id, finished or not."""
    from agents.shipped import RUNS

    env_id = task(task_name).env_id
    return [r for r in RUNS if r.env_id == env_id]


def shipped_methods(task_name: str, agents_dir: Path = AGENTS_DIR) -> list[str]:
    """The method specs of ``steer-env score`` for what is shipped on a task: its runs whose
    training finished (an unfinished one is left out until it has)."""
    import json

    from baselines.named import DEFAULT_CONTROLLERS

    groups: dict[str, list[str]] = {}
    for r in task_runs(task_name):
        run = agents_dir / r.name
        meta = run / "train.json"
        if meta.is_file() and json.loads(meta.read_text(encoding="utf-8")).get("complete"):
            groups.setdefault(r.method, []).append(str(run))
    # each cell's own optimum is what the score divides by (the reference): 1.0 by definition
    named = [c for c in DEFAULT_CONTROLLERS if c != "optimum-cell"] \
        if task(task_name).angle_controllers else []
    return [*named, *(f"{m}={','.join(runs)}" for m, runs in groups.items())]


def planned_seeds(task_name: str) -> dict[str, int]:
    """Per trained method of a task, how many seeds ``agents.shipped.RUNS`` plans for it."""
    from collections import Counter

    return dict(Counter(r.method for r in task_runs(task_name)))


def _seeds_text(label: str, n: int, planned: dict[str, int]) -> str:
    """``n`` seeds, with ``of N`` where fewer than the planned N have finished training."""
    want = planned.get(label.split(" = ")[0])
    return f"{n} of {want}" if want is not None and n < want else str(n)


def _pct(v: float) -> str:
    return f"{100 * v:.0f}%"


def _same(a: dict[str, Any], b: dict[str, Any]) -> bool:
    key = ("freeplay_rad", "friction_nm", "success", "jw", "d_min_m")
    return len(a["cells"]) == len(b["cells"]) and all(
        all(x[k] == y[k] for k in key) for x, y in zip(a["cells"], b["cells"], strict=True))


def _why_same(m: dict[str, Any]) -> str:
    """Why two methods can share every outcome: none finishes a cell, or (the robust signals)
    both objectives choose the same signal."""
    if not any(c["success"] for c in m["cells"]):
        return "none of their runs finishes a cell"
    return ("no single signal is feasible on all nine models of the grid, so both robust "
            "objectives fall back to the same ranking: fewest infeasible models, then the "
            "geometric mean of the misses")


def merged_methods(data: dict[str, Any]) -> list[tuple[str, dict[str, Any], str]]:
    """(label, method, note) per row: methods identical on every unit share a row."""
    out: list[tuple[str, dict[str, Any], str]] = []
    for m in data["methods"]:
        twin = next((row for row in out if _same(row[1], m)), None)
        if twin is not None:
            i = out.index(twin)
            out[i] = (f"{twin[0]} = {m['name']}", twin[1],
                      f"{twin[0]} and {m['name']} give the same outcome on every cell")
        else:
            out.append((m["name"], m, ""))
    return out


def _training(m: dict[str, Any]) -> tuple[str, str, str, str]:
    tr = [b["training"] for b in m["members"] if b.get("training")]
    if not tr:
        return "-", "-", "-", "-"
    steps = sorted({t["timesteps"] for t in tr})
    walls = [t["wall_s"] for t in tr if t.get("wall_s")]
    rate = [t["steps_per_s"] for t in tr if t.get("steps_per_s")]
    commits = sorted({(t.get("commit") or "?")[:7] for t in tr})
    wall = f"{min(walls):.0f}-{max(walls):.0f}" if walls else "-"
    sps = f"{min(rate):,.0f}-{max(rate):,.0f}" if rate else "-"
    return "/".join(f"{s:,}" for s in steps), wall, sps, ", ".join(commits)


def jw_text(a: dict[str, Any]) -> str:
    """A split's median Jw with the clearance and a_ymax beside it (over the feasible runs)."""
    if a["median_jw"] is None:
        return "no feasible run"
    return (f"Jw {a['median_jw']:.4g}, d_min {100 * a['median_d_min_m']:.1f} cm, "
            f"a_ymax {a['median_a_y_max_mps2']:.2f}")


def track_tables(data: dict[str, Any]) -> list[str]:
    """The two tables of one track: success per split with training facts, scores per split."""
    splits = [s for s in SPLITS if s in data["protocol"]["splits"]]
    lines = [f"## {data['task']} (`{data['env_id']}`)", "",
             "Success / margin success (>= "
             f"{100 * MARGIN_M:g} cm of clearance) per split; clearance = median d_min over "
             "the feasible runs of all splits; training: env steps, wall time [s] and steps/s "
             "of the runs (the machines they name), their commits; seeds \"n of N\": n of the "
             "N seeds `agents/shipped.py` plans have finished training (a preliminary row: "
             "`python -m agents.shipped train` resumes the rest).", "",
             "| method | seeds | " + " | ".join(splits) + " | median d_min [cm] | steps | "
             "wall [s] | steps/s | commit |",
             "|---|---:|" + "---:|" * len(splits) + "---:|---:|---:|---:|---|"]
    rows = merged_methods(data)
    planned = planned_seeds(data["task"])
    for label, m, _ in rows:
        a = m["splits"]
        cells = [f"{_pct(a[s]['success'])} / {_pct(a[s]['margin_success'])}" for s in splits]
        d = [c["d_min_m"] for c in m["cells"] if c["success"] == 1.0 and c["d_min_m"]]
        dmed = f"{100 * sorted(d)[len(d) // 2]:.1f}" if d else "-"
        steps, wall, sps, commit = _training(m)
        lines.append(f"| {label} | {_seeds_text(label, a[splits[0]]['n_seeds'], planned)} | "
                     + " | ".join(cells)
                     + f" | {dmed} | {steps} | {wall} | {sps} | {commit} |")
    lines += ["", "IQM of the normalised score Jw_ref / Jw (0 when infeasible) over cells x "
              "seeds, [95 % stratified bootstrap interval]; medians over the feasible runs of "
              "Jw, the clearance d_min [cm] and a_ymax [m/s^2]:", "",
              "| method | " + " | ".join(splits) + " |", "|---|" + "---|" * len(splits)]
    for label, m, _ in rows:
        a = m["splits"]
        lines.append(f"| {label} | " + " | ".join(f"{iqm_text(a[s])}; {jw_text(a[s])}"
                                                  for s in splits) + " |")
    notes = [f"{n} ({_why_same(m)})" for _, m, n in rows if n]
    if notes:
        lines += ["", "Shown as one row: " + "; ".join(notes) + "."]
    return [*lines, ""]


def axis_effects(m: dict[str, Any]) -> dict[str, float | None]:
    """Freeplay against friction for one method, from its cells on the two axes of the
    freeplay x friction plane (every split's cells): the Jw at the grid's largest freeplay
    without friction and at its largest friction without freeplay, each over the nominal
    cell's (median over seeds; inf when infeasible there, None without a feasible nominal),
    and how far along each axis every seed finishes every cell (the largest value before the
    first cell a seed fails)."""
    from steer_env.quantities import FREEPLAY, FRICTION

    fp_max, fr_max = max(FREEPLAY.paper_grid), max(FRICTION.paper_grid)
    by_member: dict[str, dict[tuple[float, float], dict[str, Any]]] = {}
    for c in m["cells"]:
        by_member.setdefault(c["member"], {})[(c["freeplay_rad"], c["friction_nm"])] = c

    def ratio(cell: tuple[float, float]) -> float | None:
        vals = []
        for cells in by_member.values():
            base, other = cells.get((0.0, 0.0)), cells.get(cell)
            if base is None or other is None or base["success"] != 1.0:
                return None
            vals.append(other["jw"] / base["jw"] if other["success"] == 1.0 else math.inf)
        return float(sorted(vals)[len(vals) // 2]) if vals else None

    def reach(axis: int) -> float | None:
        out = math.inf
        for cells in by_member.values():
            line = sorted((k, c) for k, c in cells.items() if k[1 - axis] == 0.0)
            last = None
            for k, c in line:
                if c["success"] != 1.0:
                    break
                last = k[axis]
            out = min(out, -math.inf if last is None else last)
        return None if not math.isfinite(out) else out

    return {"freeplay_jw_ratio": ratio((fp_max, 0.0)), "friction_jw_ratio": ratio((0.0, fr_max)),
            "freeplay_reach_rad": reach(0), "friction_reach_nm": reach(1)}


def _ratio(v: float | None) -> str:
    return "-" if v is None else ("∞" if math.isinf(v) else f"{v:.2f}")


def axis_table(data: dict[str, Any]) -> list[str]:
    """The freeplay-against-friction table of one task (``axis_effects`` per method)."""
    from steer_env.quantities import FREEPLAY, FRICTION

    fp_max, fr_max = max(FREEPLAY.paper_grid), max(FRICTION.paper_grid)
    lines = ["Freeplay against friction (the paper's conjecture: with torque input friction "
             "matters more): Jw on the grid's largest freeplay alone and largest friction "
             "alone, over Jw on the nominal cell (median over seeds; ∞ infeasible), and how "
             "far along each axis, the other at zero, every seed finishes every cell (all "
             "splits' cells on the axis; the frontier reaches 0.3 rad and 30 Nm):", "",
             f"| method | Jw({fp_max:g} rad, 0) / Jw(0, 0) | Jw(0, {fr_max:g} Nm) / Jw(0, 0) | "
             "finishes freeplay to [rad] | finishes friction to [Nm] |",
             "|---|---:|---:|---:|---:|"]
    for label, m, _ in merged_methods(data):
        e = axis_effects(m)
        fp, fr = e["freeplay_reach_rad"], e["friction_reach_nm"]
        lines.append(f"| {label} | {_ratio(e['freeplay_jw_ratio'])} | "
                     f"{_ratio(e['friction_jw_ratio'])} | {'-' if fp is None else f'{fp:g}'} | "
                     f"{'-' if fr is None else f'{fr:g}'} |")
    return [*lines, ""]


TERMS = ("jw_steering", "jw_precision", "jw_comfort")


def terms_table(data: dict[str, Any], split: str = "grid") -> list[str]:
    """Where each method's Jw goes on ``split``: the medians over its feasible runs of the
    criterion's three terms (steering effort w1, precision w2 kappa_max^2 from the clearance,
    comfort w3 a_ymax^2) and the share of precision."""
    from experiments.protocol import split_cells

    want = {(c.freeplay_rad, c.friction_nm) for c in split_cells(data["track"], split)}
    lines = [f"Where the Jw goes on the {split} split: medians over the feasible runs of Jw's "
             "three terms (steering effort, precision = w2 / d_min^2, comfort = w3 a_ymax^2):",
             "", "| method | steering | precision | comfort | precision share |",
             "|---|---:|---:|---:|---:|"]
    for label, m, _ in merged_methods(data):
        rows = [c for c in m["cells"] if c["success"] == 1.0 and c.get("jw_precision") is not
                None and (c["freeplay_rad"], c["friction_nm"]) in want]
        if not rows:
            lines.append(f"| {label} | - | - | - | - |")
            continue
        med = {k: sorted(c[k] for c in rows)[len(rows) // 2] for k in TERMS}
        share = sorted(c["jw_precision"] / c["jw"] for c in rows)[len(rows) // 2]
        lines.append(f"| {label} | {med['jw_steering']:.3g} | {med['jw_precision']:.3g} | "
                     f"{med['jw_comfort']:.3g} | {share:.0%} |")
    return [*lines, ""]


def leaderboard_text(scores: Sequence[dict[str, Any]], command: str) -> str:
    prov = provenance(command, 0)
    lines = ["# Leaderboard", "",
             f"Written by `{command}` (commit `{prov['commit']}`, {prov['created_utc']}) from "
             "`results/scores/<task>/score.json` (`steer-env score`); the protocol, its "
             "splits and metrics: `PROTOCOL.md`. Splits: "
             + "; ".join(f"**{s}** {SPLIT_TEXT[s]}" for s in SPLITS) + ".", "",
             "![score against clearance](leaderboard.png)", "",
             "Performance profiles (rliable: the fraction of runs, cells x seeds, scoring "
             "above tau, 95 % bootstrap bands over seeds), inside the training box and out of "
             "range:", "", "![performance profiles](leaderboard_profiles.png)", ""]
    for data in scores:
        lines += track_tables(data) + axis_table(data) + terms_table(data)
    return "\n".join(lines)


def best_rows(data: dict[str, Any], split: str = "grid") -> list[tuple[str, dict[str, Any]]]:
    """Methods by their IQM score on ``split``, best first."""
    return sorted(((label, m) for label, m, _ in merged_methods(data)),
                  key=lambda lm: -lm[1]["splits"][split]["iqm"])


def score_figure(scores: Sequence[dict[str, Any]], path: Path, note: str = "") -> Path:
    """Score against clearance: per track, each method's IQM score on the grid (with its
    interval) against its median clearance, open-loop, driver and agents apart, and its
    out-of-range success beside the point."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    from steer_env.io import atomic_savefig

    fig, axes = plt.subplots(1, len(scores), figsize=(5.2 * len(scores), 4.6), squeeze=False)
    colours = {"open-loop": "#8c8c8c", "driver": "#1f77b4", "agent": "#ff7f0e"}
    for ax, data in zip(axes[0], scores, strict=True):
        for label, m, _ in merged_methods(data):
            g = m["splits"]["grid"]
            d = g["median_d_min_m"]
            if d is None:
                continue
            kind = _kind(m)
            ax.errorbar(100 * d, g["iqm"], yerr=[[g["iqm"] - g["ci_low"]],
                                                 [g["ci_high"] - g["iqm"]]],
                        fmt="o", color=colours[kind], capsize=3, ms=6)
            o = m["splits"].get("out_of_range")
            text = label if o is None else f"{label} ({o['success']:.0%} out of range)"
            ax.annotate(text, (100 * d, g["iqm"]), fontsize=8, xytext=(4, 3),
                        textcoords="offset points")
        ax.axhline(1.0, color="k", lw=0.8, ls=":")
        ax.set_title(data["task"], fontsize=12)
        ax.set_xlabel("median clearance d_min [cm]", fontsize=10)
        ax.set_ylabel("IQM score on the grid (Jw_ref / Jw)", fontsize=10)
        ax.set_xscale("log")
        # 1-2-5 labels: matplotlib's minor labels overlap on a short range, none on a long one
        ax.xaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.grid(alpha=0.3)
    handles = [plt.Line2D([], [], marker="o", ls="", color=c, label=k)
               for k, c in colours.items()]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=9, frameon=False)
    fig.suptitle(note, fontsize=8)
    fig.tight_layout(rect=(0, 0.06, 1, 0.96))
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return path


IN_BOX = ("train", "grid", "held_out")


def profile_figure(scores: Sequence[dict[str, Any]], path: Path, note: str = "") -> Path:
    """Performance profiles (rliable): per task, the fraction of a method's runs (cells x
    seeds) scoring above tau, with 95 % bootstrap bands, inside the training box (the train,
    grid and held-out cells) and outside it."""
    import warnings

    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    import numpy as np
    from rliable import library

    from steer_env.io import atomic_savefig

    taus = np.linspace(0.0, 1.5, 61)
    fig, axes = plt.subplots(2, len(scores), figsize=(4.6 * len(scores), 7.4), squeeze=False)
    for j, data in enumerate(scores):
        for i, (title, splits) in enumerate((("inside the box", IN_BOX),
                                             ("out of range", ("out_of_range",)))):
            ax = axes[i, j]
            for k, (label, m, _) in enumerate(merged_methods(data)):
                cells = {s: {(c["freeplay_rad"], c["friction_nm"]) for c in split_cells_of(
                    data, s)} for s in splits}
                want = set().union(*cells.values())
                members = sorted({c["member"] for c in m["cells"]})
                runs = np.array([[c["score"] for c in m["cells"] if c["member"] == b
                                  and (c["freeplay_rad"], c["friction_nm"]) in want]
                                 for b in members], dtype=np.float64)
                if runs.size == 0:
                    continue
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", FutureWarning)
                    prof, ci = library.create_performance_profile(
                        {label: runs}, taus, reps=200 if runs.shape[0] > 1 else 1)
                colour = f"C{k % 10}"
                ax.plot(taus, prof[label], color=colour, lw=1.4, label=label)
                if runs.shape[0] > 1:
                    ax.fill_between(taus, ci[label][0], ci[label][1], color=colour, alpha=0.15,
                                    lw=0)
            ax.set_title(f"{data['task']}: {title}", fontsize=10)
            ax.set_xlabel("score tau (Jw_ref / Jw)", fontsize=9)
            ax.set_ylabel("fraction of runs scoring > tau", fontsize=9)
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6)
    fig.suptitle(note, fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    atomic_savefig(fig, path, dpi=100)
    plt.close(fig)
    return path


def split_cells_of(data: dict[str, Any], split: str) -> list[Any]:
    """The cells of ``split`` for the task of a score.json."""
    from experiments.protocol import split_cells

    return [c._asdict() for c in split_cells(data["track"], split)]


def _kind(m: dict[str, Any]) -> str:
    kinds = {b["kind"] for b in m["members"]}
    if kinds <= {"named"}:
        return "driver" if m["name"] == "driver" else "open-loop"
    return "agent"


def write_leaderboard(out: str | Path = "results", tasks: Sequence[str] = tuple(TASKS),
                      score: bool = True, command: str = "steer-env leaderboard",
                      log: Any = print) -> list[Path]:
    """Score the shipped methods of ``tasks`` (``score``; resumable) and write
    ``leaderboard.md``, ``leaderboard.png`` and ``PROTOCOL.md`` into ``out``."""
    from experiments.score import load_score, parse_methods, run_score, write_outputs

    out = Path(out)
    datas = []
    for name in tasks:
        sdir = out / "scores" / name
        if score:
            methods = parse_methods(shipped_methods(name, out / "agents"), name)
            res = run_score(name, methods, sdir, log=log)
            write_outputs(res, sdir, f"{command} (stage: steer-env score --task {name})")
            log(f"  {name}: {res.computed} units computed, {res.cached} from the cache")
        datas.append(load_score(sdir / "score.json"))
    paths = [atomic_write_text(out / "leaderboard.md", leaderboard_text(datas, command)),
             atomic_write_text(out / "PROTOCOL.md", docs(TRACK_NAMES)),
             score_figure(datas, out / "leaderboard.png", note=f"made by: {command}"),
             profile_figure(datas, out / "leaderboard_profiles.png", note=f"made by: {command}")]
    return paths


def headline_sentences(scores: Sequence[dict[str, Any]]) -> list[str]:
    """The leaderboard's finding per track, in words: the best method on the grid by its IQM
    score (with its interval and clearance), and who finishes the out-of-range frontier."""
    out = []
    for data in scores:
        ranked = best_rows(data, "grid")
        (label, m), rest = ranked[0], ranked[1:]
        g = m["splits"]["grid"]
        o = m["splits"].get("out_of_range")
        text = (f"**{data['task']}**: best on the grid by IQM score **{label}** "
                f"{iqm_text(g)}" + (f" over {g['n_seeds']} seeds" if g["n_seeds"] > 1 else "")
                + f", clearance {100 * (g['median_d_min_m'] or math.nan):.1f} cm")
        if rest:
            r = rest[0][1]["splits"]["grid"]
            text += f"; next {rest[0][0]} {iqm_text(r)}"
        if o is not None:
            best_o = max(((lab, mm["splits"]["out_of_range"]) for lab, mm, _ in
                          merged_methods(data)), key=lambda x: (x[1]["success"], x[1]["iqm"]))
            text += (f". Out of range (the frontier outside the training box, "
                     f"{o['n_cells']} cells): {label} finishes {o['success']:.0%} "
                     f"({o['margin_success']:.0%} with margin)")
            text += ", the most of any method" if best_o[0] == label else \
                f"; the most, {best_o[0]}, {best_o[1]['success']:.0%}"
        out.append(text + ".")
    return out


__all__ = [
    "TERMS",
    "axis_effects",
    "axis_table",
    "best_rows",
    "headline_sentences",
    "jw_text",
    "leaderboard_text",
    "merged_methods",
    "profile_figure",
    "shipped_methods",
    "terms_table",
    "track_tables",
    "write_leaderboard",
]
