"""How far a Fig. 12 table is from the paper's pattern: the statistics of one 9 x 9 Jw table
(signal No s on model No m, inf where infeasible) that apply alike to ours and to the paper's
(``experiments.paper.reference``), the pattern's properties and the verdict on a change.

The paper's pattern, as its tables show it (issue 25): the nominal signal (No 1) stays
feasible on all eight other models, within a fraction of a per cent of each model's own
optimum; re-optimising on a model does not remove what freeplay costs there (overtaking: the
own optima grow sevenfold with freeplay), while friction hardly changes them; and freeplay,
not friction, decides feasibility. Each is one property (``PROPERTIES``, by ``properties``
against the paper's table of the same manoeuvre); one definition each:

- ``nominal_penalty``: per other model m, Jw(No 1 on m) / Jw(No m on m) - 1 (inf where No 1 is
  infeasible on m);
- growth with freeplay (friction): per friction (freeplay) level, the own optimum at the
  largest freeplay (friction) over that at zero, geometric mean over the levels;
- flips: grid-neighbour pairs (one step of one parameter) whose feasibility differs, over all
  nine signals (``neighbour_effects``);
- agreement with another table: the cells (of 81) whose feasibility is the same in both.

A table whose own optima are not all feasible holds none of the properties (the optimiser
failed somewhere, and the table says nothing of the pattern).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np
from numpy.typing import NDArray

from experiments.paper.cells import model_index
from experiments.paper.reference import paper_table
from steer_env.quantities import FREEPLAY, FRICTION

N_FREEPLAY = len(FREEPLAY.paper_grid)
N_FRICTION = len(FRICTION.paper_grid)
N_MODELS = N_FREEPLAY * N_FRICTION
# The nominal signal is near-optimal on a model when within this of the model's own optimum.
NEAR_OPTIMAL = 0.01
# Friction is "weak" when its steps flip feasibility at most this fraction as often as freeplay
# steps do.
WEAK_FLIP_RATIO = 0.25
# A growth is the paper's when within this factor of it (both ways): the optimiser's own
# scatter of an optimum is a few per cent, the paper's overtaking growth with freeplay 7.5.
GROWTH_FACTOR = 1.25
# A change moves the tables toward the paper's pattern when it holds more of the properties
# without losing this many agreeing cells (of both manoeuvres), or as many properties and at
# least this many more agreeing cells (5 % of the 162); away from it the other way round.
AGREEMENT_STEP = 8
PROPERTIES = {
    "nominal_robust": "the nominal signal No 1 is feasible on all eight other models",
    "nominal_near_optimal": f"No 1 is within {NEAR_OPTIMAL:.0%} of every other model's own "
                            "optimum",
    "freeplay_growth": "the own optima grow with freeplay as the paper's do (within a factor "
                       f"{GROWTH_FACTOR:g})",
    "friction_growth": "the own optima grow with friction as the paper's do (within a factor "
                       f"{GROWTH_FACTOR:g})",
    "friction_weak": f"friction steps flip feasibility at most {WEAK_FLIP_RATIO:g} times as often "
                     "as freeplay steps",
}


def _pairs(axis: str) -> list[tuple[int, int]]:
    """Model index pairs one step apart in ``axis`` ('freeplay' or 'friction')."""
    if axis == "freeplay":
        return [(model_index(i, j), model_index(i + 1, j))
                for i in range(N_FREEPLAY - 1) for j in range(N_FRICTION)]
    return [(model_index(i, j), model_index(i, j + 1))
            for i in range(N_FREEPLAY) for j in range(N_FRICTION - 1)]


def neighbour_effects(jw: NDArray[np.float64]) -> dict[str, dict[str, float]]:
    """How Jw changes between grid neighbours, for all nine signals (rows of ``jw``).

    Pairs of models that differ in one step of freeplay (same friction), or one step of friction
    (same freeplay): 6 pairs per signal, 54 per parameter. ``flips``: pairs where feasibility
    changes; ``median_rel_change``: median |dJw| / Jw over pairs feasible on both sides.
    """
    feasible = np.isfinite(jw)
    out: dict[str, dict[str, float]] = {}
    for name in ("freeplay", "friction"):
        pairs = _pairs(name)
        flips = 0
        rel = []
        for s in range(jw.shape[0]):
            for a, b in pairs:
                fa, fb = feasible[s, a], feasible[s, b]
                if fa != fb:
                    flips += 1
                elif fa and fb:
                    rel.append(abs(jw[s, b] - jw[s, a]) / min(jw[s, a], jw[s, b]))
        out[name] = {"pairs": float(len(pairs) * jw.shape[0]), "flips": float(flips),
                     "both_feasible": float(len(rel)),
                     "median_rel_change": float(np.median(rel)) if rel else math.nan}
    return out


def _geo_mean(ratios: list[float]) -> float:
    """The geometric mean of positive ratios; inf if one is inf, nan if one is nan."""
    if any(math.isnan(r) for r in ratios):
        return math.nan
    if any(math.isinf(r) for r in ratios):
        return math.inf
    return float(math.exp(sum(math.log(r) for r in ratios) / len(ratios)))


def _ratio(a: float, b: float) -> float:
    """a / b of two own optima: nan when the reference b is infinite (no optimum found)."""
    return math.nan if not math.isfinite(b) else a / b


@dataclass(frozen=True)
class TableStats:
    """The statistics of one Fig. 12 table (see the module docstring): ``feasible`` cells of 81;
    ``own_feasible`` own optima of 9; ``nominal_feasible_others`` of 8; ``nominal_penalty`` per
    other model No 2..9; ``own_by_freeplay`` (at zero friction) and ``own_by_friction`` (at
    zero freeplay) the diagonal's lines; ``growth_freeplay`` / ``growth_friction``; the
    neighbour ``flips`` per parameter and the ``pairs`` each is out of."""

    feasible: int
    own_feasible: int
    nominal_feasible_others: int
    nominal_penalty: tuple[float, ...]
    own_by_freeplay: tuple[float, ...]
    own_by_friction: tuple[float, ...]
    growth_freeplay: float
    growth_friction: float
    flips_freeplay: int
    flips_friction: int
    pairs: int

    @property
    def worst_penalty(self) -> float:
        """The nominal signal's largest penalty over the other models (inf if it is infeasible
        on one of them)."""
        return max(self.nominal_penalty)


def table_stats(jw: NDArray[np.float64]) -> TableStats:
    """The statistics of a 9 x 9 Jw table (signal s on model m)."""
    jw = np.asarray(jw, dtype=np.float64)
    if jw.shape != (N_MODELS, N_MODELS):
        raise ValueError(f"a Fig. 12 table has shape ({N_MODELS}, {N_MODELS}), got {jw.shape}")
    own = np.diag(jw)
    nominal = jw[0]
    penalty = tuple(math.inf if not math.isfinite(nominal[m])
                    else _ratio(float(nominal[m]), float(own[m])) - 1.0
                    for m in range(1, N_MODELS))
    top, zero = N_FREEPLAY - 1, 0
    g_fp = _geo_mean([_ratio(own[model_index(top, j)], own[model_index(zero, j)])
                      for j in range(N_FRICTION)])
    g_fr = _geo_mean([_ratio(own[model_index(i, N_FRICTION - 1)], own[model_index(i, zero)])
                      for i in range(N_FREEPLAY)])
    ne = neighbour_effects(jw)
    return TableStats(
        feasible=int(np.isfinite(jw).sum()),
        own_feasible=int(np.isfinite(own).sum()),
        nominal_feasible_others=int(np.isfinite(nominal[1:]).sum()),
        nominal_penalty=penalty,
        own_by_freeplay=tuple(float(own[model_index(i, 0)]) for i in range(N_FREEPLAY)),
        own_by_friction=tuple(float(own[model_index(0, j)]) for j in range(N_FRICTION)),
        growth_freeplay=g_fp, growth_friction=g_fr,
        flips_freeplay=int(ne["freeplay"]["flips"]), flips_friction=int(ne["friction"]["flips"]),
        pairs=int(ne["freeplay"]["pairs"]))


def _like(g: float, reference: float) -> bool:
    """A growth within ``GROWTH_FACTOR`` of the paper's (never when either is not finite)."""
    if not (math.isfinite(g) and math.isfinite(reference)):
        return False
    return max(g / reference, reference / g) <= GROWTH_FACTOR


