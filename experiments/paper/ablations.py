"""The Fig. 12 protocol on variants (``experiments.paper.variants``), each in its own folder, and
the comparison of their tables with the paper's and the default reproduction's.

``run_variants`` runs each variant's full protocol (both manoeuvres, resumable: every variant's
stages are checkpointed in its folder's ``cache``) and writes its tables there
(``experiments.paper.report.write_fig12``); ``comparison`` reads the written tables back
(``experiments.paper.summary``) and computes, per variant and manoeuvre, the statistics of
``experiments.paper.fidelity`` and the verdict on whether the variant moves the tables toward
the paper's pattern; ``comparison_markdown`` is the page.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from experiments.paper.cells import MANOEUVRES, fmt_jw
from experiments.paper.fidelity import (
    AGREEMENT_STEP,
    PROPERTIES,
    Standing,
    TableStats,
    agreement,
    properties,
    standing,
    table_stats,
    verdict,
)
from experiments.paper.protocol import run_fig12
from experiments.paper.reference import paper_table
from experiments.paper.report import short_commit, write_fig12
from experiments.paper.summary import Fig12Summary, load_fig12
from experiments.paper.variants import DEFAULT, Variant


def variant_dir(out: str | Path, group: str, variant: Variant) -> Path:
    """Where a variant's tables and cache go: ``out/<group>/<name>``."""
    return Path(out) / group / variant.name


def run_variants(variants: Sequence[Variant], out: str | Path, group: str, *,
                 manoeuvres: Sequence[str] = tuple(MANOEUVRES), seed: int = 0,
                 progress: bool = False, force: bool = False, command: str,
                 log: Callable[[str], None] = print, **protocol: Any) -> dict[str, float]:
    """The Fig. 12 protocol of every variant into ``variant_dir(out, group, v)`` (tables and
    JSON, no figures; ``protocol``: budgets for ``run_fig12``, for tests); returns the wall
    time [s] of this invocation by variant."""
    walls: dict[str, float] = {}
    for v in variants:
        t0 = time.perf_counter()
        folder = variant_dir(out, group, v)
        for m in manoeuvres:
            res = run_fig12(m, folder, seed=seed, progress=progress, force=force,
                            log=lambda s, name=v.name: log(f"{name}: {s}"), variant=v,
                            **protocol)
            write_fig12(res, folder, command, plots=False)
        walls[v.name] = time.perf_counter() - t0
        log(f"{group}/{v.name}: {walls[v.name]:.1f} s")
    return walls


@dataclass(frozen=True)
class Row:
    """One table set of the comparison: its name and hypothesis, the folder it was read from
    (None: the paper's), per manoeuvre its statistics, agreement with the paper's feasibility
    (of 81), the nominal optimum's A1 and its unit, and the compute time [s]."""

    name: str
    hypothesis: str
    folder: Path | None
    stats: dict[str, TableStats]
    agreement: dict[str, int]
    nominal_a1: dict[str, float]
    unit: str
    compute_wall_s: float

    @property
    def standing(self) -> Standing:
        return standing(self.stats, self.agreement)


def paper_row() -> Row:
    """The paper's own tables as a row."""
    tables = {m: paper_table(m).jw for m in MANOEUVRES}
    return Row("paper", "the paper's Fig. 12 (its own car and 12-DOF model)", None,
               {m: table_stats(t) for m, t in tables.items()},
               {m: agreement(t, t) for m, t in tables.items()}, {}, "rad", math.nan)


def read_row(folder: str | Path, variant: Variant) -> Row | None:
    """A variant's row from its written tables (None unless both manoeuvres are there)."""
    sums: dict[str, Fig12Summary] = {}
    for m in MANOEUVRES:
        s = load_fig12(folder, m)
        if s is None:
            return None
        sums[m] = s
    return Row(variant.name, variant.hypothesis, Path(folder),
               {m: table_stats(s.jw) for m, s in sums.items()},
               {m: agreement(s.jw, paper_table(m).jw) for m, s in sums.items()},
               {m: s.amplitudes()[0] for m, s in sums.items()},
               next(iter(sums.values())).amplitude_unit,
               sum(s.compute_wall_s for s in sums.values()))


