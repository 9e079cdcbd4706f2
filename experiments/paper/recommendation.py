"""The paper's recommendation tested: 'because of robustness it is recommended to made
optimization on the model having zero value freeplay parameter' (its conclusion).

Which single open-loop signal is the most robust across the 3 x 3 grid? Candidates: the nine
Fig. 12 optima (No 1-3 optimised at zero freeplay, the paper's advice; No 7-9 at the largest
freeplay) and the two robust signals of ``baselines.robust`` (one signal optimised for the
worst and for the mean Jw over the nine models, screened from the nine optima), on the default
car and on the preset (``experiments.paper.preset``). One ranking (``robustness_key``): the
most models feasible, then the lowest mean over those models of Jw / the model's own optimum.
The robust signals are cached in ``OUT/recommendation/<car>/`` (keyed by their settings).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.evaluation import model_dict
from baselines.robust import OBJECTIVES, ROBUST_CONFIG, optimise_robust
from baselines.sinusoid import TwoPulse
from experiments.paper.cells import MANOEUVRES, fmt_jw, grid_cells
from experiments.paper.checkpoint import read_json_object, settings_key
from experiments.paper.report import short_commit
from experiments.paper.summary import Fig12Summary, load_fig12
from experiments.paper.variants import Variant
from steer_env.io import atomic_write_json
from steer_env.provenance import provenance
from steer_env.quantities import FREEPLAY, FRICTION

ADVICE = (1, 2, 3)  # the Fig. 12 optima the paper recommends: zero freeplay


@dataclass(frozen=True)
class Candidate:
    """One signal on the nine models: its name, what it was optimised for, Jw per model (inf
    where infeasible) and the models' own optima."""

    name: str
    origin: str
    jw: NDArray[np.float64]
    own: NDArray[np.float64]

    @property
    def feasible(self) -> int:
        return int(np.isfinite(self.jw).sum())

    @property
    def ratios(self) -> NDArray[np.float64]:
        """Jw / own optimum on each model (inf where infeasible)."""
        return self.jw / self.own

    @property
    def mean_ratio(self) -> float:
        """The mean of Jw / own optimum over the models it is feasible on (inf on none)."""
        r = self.ratios[np.isfinite(self.jw)]
        return float(np.mean(r)) if r.size else math.inf


def robustness_key(c: Candidate) -> tuple[int, float]:
    """Most robust first: the most models feasible, then the lowest mean ratio."""
    return -c.feasible, c.mean_ratio


def fig12_candidates(summary: Fig12Summary) -> list[Candidate]:
    """The nine Fig. 12 optima as candidates."""
    own = np.diag(summary.jw).copy()
    return [Candidate(f"No {c.no}", f"optimum at freeplay {c.freeplay_rad:g} rad, friction "
                      f"{c.friction_nm:g} Nm", summary.jw[k].copy(), own)
            for k, c in enumerate(grid_cells())]


def robust_candidate(variant: Variant, manoeuvre: str, objective: str, summary: Fig12Summary,
                     cache: Path, log: Callable[[str], None] = print,
                     force: bool = False) -> Candidate:
    """The robust signal of ``objective`` for the variant's car and manoeuvre (cached)."""
    x0 = [TwoPulse(**p) for p in summary.params]
    specs = [variant.spec(manoeuvre, c) for c in grid_cells()]
    key = settings_key(part="robust", objective=objective, config=ROBUST_CONFIG.as_dict(),
                       models=[model_dict(s) for s in specs],
                       x0=[s.as_array().tolist() for s in x0])
    path = cache / f"robust-{objective}_{manoeuvre}.json"
    data = None if force else read_json_object(path)
    if data is None or data.get("key") != key:
        r = optimise_robust(MANOEUVRES[manoeuvre], variant.speed_kmh(manoeuvre), objective,
                            x0=x0, steering=variant.base_steering(),
                            vehicle=variant.vehicle_params())
        data = {"key": key, **r.summary(), "provenance": provenance(
            f"baselines.robust.optimise_robust({manoeuvre!r}, {objective!r})", 0)}
        atomic_write_json(path, data)
        log(f"recommendation: robust-{objective} {manoeuvre} ({variant.name}) in "
            f"{r.wall_s:.1f} s, feasible on {r.feasible_models} models")
    jw = np.array([math.inf if m["jw"] is None else float(m["jw"]) for m in data["models"]])
    return Candidate(f"robust-{objective}", f"one signal for the {objective} Jw over the grid",
                     jw, np.diag(summary.jw).copy())