@cache
def paper_stats(manoeuvre: str) -> TableStats:
    """The statistics of the paper's own table of ``manoeuvre``."""
    return table_stats(paper_table(manoeuvre).jw)


def properties(s: TableStats, manoeuvre: str) -> dict[str, bool]:
    """Which of ``PROPERTIES`` a table of ``manoeuvre`` has (against the paper's table)."""
    p = paper_stats(manoeuvre)
    whole = s.own_feasible == N_MODELS
    return {
        "nominal_robust": whole and s.nominal_feasible_others == N_MODELS - 1,
        "nominal_near_optimal": whole and s.worst_penalty <= NEAR_OPTIMAL,
        "freeplay_growth": whole and _like(s.growth_freeplay, p.growth_freeplay),
        "friction_growth": whole and _like(s.growth_friction, p.growth_friction),
        "friction_weak": whole and s.flips_friction <= WEAK_FLIP_RATIO * s.flips_freeplay,
    }


def held(s: TableStats, manoeuvre: str) -> int:
    """How many of ``PROPERTIES`` a table of ``manoeuvre`` has."""
    return sum(properties(s, manoeuvre).values())


def agreement(jw: NDArray[np.float64], other: NDArray[np.float64]) -> int:
    """The cells (of 81) whose feasibility is the same in two tables."""
    return int(np.sum(np.isfinite(jw) == np.isfinite(other)))


