"""The statistics that the paper's JSON tables and README quote, and the conclusions drawn.

Numbers only (``experiments.paper.report`` writes the words).

Everything here is computed from a ``Fig12Result`` (its 9 x 9 cross table), the Fig. 10 points,
the speed check and the model the runs used (car width, steering gear, friction gap, track
geometry), so no sentence of the README carries a number that a changed default would leave
stale.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.optimise import OptimiseConfig
from experiments.paper.cells import MANOEUVRES, model_index, signal_params
from experiments.paper.fidelity import (
    N_FREEPLAY,
    N_FRICTION,
    N_MODELS,
    neighbour_effects,
)
from experiments.paper.points import Fig10Point
from experiments.paper.protocol import CrossTable, Fig12Result, widest_cell
from experiments.paper.reference import paper_table

# The paper's Fig. 12 (its own car and 12-DOF model; ``experiments.paper.reference``): Jw of
# the nominal optimum on the nominal model, and the nominal signal's (No 1) printed Jw at
# friction 0 across freeplay 0 / 0.05 / 0.10 and at freeplay 0 across friction 0 / 4.05 / 8.10.
PAPER_NOMINAL_JW = {m: paper_table(m).nominal_jw for m in MANOEUVRES}
PAPER_NOMINAL_SIGNAL = {m: {axis: paper_table(m).nominal_line(axis)
                            for axis in ("freeplay", "friction")} for m in MANOEUVRES}
# An optimum whose a_ymax is within this of the limit [m/s^2] has the constraint active.
NEAR_LIMIT_MPS2 = 0.01
# Signals optimised at zero freeplay: the first row of the grid (No 1 .. N_FRICTION), and the
# evaluations of those and of the other signals on every model.
N_ZERO_FREEPLAY = N_FRICTION
N_ZERO_EVALUATIONS = N_ZERO_FREEPLAY * N_MODELS
N_OTHER_EVALUATIONS = (N_MODELS - N_ZERO_FREEPLAY) * N_MODELS
# ... and of the zero-freeplay signals on the zero-freeplay models (N_FRICTION of them) and on
# the models with freeplay
N_ZERO_ON_ZERO = N_ZERO_FREEPLAY * N_FRICTION
N_ZERO_ON_FREEPLAY = N_ZERO_FREEPLAY * (N_MODELS - N_FRICTION)


def pattern_stats(res: Fig12Result) -> dict[str, Any]:
    """Numbers the README discusses, all from the cross table (also in ``fig12_<m>.json``)."""
    t = res.table
    jw = t.jw
    own = t.own
    cells = res.cells
    nominal_row = jw[0]
    feas_count = t.feasible.sum(axis=1)
    fin = np.where(np.isfinite(jw), jw, np.nan)
    with np.errstate(invalid="ignore"):
        mean_fin = np.array([np.nanmean(r) if np.isfinite(r).any() else np.inf for r in fin])
    # Most robust: most models feasible, then lowest mean Jw over the feasible ones.
    robust = sorted(range(len(cells)), key=lambda s: (-int(feas_count[s]), float(mean_fin[s])))
    return {
        "own_jw": {c.no: float(own[k]) for k, c in enumerate(cells)},
        "nominal_signal_on_models": {c.no: float(nominal_row[k]) for k, c in enumerate(cells)},
        "feasible_models_per_signal": {c.no: int(feas_count[k]) for k, c in enumerate(cells)},
        "mean_feasible_jw_per_signal": {c.no: float(mean_fin[k]) for k, c in enumerate(cells)},
        "robust_order": [cells[s].no for s in robust],
        "freeplay_effect_nominal_signal": [float(nominal_row[model_index(i, 0)])
                                           for i in range(N_FREEPLAY)],
        "friction_effect_nominal_signal": [float(nominal_row[model_index(0, j)])
                                           for j in range(N_FRICTION)],
        "own_jw_by_freeplay_at_zero_friction": [float(own[model_index(i, 0)])
                                                for i in range(N_FREEPLAY)],
        "own_jw_by_friction_at_zero_freeplay": [float(own[model_index(0, j)])
                                                for j in range(N_FRICTION)],
        "zero_freeplay_signals_feasible": int(feas_count[:N_ZERO_FREEPLAY].sum()),
        "other_signals_feasible": int(feas_count[N_ZERO_FREEPLAY:].sum()),
        "polished_cells": list(res.polished),
    }


def failure_counts(table: CrossTable) -> dict[str, int]:
    """Off-diagonal evaluations (a signal on another model) by outcome."""
    out: dict[str, int] = {"feasible": 0}
    n = table.jw.shape[0]
    for s in range(n):
        for m in range(n):
            if s == m:
                continue
            key = "feasible" if table.feasible[s, m] else str(table.failure[s][m])
            out[key] = out.get(key, 0) + 1
    return out


@dataclass(frozen=True)
class ManoeuvreFacts:
    """What the README says about one manoeuvre's Fig. 12: the protocol's settings, the
    pattern statistics, neighbour effects, off-diagonal outcomes, the optima's a_ymax [m/s^2]
    against the limit, A1 [rad] by freeplay at zero friction, the zero-freeplay signals'
    feasible evaluations, and the optima's first-pulse amplitude range [rad]."""

    manoeuvre: str
    track: str
    speed_kmh: float
    config: OptimiseConfig
    families: tuple[str, ...]
    a_y_limit_mps2: float
    nominal_jw: float
    nominal_terms: tuple[float, float, float]
    nominal_a_y_max: float
    nominal_d_min: float
    pattern: dict[str, Any]
    neighbours: dict[str, dict[str, float]]
    failures: dict[str, int]
    own_a_y_max: NDArray[np.float64]
    near_limit: int
    a1_by_freeplay: tuple[float, ...]
    zero_on_zero: int
    zero_on_freeplay: int
    amplitude_range: tuple[float, float]
    stage_walls: tuple[tuple[str, float], ...]

    @property
    def off_diagonal(self) -> int:
        return N_MODELS * (N_MODELS - 1)


