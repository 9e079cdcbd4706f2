"""The writer of ``results/README.md`` (``steer-env reproduce``): the headline finding in words,
the headline figure and the comparison table, then links to the detailed results.

Every number and every conclusion comes from ``experiments.headline``'s summaries: the sentences
are templates filled from them, and which template is used (e.g. whether closed-loop control
removes the open-loop optimum's sensitivity, or only partly) is chosen by the numbers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from experiments.headline import NOMINAL, ROBUST, Finding, TrackSummary
from experiments.tables import fmt_cm, fmt_jw, fmt_score
from steer_env.io import atomic_savefig
from steer_env.quantities import Cell

KIND_LABEL = {"open-loop": "open-loop", "driver": "closed-loop (driver)",
              "agent": "closed-loop (RL agent)"}
KIND_COLOUR = {"open-loop": "#8c8c8c", "driver": "#1f77b4", "agent": "#ff7f0e"}




def _cells_text(cells: Sequence[Cell]) -> str:
    return ", ".join(f"({c.freeplay_rad:g} rad, {c.friction_nm:g} Nm)" for c in cells)


def _and(items: Sequence[str]) -> str:
    items = list(items)
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


def _speed(t: TrackSummary) -> str:
    return "/".join(f"{s:g}" for s in t.speed_kmh) + " km/h"


# --- the words ------------------------------------------------------------------------------------
def track_sentence(t: TrackSummary) -> str:
    """One track's finding: cells finished by closed-loop control where the nominal open-loop
    optimum finishes how many, and their scores against the best open-loop signal per cell."""
    n = t.n_cells
    nom = t.get(NOMINAL)
    closed = t.closed_loop
    head = f"**{t.track}** ({_speed(t)}, {n} cells)"
    if not closed:
        part = "no closed-loop controller ran"
    else:
        part = ("closed-loop control finishes "
                + _and([f"{c.finished} ({c.controller})" for c in closed]) + f" of {n} cells")
    if nom is not None:
        part += f" where the nominal open-loop optimum finishes {nom.finished}"
        fails = t.nominal_fails or []
        if fails and closed:
            part += (f"; of the {len(fails)} cells it breaks on, "
                     + _and([f"{c.controller} finishes {c.finished_where_nominal_fails}"
                             for c in closed]))
    cost = [c for c in closed if c.score_iqm is not None]
    if cost:
        part += ("; IQM scores " + _and([f"{fmt_score(c.score_iqm)} ({c.controller}, "
                                          f"d_min {fmt_cm(c.median_d_min_m)} cm)"
                                          for c in cost]))
    return f"{head}: {part}."


KIND_WORDS = {"driver": "the driver", "agent": "the RL agents"}


def finding_sentences(f: Finding) -> list[str]:
    """The cross-track answer (see ``experiments.headline.Finding``), one sentence per point."""
    out: list[str] = []
    fp = ("all of them with freeplay > 0" if f.nominal_fails_with_freeplay == f.nominal_fails
          else f"{f.nominal_fails_with_freeplay} of them with freeplay > 0")
    what = "freeplay sensitivity" if f.nominal_fails_with_freeplay == f.nominal_fails \
        else "sensitivity to freeplay and friction"
    where = f"the nominal open-loop optimum breaks on {f.nominal_fails} of the {f.n_cells} " \
            f"cells ({fp})"
    kinds = [f"{KIND_WORDS[k]} {a} of {b}" for k in f.kinds_present()
             for a, b in [f.kind_where_fails(k)]]
    per = _and(kinds) + (" (each agent counted on its own track's cells)"
                         if "agent" in f.kinds_present() else "")
    if f.verdict == "yes":
        out.append(f"Closed-loop control removes the open-loop optimum's {what} on this grid: "
                   f"{where}, and every closed-loop controller finishes all of them: {per}.")
    elif f.verdict in ("partly", "no"):
        done = sum(f.kind_where_fails(k)[0] for k in f.kinds_present())
        of = sum(f.kind_where_fails(k)[1] for k in f.kinds_present())
        amount = "does not remove" if f.verdict == "no" else (
            "removes most of" if 2 * done >= of else "removes part of")
        short = _and([f"{c} {k} of {m} on {t}" for t, c, k, m in f.incomplete()])
        out.append(f"Closed-loop control {amount} the open-loop optimum's {what}: {where}; of "
                   f"these, {per}; cells finished by some closed-loop controller: "
                   f"{f.closed_any_finish} of {f.nominal_fails}, by every one: "
                   f"{f.closed_all_finish} of {f.nominal_fails} (short of all: {short}).")
    else:
        why = ("the nominal open-loop optimum finishes every cell" if f.nominal_fails == 0
               and f.nominal_finished else "the sweep lacks the nominal optimum or a "
               "closed-loop controller")
        out.append(f"This grid does not test whether closed-loop control removes the "
                   f"open-loop optimum's sensitivity: {why}.")
    if f.closed_cells_total:
        out.append(f"Over all tracks the closed-loop controllers finish "
                   f"{f.closed_finished_total} of their {f.closed_cells_total} cell runs; the "
                   f"nominal open-loop optimum {f.nominal_finished} of {f.n_cells}.")
    if f.score_range() is not None:
        parts = []
        for k in ("driver", "agent"):
            rng = f.score_range(k)
            if rng is None:
                continue
            span = fmt_score(rng[0]) if rng[0] == rng[1] else \
                f"{fmt_score(rng[0])} to {fmt_score(rng[1])}"
            who = "the driver" if k == "driver" else "the RL agents"
            parts.append(f"{who} {span}")
        text = (f"The cost is in Jw: the IQM score over the grid (Jw_ref / Jw, 0 where "
                f"infeasible; 1 = the best open-loop signal found for each cell) is "
                f"{_and(parts)} (median over the closed-loop controllers "
                f"{fmt_score(f.score_median)})")
        better = [f"{c} on {t} ({fmt_score(r)})" for t, c, _, r in f.closed_scores if r > 1.0]
        text += (f"; above 1, i.e. better than the best open-loop signal: {_and(better)}."
                 if better else "; none is above 1 (better than the best open-loop signal).")
        out.append(text)
    robust = _robust_sentence(f)
    if robust:
        out.append(robust)
    return out


def _robust_sentence(f: Finding) -> str:
    """What the robust open-loop signals finish where the nominal optimum breaks."""
    names = [n for n in ROBUST if any(c == n for _, c, *_ in f.where_fails)]
    if not names or not f.nominal_fails:
        return ""
    parts = []
    for n in names:
        k, m = f.controller_where_fails(n)
        by_track = [f"{a} of {b} on {t}" for t, c, _, a, b in f.where_fails if c == n]
        parts.append(f"{n} {k} of {m}" + (f" ({', '.join(by_track)})" if len(by_track) > 1
                                          else ""))
    got = [f.controller_where_fails(n) for n in names]
    if all(k == m for k, m in got):
        tail = ("so one open-loop signal tuned to the whole grid recovers them too: the "
                "nominal optimum breaks because it is tuned to one model")
    elif all(k == 0 for k, _ in got):
        tail = "so one open-loop signal tuned to the whole grid recovers none of them"
    else:
        full = [t for t in dict.fromkeys(r[0] for r in f.where_fails)
                if all(a == b for tt, c, _, a, b in f.where_fails if tt == t and c in names)]
        tail = ("so one open-loop signal tuned to the whole grid recovers some of them"
                + (f" (all on {_and(full)})" if full else "") + ", not all")
    return (f"Open-loop but tuned to the whole grid, the robust signals (one two-pulse signal "
            f"for the worst / the mean Jw over the grid) finish, of the {f.nominal_fails} cells "
            f"where the nominal optimum breaks: {_and(parts)}; {tail}.")


# --- tables ---------------------------------------------------------------------------------------
def comparison_table(tracks: Sequence[TrackSummary], labels: Mapping[str, str] | None = None
                     ) -> str:
    """The 3x3 table: per track and controller, cells finished, finished where the nominal
    optimum breaks, the medians of Jw, d_min and a_ymax over the finished cells, the worst Jw
    and the IQM score."""
    labels = dict(labels or {})
    lines = ["| track | controller | kind | cells finished | finished where the nominal "
             "optimum breaks | median Jw (finished cells) | median d_min [cm] | median a_ymax "
             "[m/s^2] | worst Jw | IQM score |", "|---|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for t in tracks:
        n_fail = None if t.nominal_fails is None else len(t.nominal_fails)
        for c in t.controllers:
            name = c.controller if c.controller not in labels else \
                f"{c.controller} ({labels[c.controller]})"
            where = "-" if not n_fail or c.controller == NOMINAL else \
                f"{c.finished_where_nominal_fails} of {n_fail}"
            ay = "-" if c.median_a_y_max_mps2 is None else f"{c.median_a_y_max_mps2:.2f}"
            lines.append(f"| {t.track} | {name} | {KIND_LABEL[c.kind]} | {c.finished} of "
                         f"{c.n_cells} | {where} | {fmt_jw(c.median_jw)} | "
                         f"{fmt_cm(c.median_d_min_m)} | {ay} | {fmt_jw(c.worst_jw)} | "
                         f"{fmt_score(c.score_iqm)} |")
    return "\n".join(lines) + "\n"


def breaks_table(t: TrackSummary) -> str:
    """The cells where the nominal optimum breaks, and who finishes each (✓ / ✗)."""
    fails = t.nominal_fails or []
    if not fails:
        return ""
    others = [c for c in t.controllers if c.controller != NOMINAL]
    lines = ["| freeplay [rad] | friction [Nm] | " + " | ".join(c.controller for c in others)
             + " |", "|---:|---:|" + "---|" * len(others)]
    for cell in fails:
        marks = ["✓" if cell in c.finished_cells else "✗" for c in others]
        lines.append(f"| {cell[2]:g} | {cell[3]:g} | " + " | ".join(marks) + " |")
    return "\n".join(lines) + "\n"


# --- the figure -----------------------------------------------------------------------------------
def headline_figure(tracks: Sequence[TrackSummary], path: str | Path, note: str = "") -> Path:
    """Per track (columns): cells finished per controller (top) and its IQM score against its
    median clearance (bottom: score against clearance), coloured by kind."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    n = len(tracks)
    height = 1.6 + 0.32 * max(len(t.controllers) for t in tracks)
    fig, axes = plt.subplots(2, n, figsize=(max(4.3 * n + 0.6, 6.4), 2 * height),
                             squeeze=False)
    for k, t in enumerate(tracks):
        names = [c.controller for c in t.controllers]
        y = list(range(len(names)))[::-1]
        colours = [KIND_COLOUR[c.kind] for c in t.controllers]
        ax = axes[0, k]
        ax.barh(y, [c.finished for c in t.controllers], color=colours)
        nom = t.get(NOMINAL)
        if nom is not None:
            ax.axvline(nom.finished, color="k", ls=":", lw=1)
        ax.set_xlim(0, t.n_cells * 1.18)
        for yi, c in zip(y, t.controllers, strict=True):
            ax.text(c.finished + 0.1, yi, f"{c.finished}/{c.n_cells}", va="center", fontsize=7)
        ax.set_yticks(y, names, fontsize=7)
        ax.set_xlabel(f"cells finished (of {t.n_cells}; dotted: nominal optimum)", fontsize=8)
        ax.set_title(f"{t.track}, {_speed(t)}", fontsize=10)
        ax = axes[1, k]
        for c, colour in zip(t.controllers, colours, strict=True):
            if c.score_iqm is None or c.median_d_min_m is None:
                continue
            ax.plot(100 * c.median_d_min_m, c.score_iqm, "o", color=colour, ms=6)
            ax.annotate(c.controller, (100 * c.median_d_min_m, c.score_iqm), fontsize=6,
                        xytext=(3, 2), textcoords="offset points")
        ax.axhline(1.0, color="k", ls=":", lw=1)
        ax.set_xscale("log")
        ax.set_xlabel("median clearance d_min [cm] (finished cells)", fontsize=8)
        ax.set_ylabel("IQM score (Jw_ref / Jw)", fontsize=8)
        ax.grid(alpha=0.3)
    handles = [Patch(color=KIND_COLOUR[k], label=KIND_LABEL[k]) for k in KIND_COLOUR]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle("Open-loop vs closed-loop control over the freeplay x friction grid",
                 fontsize=11 if n > 1 else 9)
    if note:
        fig.text(0.99, 0.005, note, ha="right", va="bottom", fontsize=6, color="0.4")
    fig.tight_layout(rect=(0, 0.05, 1, 0.96))
    p = atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return p