@dataclass(frozen=True)
class Standing:
    """Where a set of tables (one per manoeuvre) stands against the paper's: the properties
    held (summed over the manoeuvres) and the cells agreeing with the paper's feasibility."""

    held: int
    agreement: int
    n_properties: int

    @property
    def reproduces(self) -> bool:
        """Every property on every manoeuvre."""
        return self.held == self.n_properties


def standing(stats: dict[str, TableStats], agreements: dict[str, int]) -> Standing:
    """The standing of one table per manoeuvre (``stats`` and their ``agreements`` with the
    paper's, by manoeuvre)."""
    return Standing(held=sum(held(s, m) for m, s in stats.items()),
                    agreement=sum(agreements.values()),
                    n_properties=len(PROPERTIES) * len(stats))


VERDICTS = ("toward", "away", "no clear change")


def verdict(change: Standing, base: Standing) -> str:
    """Whether ``change`` moves the tables toward the paper's pattern against ``base``:
    'toward' with more properties held and fewer than ``AGREEMENT_STEP`` agreeing cells lost,
    or as many properties and at least that many cells gained; 'away' the other way round;
    else 'no clear change'."""
    dh, da = change.held - base.held, change.agreement - base.agreement
    if (dh > 0 and da > -AGREEMENT_STEP) or (dh == 0 and da >= AGREEMENT_STEP):
        return VERDICTS[0]
    if (dh < 0 and da < AGREEMENT_STEP) or (dh == 0 and da <= -AGREEMENT_STEP):
        return VERDICTS[1]
    return VERDICTS[2]


__all__ = ["AGREEMENT_STEP", "GROWTH_FACTOR", "NEAR_OPTIMAL", "PROPERTIES", "VERDICTS",
           "WEAK_FLIP_RATIO", "Standing", "TableStats", "agreement", "held", "neighbour_effects",
           "paper_stats", "properties", "standing", "table_stats", "verdict"]
