"""The paper's torque conjecture tested: 'In case of dynamic excitation (steering torque) a
situation seems to will be different' (its conclusion), i.e. friction would matter more than
it does under the steering-wheel angle.

The Fig. 12 protocol under torque excitation (``experiments.paper.variants.TORQUE_VARIANTS``:
the optimised two-pulse signal is the driver's torque, the steering wheel has inertia and
damping, freeplay and stick-slip act inside the loop) on both cars, set beside the same
protocol under angle excitation (the default reproduction and the ``twin_track`` ablation).
Per car and manoeuvre the answer (``friction_role``) compares friction's effect with
freeplay's, in the same three measures under both excitations: neighbour flips of feasibility,
growth of the own optima, and the nominal signal's Jw at the largest friction against that at
the largest freeplay.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from experiments.paper.ablations import STATS_HEADER, stats_cells, variant_dir
from experiments.paper.cells import MANOEUVRES, model_index
from experiments.paper.fidelity import N_FREEPLAY, N_FRICTION, TableStats, table_stats
from experiments.paper.report import short_commit
from experiments.paper.summary import load_fig12
from experiments.paper.variants import ABLATIONS, TORQUE_VARIANTS, by_name

CARS = ("single_track", "twin_track")
ANSWERS = ("yes", "partly", "no")


def nominal_effects(jw: NDArray[np.float64]) -> tuple[float, float]:
    """The nominal signal's Jw on the model with the largest friction (no freeplay) and on the
    one with the largest freeplay (no friction), each over its Jw on the nominal model (inf
    where it is infeasible there)."""
    j0 = float(jw[0, 0])
    return (float(jw[0, model_index(0, N_FRICTION - 1)]) / j0,
            float(jw[0, model_index(N_FREEPLAY - 1, 0)]) / j0)


@dataclass(frozen=True)
class Effect:
    """Friction's effect against freeplay's in one table: the flips, the growths and the
    nominal signal's ratios (``nominal_effects``), and the answer: 'yes' when friction beats
    freeplay in at least two of the three measures, 'partly' in one, 'no' in none."""

    stats: TableStats
    nominal_friction: float
    nominal_freeplay: float

    @property
    def friction_wins(self) -> dict[str, bool]:
        s = self.stats
        return {"flips": s.flips_friction > s.flips_freeplay,
                "growth": s.growth_friction > s.growth_freeplay,
                "nominal signal": self.nominal_friction > self.nominal_freeplay}

    @property
    def answer(self) -> str:
        n = sum(self.friction_wins.values())
        return ANSWERS[0] if n >= 2 else (ANSWERS[1] if n == 1 else ANSWERS[2])


def _folder(out: Path, car: str, excitation: str) -> Path:
    if excitation == "torque":
        return variant_dir(out, "torque", by_name(TORQUE_VARIANTS)[f"torque_{car}"])
    return out if car == "single_track" else variant_dir(out, "ablations",
                                                          by_name(ABLATIONS)[car])


def effects(out: str | Path) -> dict[tuple[str, str, str], Effect]:
    """(car, excitation, manoeuvre) -> Effect of every table that is written in ``out``."""
    out = Path(out)
    found = {}
    for car in CARS:
        for exc in ("angle", "torque"):
            for m in MANOEUVRES:
                s = load_fig12(_folder(out, car, exc), m)
                if s is not None:
                    found[(car, exc, m)] = Effect(table_stats(s.jw), *nominal_effects(s.jw))
    return found


def _x(v: float) -> str:
    return "∞" if math.isinf(v) else ("n/a" if math.isnan(v) else f"{v:.3f}")


def answer_sentence(eff: dict[tuple[str, str, str], Effect]) -> str:
    """The paragraph's computed core: per car and manoeuvre, friction's role under torque
    against angle excitation."""
    parts = []
    for car in CARS:
        for m in MANOEUVRES:
            t, a = eff.get((car, "torque", m)), eff.get((car, "angle", m))
            if t is None or a is None:
                continue
            wins = [k for k, v in t.friction_wins.items() if v]
            parts.append(f"{car} {m}: {t.answer} under torque (friction ahead in "
                         f"{', '.join(wins) or 'none'} of the three), {a.answer} under angle")
    return "; ".join(parts) + "." if parts else "not computed yet."


def torque_markdown(out: str | Path, command: str) -> str:
    """The page: per manoeuvre, each car under both excitations, and the answer."""
    eff = effects(out)
    lines = ["# The paper's torque conjecture: Fig. 12 under torque excitation", "",
             f"Made by `{command}` (commit {short_commit()}), from the tables in "
             "`torque/<torque_car>/` (torque excitation: the optimised two-pulse signal is the "
             "driver's torque on the steering wheel [Nm], the steering wheel has inertia and "
             "damping and stops at the lock; freeplay and the king-pin stick-slip act inside "
             "the loop) and, for angle excitation, this folder (single_track) and "
             "`ablations/twin_track/`.", "",
             "Friction against freeplay, three measures: feasibility flips between grid "
             "neighbours (friction steps vs freeplay steps, all nine signals), growth of the "
             "own optima (largest level over zero), and the nominal signal No 1's Jw at the "
             "largest friction (no freeplay) and at the largest freeplay (no friction) over "
             "its nominal Jw. Answer: 'yes' when friction beats freeplay in at least two of "
             "the three, 'partly' in one, 'no' in none.", ""]
    head = ["car", "excitation", *STATS_HEADER, "No 1 at max friction / nominal",
            "No 1 at max freeplay / nominal", "friction more than freeplay?"]
    for m in MANOEUVRES:
        lines += [f"## {m}", "", "| " + " | ".join(head) + " |",
                  "|---|---|" + "---:|" * (len(head) - 2)]
        for car in CARS:
            for exc in ("angle", "torque"):
                e = eff.get((car, exc, m))
                if e is None:
                    lines.append(f"| {car} | {exc} | " + " | ".join(["-"] * (len(head) - 2))
                                 + " |")
                    continue
                lines.append(f"| {car} | {exc} | " + " | ".join(stats_cells(e.stats))
                             + f" | {_x(e.nominal_friction)} | {_x(e.nominal_freeplay)} | "
                             f"{e.answer} |")
        lines.append("")
    lines += ["## Answer", "", "Does friction now flip feasibility and raise Jw more than "
              f"freeplay? {answer_sentence(eff)}", ""]
    return "\n".join(lines)


def torque_json(out: str | Path, command: str) -> dict[str, Any]:
    from steer_env.provenance import provenance

    return {"provenance": provenance(command, 0),
            "effects": [{"car": c, "excitation": e, "manoeuvre": m, "answer": v.answer,
                         "friction_wins": v.friction_wins,
                         "nominal_friction": str(v.nominal_friction),
                         "nominal_freeplay": str(v.nominal_freeplay),
                         "flips_freeplay": v.stats.flips_freeplay,
                         "flips_friction": v.stats.flips_friction,
                         "growth_freeplay": str(v.stats.growth_freeplay),
                         "growth_friction": str(v.stats.growth_friction)}
                        for (c, e, m), v in effects(out).items()]}


def write_torque(out: str | Path, command: str) -> list[Path]:
    """``out/torque.md`` and ``out/torque.json``."""
    from steer_env.io import atomic_write_json, atomic_write_text

    out = Path(out)
    return [atomic_write_text(out / "torque.md", torque_markdown(out, command)),
            atomic_write_json(out / "torque.json", torque_json(out, command))]


__all__ = ["ANSWERS", "CARS", "Effect", "answer_sentence", "effects", "nominal_effects",
           "torque_markdown", "write_torque"]