# --- the README -----------------------------------------------------------------------------------
def readme_text(tracks: Sequence[TrackSummary], fnd: Finding, *, links: Mapping[str, str],
                figure: str, command: str, provenance: Mapping[str, Any],
                walls: Mapping[str, float], labels: Mapping[str, str] | None = None,
                notes: Sequence[str] = (), leaderboard: Sequence[str] = ()) -> str:
    """``results/README.md``: headline (finding, figure, table) first, then where the nominal
    optimum breaks, then links (``links``: title -> relative path) and how it was made."""
    grid = ", ".join(f"{t.track} freeplay {t.freeplay_rad} rad x friction {t.friction_nm} Nm"
                     for t in tracks)
    lines = ["# Results: which controllers stay feasible where the open-loop optimum breaks",
             "",
             f"Written by `{command}` (commit `{provenance.get('commit', '?')}`, "
             f"{provenance.get('created_utc', '?')}). Every number below is read from the "
             "`grid.json` files linked at the end and every sentence is generated from them "
             "(`experiments/headline.py` computes, `experiments/results_readme.py` writes).", ""]
    if leaderboard:
        lines += ["## Leaderboard", "",
                  "From [the leaderboard](leaderboard.md) (every shipped method on the four "
                  "splits of [the protocol](PROTOCOL.md); scores Jw_ref / Jw against the best "
                  "open-loop signal found on each cell):", ""]
        lines += [f"- {s}" for s in leaderboard] + [""]
    lines += ["## Headline: the paper's 3x3 grid", ""]
    lines += [f"- {s}" for s in finding_sentences(fnd)]
    lines += [f"- {track_sentence(t)}" for t in tracks]
    lines += ["", f"![headline]({figure})", "",
              "Finished: every episode of the cell succeeds (no gate or road edge touched, "
              "a_y <= 4 m/s^2). Jw: the paper's criterion (∞ = infeasible); the score, its "
              "IQM over the grid's cells and the medians are the protocol's "
              "([PROTOCOL.md](PROTOCOL.md)): score = Jw_ref / Jw, 0 where infeasible, "
              "Jw_ref per track from " + "; ".join(f"{t.track}: {t.reference}" for t in tracks)
              + ". One seed per agent here; the leaderboard has every seed.", "",
              comparison_table(tracks, labels),
              f"Grids: {grid}; one episode per cell (all controllers here are deterministic).",
              ""]
    if notes:
        lines += [f"Note: {n}" for n in notes] + [""]
    lines += ["## Where the nominal open-loop optimum breaks", ""]
    for t in tracks:
        fails = t.nominal_fails
        if fails is None:
            lines += [f"{t.track}: the nominal optimum did not run.", ""]
        elif not fails:
            lines += [f"{t.track}: the nominal optimum finishes every cell.", ""]
        else:
            lines += [f"{t.track}: {len(fails)} cells ({_cells_text(fails)}); ✓ = finished:",
                      "", breaks_table(t)]
    lines += ["## Detailed results", ""]
    lines += [f"- [{title}]({path})" for title, path in links.items()]
    lines += ["", "## How this was made", "",
              f"`{command}`: the paper reproduction (`steer-env reproduce-paper`, cached), then "
              "`steer-env grid` per track with the controllers above, then this page. Stage "
              "wall times [s]: " + ", ".join(f"{k} {v:.1f}" for k, v in walls.items()) + ".",
              ""]
    versions = provenance.get("versions")
    if isinstance(versions, Mapping):
        lines += ["Versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()) + ".", ""]
    return "\n".join(lines)


__all__ = [
    "breaks_table",
    "comparison_table",
    "finding_sentences",
    "fmt_cm",
    "fmt_jw",
    "fmt_score",
    "headline_figure",
    "readme_text",
    "track_sentence",
]