@dataclass(frozen=True)
class Comparison:
    """The paper's row, the default reproduction's, the variants' that were computed (in
    order) with their verdicts against the default, and the variants not yet computed."""

    paper: Row
    default: Row
    rows: list[Row]
    verdicts: dict[str, str]
    missing: list[str]


def comparison(out: str | Path, group: str, variants: Sequence[Variant],
               default_folder: str | Path | None = None) -> Comparison | None:
    """The comparison of the variants' written tables (``out/<group>/<name>``) with the
    default reproduction's (``default_folder``, default ``out``) and the paper's; None when
    the default's tables are not there."""
    base = read_row(Path(default_folder or out), DEFAULT)
    if base is None:
        return None
    rows, missing = [], []
    for v in variants:
        r = read_row(variant_dir(out, group, v), v)
        if r is None:
            missing.append(v.name)
        else:
            rows.append(r)
    return Comparison(paper_row(), base, rows,
                      {r.name: verdict(r.standing, base.standing) for r in rows}, missing)


# --- the page ----------------------------------------------------------------------------------
def _pct(v: float) -> str:
    if math.isnan(v):
        return "n/a"
    return "∞" if math.isinf(v) else f"{100 * v:+.2f} %"


def _ratio(v: float) -> str:
    return "n/a" if math.isnan(v) else ("∞" if math.isinf(v) else f"{v:.3f}")


def stats_cells(s: TableStats) -> list[str]:
    """One table's statistics as the comparison's cells (``STATS_HEADER``)."""
    return [f"{s.nominal_feasible_others}", _pct(s.worst_penalty),
            " / ".join(fmt_jw(v) for v in s.own_by_freeplay), _ratio(s.growth_freeplay),
            " / ".join(fmt_jw(v) for v in s.own_by_friction), _ratio(s.growth_friction),
            f"{s.flips_freeplay} / {s.flips_friction}", f"{s.feasible}"]


STATS_HEADER = ["No 1 feasible on the other 8", "No 1's worst penalty vs own optima",
                "own optima by freeplay (friction 0)", "growth with freeplay",
                "own optima by friction (freeplay 0)", "growth with friction",
                "flips freeplay / friction (of 54 each)", "feasible cells (of 81)"]


def _row_cells(row: Row, m: str) -> list[str]:
    s = row.stats[m]
    props = properties(s, m)
    return [*stats_cells(s), f"{row.agreement[m]}",
            f"{sum(props.values())} ({''.join('y' if v else '-' for v in props.values())})"]