@dataclass(frozen=True)
class CarResult:
    """One car's candidates per manoeuvre, most robust first."""

    name: str
    folder: Path
    ranked: dict[str, list[Candidate]]


def run_car(name: str, variant: Variant, folder: str | Path, out: str | Path,
            log: Callable[[str], None] = print, force: bool = False) -> CarResult | None:
    """A car's candidates (None when its Fig. 12 tables are not in ``folder``)."""
    ranked = {}
    for m in MANOEUVRES:
        summary = load_fig12(folder, m)
        if summary is None:
            return None
        cands = fig12_candidates(summary) + [
            robust_candidate(variant, m, obj, summary, Path(out) / "recommendation" / name,
                             log, force) for obj in OBJECTIVES]
        ranked[m] = sorted(cands, key=robustness_key)
    return CarResult(name, Path(folder), ranked)


def _ratio(v: float) -> str:
    return "∞" if math.isinf(v) else f"{v:.4f}"


def advice_holds(ranked: Sequence[Candidate]) -> bool:
    """The paper's advice holds when the most robust signal is a zero-freeplay optimum."""
    return ranked[0].name in {f"No {n}" for n in ADVICE}


def recommendation_markdown(cars: Sequence[CarResult], command: str) -> str:
    """The page: per car and manoeuvre every candidate, most robust first."""
    lines = ["# The paper's recommendation tested: which single open-loop signal is the most "
             "robust?", "",
             f"Made by `{command}` (commit {short_commit()}). Each candidate is one open-loop "
             f"signal played on the nine models of the grid (freeplay "
             f"{list(FREEPLAY.paper_grid)} rad x friction {list(FRICTION.paper_grid)} Nm). "
             "Ranked by the number of models it is feasible on, then by the mean of Jw / the "
             "model's own Fig. 12 optimum over those models. The paper recommends optimising "
             f"on zero freeplay (No {', '.join(str(n) for n in ADVICE)}).", ""]
    for car in cars:
        for m in MANOEUVRES:
            ranked = car.ranked[m]
            lines += [f"## {car.name}: {m}", "",
                      f"Fig. 12 tables: `{car.folder.as_posix()}`. Most robust: "
                      f"**{ranked[0].name}** ({ranked[0].origin}); the paper's advice "
                      f"{'holds' if advice_holds(ranked) else 'does not hold'} here.", "",
                      "| rank | signal | optimised for | feasible models (of 9) | mean Jw / own "
                      "optimum (feasible models) | Jw on models No 1-9 |",
                      "|---:|---|---|---:|---:|---|"]
            for k, c in enumerate(ranked, 1):
                lines.append(f"| {k} | {c.name} | {c.origin} | {c.feasible} | "
                             f"{_ratio(c.mean_ratio)} | "
                             + " / ".join(fmt_jw(v) for v in c.jw) + " |")
            lines.append("")
    return "\n".join(lines)


def recommendation_json(cars: Sequence[CarResult], command: str) -> dict[str, Any]:
    return {"provenance": provenance(command, 0), "cars": {
        car.name: {m: {"advice_holds": advice_holds(r),
                       "ranked": [{"name": c.name, "origin": c.origin, "feasible": c.feasible,
                                   "mean_ratio": str(c.mean_ratio),
                                   "jw": [fmt_jw(v, 9) for v in c.jw]} for c in r]}
                   for m, r in car.ranked.items()} for car in cars}}


def write_recommendation(out: str | Path, cars: Mapping[str, tuple[Variant, Path]],
                         command: str, log: Callable[[str], None] = print,
                         force: bool = False) -> list[Path]:
    """``out/recommendation.md`` and ``.json`` for the cars (name -> (variant, Fig. 12
    folder)) whose tables are there."""
    from steer_env.io import atomic_write_text

    results = [r for name, (v, folder) in cars.items()
               if (r := run_car(name, v, folder, out, log, force)) is not None]
    if not results:
        return []
    out = Path(out)
    return [atomic_write_text(out / "recommendation.md",
                              recommendation_markdown(results, command)),
            atomic_write_json(out / "recommendation.json", recommendation_json(results, command))]


__all__ = ["ADVICE", "Candidate", "CarResult", "advice_holds", "fig12_candidates",
           "recommendation_markdown", "robust_candidate", "robustness_key", "run_car",
           "write_recommendation"]
