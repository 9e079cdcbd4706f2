"""``results/leaderboard.md``: per track, one row per shipped method, from the scorecards
``results/scores/<track>/score.json`` (``steer-env score``, ``experiments.score``).

What is shipped (``shipped_methods``): the named controllers that do not learn
(``baselines.named.DEFAULT_CONTROLLERS``) and every trained method of ``agents.shipped.RUNS``
on the track's current ids (``SHIPPED_VERSION``), its seeds grouped (name less ``_s<seed>``);
runs of older versions stay in ``results/agents`` as history. Two methods whose every unit
outcome is the same are shown as one row, with the reason.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from experiments.protocol import MARGIN_M, SPLIT_TEXT, SPLITS, docs
from steer_env.io import atomic_write_text
from steer_env.provenance import provenance
from steer_env.tracks import TRACK_NAMES

SHIPPED_VERSION = "v2"
AGENTS_DIR = Path(__file__).resolve().parents[1] / "results" / "agents"


def shipped_methods(track: str, agents_dir: Path = AGENTS_DIR) -> list[str]:
    """The method specs of ``steer-env score`` for what is shipped on ``track``."""
    from agents.shipped import RUNS
    from baselines.named import DEFAULT_CONTROLLERS
    from steer_env.envs.registry import ENV_IDS

    groups: dict[str, list[str]] = {}
    for r in RUNS:
        if ENV_IDS.get(r.env_id) != track or not r.env_id.endswith(f"-{SHIPPED_VERSION}"):
            continue
        run = agents_dir / r.name
        if (run / "train.json").is_file():
            groups.setdefault(r.method, []).append(str(run))
    return [*DEFAULT_CONTROLLERS, *(f"{m}={','.join(runs)}" for m, runs in groups.items())]


def _pct(v: float) -> str:
    return f"{100 * v:.0f}%"


def _same(a: dict[str, Any], b: dict[str, Any]) -> bool:
    key = ("freeplay_rad", "friction_nm", "success", "jw", "d_min_m")
    return len(a["cells"]) == len(b["cells"]) and all(
        all(x[k] == y[k] for k in key) for x, y in zip(a["cells"], b["cells"], strict=True))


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


def track_tables(data: dict[str, Any]) -> list[str]:
    """The two tables of one track: success per split with training facts, scores per split."""
    splits = [s for s in SPLITS if s in data["protocol"]["splits"]]
    lines = [f"## {data['track']}", "",
             "Success / margin success (>= "
             f"{100 * MARGIN_M:g} cm of clearance) per split; clearance = median d_min over "
             "the feasible runs of all splits; training: env steps, wall time [s] and steps/s "
             "of the runs (the machines they name), their commits.", "",
             "| method | seeds | " + " | ".join(splits) + " | median d_min [cm] | steps | "
             "wall [s] | steps/s | commit |",
             "|---|---:|" + "---:|" * len(splits) + "---:|---:|---:|---:|---|"]
    rows = merged_methods(data)
    for label, m, _ in rows:
        a = m["splits"]
        cells = [f"{_pct(a[s]['success'])} / {_pct(a[s]['margin_success'])}" for s in splits]
        d = [c["d_min_m"] for c in m["cells"] if c["success"] == 1.0 and c["d_min_m"]]
        dmed = f"{100 * sorted(d)[len(d) // 2]:.1f}" if d else "-"
        steps, wall, sps, commit = _training(m)
        lines.append(f"| {label} | {a[splits[0]]['n_seeds']} | " + " | ".join(cells)
                     + f" | {dmed} | {steps} | {wall} | {sps} | {commit} |")
    lines += ["", "IQM of the normalised score Jw_ref / Jw (0 when infeasible) over cells x "
              "seeds, [95 % stratified bootstrap interval]; median Jw of the feasible runs:", "",
              "| method | " + " | ".join(splits) + " |", "|---|" + "---|" * len(splits)]
    for label, m, _ in rows:
        a = m["splits"]
        cells = []
        for s in splits:
            jw = a[s]["median_jw"]
            cells.append(f"{a[s]['iqm']:.3f} [{a[s]['ci_low']:.3f}, {a[s]['ci_high']:.3f}]; "
                         f"Jw {'-' if jw is None else f'{jw:.4g}'}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    notes = [n for _, _, n in rows if n]
    if notes:
        lines += ["", "Shown as one row: " + "; ".join(notes) + " (no single signal is "
                  "feasible on all nine models of the grid, so both robust objectives fall "
                  "back to the same ranking: fewest infeasible models, then the geometric "
                  "mean of the misses)."]
    return [*lines, ""]


def leaderboard_text(scores: Sequence[dict[str, Any]], command: str) -> str:
    prov = provenance(command, 0)
    lines = ["# Leaderboard", "",
             f"Written by `{command}` (commit `{prov['commit']}`, {prov['created_utc']}) from "
             "`results/scores/<track>/score.json` (`steer-env score`); the protocol, its "
             "splits and metrics: `PROTOCOL.md`. Splits: "
             + "; ".join(f"**{s}** {SPLIT_TEXT[s]}" for s in SPLITS) + ".", "",
             "![score against clearance](leaderboard.png)", ""]
    for data in scores:
        lines += track_tables(data)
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
        ax.set_title(data["track"], fontsize=12)
        ax.set_xlabel("median clearance d_min [cm]", fontsize=10)
        ax.set_ylabel("IQM score on the grid (Jw_ref / Jw)", fontsize=10)
        ax.set_xscale("log")
        ax.grid(alpha=0.3)
    handles = [plt.Line2D([], [], marker="o", ls="", color=c, label=k)
               for k, c in colours.items()]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=9, frameon=False)
    fig.suptitle(note, fontsize=8)
    fig.tight_layout(rect=(0, 0.06, 1, 0.96))
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return path


def _kind(m: dict[str, Any]) -> str:
    kinds = {b["kind"] for b in m["members"]}
    if kinds <= {"named"}:
        return "driver" if m["name"] == "driver" else "open-loop"
    return "agent"


def write_leaderboard(out: str | Path = "results", tracks: Sequence[str] = TRACK_NAMES,
                      score: bool = True, command: str = "steer-env leaderboard",
                      log: Any = print) -> list[Path]:
    """Score the shipped methods of ``tracks`` (``score``; resumable) and write
    ``leaderboard.md`` and ``PROTOCOL.md`` into ``out``."""
    from experiments.score import load_score, parse_methods, run_score, write_outputs

    out = Path(out)
    datas = []
    for track in tracks:
        sdir = out / "scores" / track
        if score:
            methods = parse_methods(shipped_methods(track, out / "agents"), track)
            res = run_score(track, methods, sdir, log=log)
            write_outputs(res, sdir, f"{command} (stage: steer-env score --track {track})")
            log(f"  {track}: {res.computed} units computed, {res.cached} from the cache")
        datas.append(load_score(sdir / "score.json"))
    paths = [atomic_write_text(out / "leaderboard.md", leaderboard_text(datas, command)),
             atomic_write_text(out / "PROTOCOL.md", docs(tracks)),
             score_figure(datas, out / "leaderboard.png", note=f"made by: {command}")]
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
        text = (f"**{data['track']}**: best on the grid by IQM score **{label}** "
                f"{g['iqm']:.3f} [{g['ci_low']:.3f}, {g['ci_high']:.3f}] over {g['n_seeds']} "
                f"seed(s), clearance {100 * (g['median_d_min_m'] or math.nan):.1f} cm")
        if rest:
            r = rest[0][1]["splits"]["grid"]
            text += f"; next {rest[0][0]} {r['iqm']:.3f} [{r['ci_low']:.3f}, {r['ci_high']:.3f}]"
        if o is not None:
            best_o = max(((lab, mm["splits"]["out_of_range"]) for lab, mm, _ in
                          merged_methods(data)), key=lambda x: (x[1]["success"], x[1]["iqm"]))
            text += (f". Out of range (the frontier outside the training box, "
                     f"{o['n_cells']} cells): {label} finishes {o['success']:.0%} "
                     f"({o['margin_success']:.0%} with margin); the most, "
                     f"{best_o[0]}, {best_o[1]['success']:.0%}")
        out.append(text + ".")
    return out


__all__ = ["SHIPPED_VERSION", "best_rows", "headline_sentences", "leaderboard_text",
           "merged_methods", "shipped_methods", "track_tables", "write_leaderboard"]