def comparison_markdown(cmp: Comparison, title: str, command: str,
                        intro: Sequence[str] = ()) -> str:
    """The comparison page: per manoeuvre one table (the paper, the default, the variants),
    then the standings and verdicts."""
    names = " / ".join(PROPERTIES)
    lines = [f"# {title}", "",
             f"Made by `{command}` (commit {short_commit()}). Every number is computed from "
             "the tables named in each row (`fig12_<manoeuvre>.json` in the folder given below) "
             "and from the paper's Fig. 12 (`experiments/paper/data/fig12_paper.json`).", "",
             *intro, *([""] if intro else []),
             "Properties of the paper's pattern (`experiments.paper.fidelity.PROPERTIES`), in "
             f"this order ({names}):", ""]
    lines += [f"- `{k}`: {v}." for k, v in PROPERTIES.items()]
    lines += ["", "No 1's penalty on model m: Jw(No 1 on m) / Jw(No m on m) - 1. Growth: own "
              "optimum at the largest level over that at zero, geometric mean over the other "
              "parameter's levels. Agreement: cells whose feasibility is the paper's.", ""]
    head = ["table", *STATS_HEADER, "agreement with the paper (of 81)",
            f"properties held (of {len(PROPERTIES)})"]
    for m in MANOEUVRES:
        lines += [f"## {m}", "", "| " + " | ".join(head) + " |",
                  "|---|" + "---:|" * (len(head) - 1)]
        for r in [cmp.paper, cmp.default, *cmp.rows]:
            lines.append(f"| {r.name} | " + " | ".join(_row_cells(r, m)) + " |")
        lines.append("")
    base = cmp.default.standing
    n = base.n_properties
    lines += ["## Verdicts", "",
              f"Against the default: more properties held (of {n}, both manoeuvres) without "
              f"losing {AGREEMENT_STEP} cells (of 162) agreeing with the paper's feasibility, "
              f"or as many properties and at least {AGREEMENT_STEP} more agreeing cells, is "
              "'toward' the paper's pattern; the reverse 'away'; else 'no clear change'.", "",
              f"| table | hypothesis | properties held (of {n}) | agreement (of 162) | "
              "nominal A1 avoiding / overtaking | verdict | compute time [s] | folder |",
              "|---|---|---:|---:|---|---|---:|---|"]
    for r in [cmp.paper, cmp.default, *cmp.rows]:
        st = r.standing
        a1 = (" / ".join(f"{r.nominal_a1[m]:.3f}" for m in MANOEUVRES) + f" {r.unit}"
              if r.nominal_a1 else "-")
        verdict_text = cmp.verdicts.get(r.name, "-")
        if st.reproduces:
            verdict_text += " (reproduces the pattern)"
        wall = "-" if math.isnan(r.compute_wall_s) else f"{r.compute_wall_s:.0f}"
        folder = "-" if r.folder is None else f"`{r.folder.as_posix()}`"
        lines.append(f"| {r.name} | {r.hypothesis} | {st.held} | {st.agreement} | {a1} | "
                     f"{verdict_text} | {wall} | {folder} |")
    if cmp.missing:
        lines += ["", "Not computed yet: " + ", ".join(cmp.missing) + "."]
    lines.append("")
    return "\n".join(lines)


def _finite(v: Any) -> Any:
    """A statistic for strict JSON: an infinite or NaN float (or one in a tuple) as text."""
    if isinstance(v, tuple):
        return [_finite(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return v


def comparison_json(cmp: Comparison, command: str) -> dict[str, Any]:
    """The comparison's numbers (JSON)."""
    from steer_env.provenance import provenance

    def row(r: Row) -> dict[str, Any]:
        return {"name": r.name, "hypothesis": r.hypothesis,
                "folder": None if r.folder is None else r.folder.as_posix(),
                "standing": {"held": r.standing.held, "agreement": r.standing.agreement,
                             "reproduces": r.standing.reproduces},
                "verdict": cmp.verdicts.get(r.name),
                "manoeuvres": {m: {**{k: _finite(v) for k, v in r.stats[m].__dict__.items()},
                                   "properties": properties(r.stats[m], m),
                                   "agreement": r.agreement[m]} for m in MANOEUVRES}}

    return {"provenance": provenance(command, 0), "paper": row(cmp.paper),
            "default": row(cmp.default), "rows": [row(r) for r in cmp.rows],
            "missing": cmp.missing}


def write_comparison(out: str | Path, group: str, variants: Sequence[Variant], title: str,
                     command: str, intro: Sequence[str] = ()) -> list[Path]:
    """``out/<group>.md`` and ``.json``: the comparison of the variants' tables ([] when the
    default reproduction's tables are not in ``out``)."""
    from steer_env.io import atomic_write_json, atomic_write_text

    cmp = comparison(out, group, variants)
    if cmp is None:
        return []
    out = Path(out)
    return [atomic_write_text(out / f"{group}.md", comparison_markdown(cmp, title, command,
                                                                       intro)),
            atomic_write_json(out / f"{group}.json", comparison_json(cmp, command))]


__all__ = ["STATS_HEADER", "Comparison", "Row", "comparison", "comparison_json",
           "comparison_markdown", "paper_row", "read_row", "run_variants", "stats_cells",
           "variant_dir", "write_comparison"]