def manoeuvre_facts(res: Fig12Result) -> ManoeuvreFacts:
    """The facts of one manoeuvre's result."""
    t = res.table
    run = res.runs[0]
    limit = run.spec.criterion.a_y_limit_mps2
    own_ay = t.a_y_max[np.arange(N_MODELS), np.arange(N_MODELS)]
    zero = t.feasible[:N_ZERO_FREEPLAY]
    a1 = [signal_params(p)["a1_rad"] for p in res.params]
    return ManoeuvreFacts(
        manoeuvre=res.manoeuvre, track=MANOEUVRES[res.manoeuvre], speed_kmh=res.speed_kmh,
        config=res.config, families=tuple(res.stages[0].get("families", ("full", "symmetric"))),
        a_y_limit_mps2=limit, nominal_jw=float(t.jw[0, 0]),
        nominal_terms=tuple(float(v) for v in t.terms[0, 0]),
        nominal_a_y_max=float(run.a_y_max), nominal_d_min=float(run.d_min),
        pattern=pattern_stats(res), neighbours=neighbour_effects(t.jw),
        failures=failure_counts(t),
        own_a_y_max=own_ay, near_limit=int(np.sum(own_ay > limit - NEAR_LIMIT_MPS2)),
        a1_by_freeplay=tuple(a1[model_index(i, 0)] for i in range(N_FREEPLAY)),
        zero_on_zero=int(zero[:, :N_FRICTION].sum()),
        zero_on_freeplay=int(zero[:, N_FRICTION:].sum()),
        amplitude_range=(min(a1), max(a1)),
        stage_walls=tuple((str(st["stage"]), float(st["wall_s"])) for st in res.stages))


@dataclass(frozen=True)
class Fig10Row:
    """One speed [km/h] of Fig. 10: the (min, max) over the feasible corridor lengths of A1
    [rad], f1 [Hz], Jw and t2 - L/V [s]; None when no length is feasible."""

    speed_kmh: float
    a1: tuple[float, float] | None
    f1: tuple[float, float] | None
    jw: tuple[float, float] | None
    t2_delay: tuple[float, float] | None


def fig10_rows(points: Sequence[Fig10Point]) -> list[Fig10Row]:
    """Fig. 10 by speed, fastest last."""
    def span(vals: list[float]) -> tuple[float, float]:
        return min(vals), max(vals)

    rows = []
    for v in sorted({p.speed_kmh for p in points}):
        pts = sorted((p for p in points if p.speed_kmh == v and p.feasible),
                     key=lambda p: p.corridor_m)
        if not pts:
            rows.append(Fig10Row(v, None, None, None, None))
            continue
        named = [signal_params(p.params) for p in pts]
        rows.append(Fig10Row(
            v, span([q["a1_rad"] for q in named]), span([q["f1_hz"] for q in named]),
            span([p.jw for p in pts]),
            span([q["t2_s"] - p.corridor_m / (v / 3.6) for q, p in zip(named, pts,
                                                                         strict=True)])))
    return rows


@dataclass(frozen=True)
class PaperFacts:
    """Everything the README quotes: per manoeuvre the ``ManoeuvreFacts``; the speed check's
    records and the speeds [km/h] with a feasible run; Fig. 10 by speed, its corridor lengths
    [m] and feasible points; the model (car width [m], self-centring stiffness [N m/rad], the
    overtaking corridor and transition lengths [m])."""

    manoeuvres: dict[str, ManoeuvreFacts]
    speeds: list[dict[str, Any]]
    feasible_speeds: list[float]
    fig10: list[Fig10Row]
    fig10_corridors_m: list[float]
    fig10_feasible: int
    fig10_points: int
    car_width_m: float
    centring_nm_per_rad: float
    corridor_m: float
    transition_m: float


def paper_facts(fig12: Mapping[str, Fig12Result], fig10: Sequence[Fig10Point],
                speeds: Sequence[Mapping[str, Any]]) -> PaperFacts:
    """The facts of a complete reproduction (both manoeuvres, Fig. 10, the speed check)."""
    facts = {m: manoeuvre_facts(res) for m, res in fig12.items()}
    steering = widest_cell().steering
    car = fig12["avoiding"].runs[0].spec.vehicle
    track = fig12["overtaking"].runs[0].spec.track
    assert track is not None
    transitions = [s.x_end_m - s.x_start_m for s in track.segments if not s.is_gate]
    corridor = track.gates[len(track.gates) // 2]
    return PaperFacts(
        manoeuvres=facts, speeds=[dict(p) for p in speeds],
        feasible_speeds=[float(p["speed_kmh"]) for p in speeds if p["feasible"]],
        fig10=fig10_rows(fig10), fig10_corridors_m=sorted({p.corridor_m for p in fig10}),
        fig10_feasible=sum(p.feasible for p in fig10), fig10_points=len(fig10),
        car_width_m=car.width_m, centring_nm_per_rad=steering.centring_stiffness_nm_per_rad,
        corridor_m=corridor.x_end_m - corridor.x_start_m, transition_m=max(transitions))


__all__ = [
    "PAPER_NOMINAL_JW",
    "PAPER_NOMINAL_SIGNAL",
    "Fig10Row",
    "ManoeuvreFacts",
    "PaperFacts",
    "failure_counts",
    "manoeuvre_facts",
    "paper_facts",
    "pattern_stats",
]
