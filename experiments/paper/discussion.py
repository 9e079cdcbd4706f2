"""The README's discussion (``templates/discussion.md``): our tables beside the paper's, what
we reproduce and what we do not, the ablations, the preset, the torque conjecture, the paper's
recommendation and the closing note, every number and every conclusion computed from the
written results in ``OUT`` (the reproduction's tables, ``OUT/ablations/``, ``OUT/preset/``,
``OUT/torque/``, ``OUT/recommendation.json``) and the reproduction's facts
(``experiments.paper.analysis.PaperFacts``). A part not computed yet is named as such.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from string import Template
from typing import Any

from experiments.paper.ablations import STATS_HEADER, Comparison, Row, comparison, stats_cells
from experiments.paper.analysis import NEAR_LIMIT_MPS2, PaperFacts, paper_facts
from experiments.paper.cells import MANOEUVRES, fmt_jw
from experiments.paper.fidelity import (
    AGREEMENT_STEP,
    N_MODELS,
    PROPERTIES,
    TableStats,
    paper_stats,
    properties,
)
from experiments.paper.points import Fig10Point, compute_walls
from experiments.paper.preset import COMBINES, PRESETS
from experiments.paper.protocol import Fig12Result
from experiments.paper.recommendation import ADVICE
from experiments.paper.reference import paper_table
from experiments.paper.report import readme_from_facts
from experiments.paper.torque import CARS, Effect, answer_sentence, effects
from experiments.paper.variants import ABLATIONS, TORQUE_VARIANTS
from steer_env.params import CriterionParams, SteeringParams, VehicleParams
from steer_env.quantities import FREEPLAY, FRICTION
from steer_env.tracks import get_track

TEMPLATE = Path(__file__).resolve().parent / "templates" / "discussion.md"
# the steady wheel offset whose lateral drift over the overtaking corridor the README quotes
DRIFT_OFFSET_RAD = 1e-4


def _x(v: float, digits: int = 3) -> str:
    return "∞" if math.isinf(v) else ("n/a" if math.isnan(v) else f"{v:.{digits}f}")


def _pct(v: float) -> str:
    return "∞" if math.isinf(v) else f"{100 * v:.0f} %"


def _names(props: Mapping[str, bool], want: bool) -> list[str]:
    return [f"`{k}`" for k, v in props.items() if v is want]


def _phrase(key: str, s: TableStats, p: TableStats) -> str:
    """One property in numbers, ours against the paper's."""
    if key == "nominal_robust":
        return (f"No 1 is feasible on {s.nominal_feasible_others} of the other {N_MODELS - 1} "
                f"models (paper: {p.nominal_feasible_others})")
    if key == "nominal_near_optimal":
        return (f"No 1's worst penalty is {_x(100 * s.worst_penalty, 2)} % "
                f"(paper: {_x(100 * p.worst_penalty, 2)} %)")
    if key == "freeplay_growth":
        return (f"the own optima grow {_x(s.growth_freeplay)} x with freeplay "
                f"(paper: {_x(p.growth_freeplay)} x)")
    if key == "friction_growth":
        return (f"the own optima grow {_x(s.growth_friction)} x with friction "
                f"(paper: {_x(p.growth_friction)} x)")
    return (f"friction flips feasibility in {s.flips_friction} pairs, freeplay in "
            f"{s.flips_freeplay} (paper: {p.flips_friction} and {p.flips_freeplay})")


def _property_sentences(row: Row, want: bool) -> str:
    parts = []
    for m in MANOEUVRES:
        props = properties(row.stats[m], m)
        keys = [k for k, v in props.items() if v is want]
        if keys:
            parts.append(f"{m}: " + "; ".join(_phrase(k, row.stats[m], paper_stats(m))
                                                for k in keys))
    return (". ".join(p[0].upper() + p[1:] for p in parts) + ".") if parts else "Nothing."


def _stats_rows(default: Row) -> str:
    cells = {m: (stats_cells(default.stats[m]), stats_cells(paper_stats(m))) for m in MANOEUVRES}
    rows = []
    for k, name in enumerate(STATS_HEADER):
        rows.append(f"| {name} | " + " | ".join(f"{cells[m][0][k]} | {cells[m][1][k]}"
                                               for m in MANOEUVRES) + " |")
    rows.append("| cells whose feasibility is the paper's (of 81) | " + " | ".join(
        f"{default.agreement[m]} | 81" for m in MANOEUVRES) + " |")
    return "\n".join(rows)


def _held(row: Row, m: str) -> int:
    return sum(properties(row.stats[m], m).values())


def _ablation_rows(cmp: Comparison) -> str:
    lines = []
    for r in [cmp.default, *cmp.rows]:
        lines.append(
            f"| {r.name} | {r.hypothesis} | {_held(r, 'avoiding')} | {_held(r, 'overtaking')} | "
            f"{r.stats['avoiding'].nominal_feasible_others} / "
            f"{r.stats['overtaking'].nominal_feasible_others} | {r.standing.agreement} | "
            f"{cmp.verdicts.get(r.name, '-')} | {_x(r.compute_wall_s, 0)} |")
    return "\n".join(lines)


def _group(cmp: Comparison, verdict: str) -> str:
    names = [f"`{r.name}`" for r in cmp.rows if cmp.verdicts[r.name] == verdict]
    return ", ".join(names) or "none"


def _reach(rows: Sequence[Row], n_ablations: int, preset: bool) -> str:
    """Which properties no angle-excitation table (``rows``: the default's, the ablations',
    the preset's) holds, per manoeuvre."""
    parts = []
    for m in MANOEUVRES:
        never = [k for k in PROPERTIES
                 if not any(properties(r.stats[m], m)[k] for r in rows)]
        best = max(rows, key=lambda r: _held(r, m))
        parts.append(f"in {m} {', '.join(f'`{k}`' for k in never) or 'none'} (the most "
                     f"properties, {_held(best, m)} of {len(PROPERTIES)}: `{best.name}`)")
    which = f"the default, the {n_ablations} ablations" + (" and the preset" if preset else "")
    return f"Of {which}, no table holds " + "; ".join(parts) + "."


def _preset_text(pre: Comparison | None, base: Row) -> tuple[str, Row | None]:
    if pre is None or not pre.rows:
        return ("Not computed yet: `steer-env reproduce-paper --parts preset` (then "
                "`recommendation`).", None)
    r = pre.rows[0]
    av, ot = (properties(r.stats[m], m) for m in MANOEUVRES)
    text = (f"`{r.name}` (`experiments/paper/preset.py`, each parameter with its reason): "
            f"{r.hypothesis}. Its tables (`preset/{r.name}/`, with figures) hold "
            f"{sum(av.values())} of {len(PROPERTIES)} properties in avoiding "
            f"({', '.join(_names(av, True)) or 'none'}) and {sum(ot.values())} in overtaking "
            f"({', '.join(_names(ot, True)) or 'none'}), {r.standing.held} of "
            f"{r.standing.n_properties} against the default's {base.standing.held}; "
            f"{r.standing.agreement} of 162 cells agree with the paper's feasibility (default "
            f"{base.standing.agreement}); verdict: {pre.verdicts[r.name]}. ")
    missing = {m: _names(p, False) for m, p in zip(MANOEUVRES, (av, ot), strict=True)}
    if r.standing.reproduces:
        text += "It reproduces the paper's pattern on both manoeuvres."
    else:
        text += "Missing: " + "; ".join(f"{m} {', '.join(v)}" for m, v in missing.items() if v)
        text += ". " + _phrase_preset(r)
    return text, r


def _phrase_preset(r: Row) -> str:
    full = [m for m in MANOEUVRES if _held(r, m) == len(PROPERTIES)]
    if full:
        return (f"So it reproduces the paper's {' and '.join(full)} pattern, and no "
                "combination of this model class that we ran reproduces the other.")
    best = max(MANOEUVRES, key=lambda m: _held(r, m))
    return (f"So no combination that we ran reproduces the pattern in full; the closest is "
            f"{best} ({_held(r, best)} of {len(PROPERTIES)} properties).")


def _torque_rows(eff: Mapping[tuple[str, str, str], Effect]) -> str:
    lines = []
    for car in CARS:
        for m in MANOEUVRES:
            for exc in ("angle", "torque"):
                e = eff.get((car, exc, m))
                if e is None:
                    continue
                s = e.stats
                lines.append(f"| {car} | {m} | {exc} | {s.flips_freeplay} / {s.flips_friction} "
                             f"| {_x(s.growth_freeplay)} / {_x(s.growth_friction)} | "
                             f"{_x(e.nominal_friction)} / {_x(e.nominal_freeplay)} | "
                             f"{e.answer} |")
    return "\n".join(lines)


def _torque_summary(eff: Mapping[tuple[str, str, str], Effect]) -> tuple[int, int, int]:
    """(tables answering 'yes' under torque, under angle, car-manoeuvre pairs with both)."""
    pairs = [(c, m) for c in CARS for m in MANOEUVRES
             if (c, "torque", m) in eff and (c, "angle", m) in eff]
    return (sum(eff[(c, "torque", m)].answer == "yes" for c, m in pairs),
            sum(eff[(c, "angle", m)].answer == "yes" for c, m in pairs), len(pairs))


def _recommendation_text(out: Path) -> str:
    path = out / "recommendation.json"
    if not path.is_file():
        return "Not computed yet: `steer-env reproduce-paper --parts recommendation`."
    data = json.loads(path.read_text(encoding="utf-8"))
    advice = {f"No {n}" for n in ADVICE}
    parts, holds, among, total = [], 0, 0, 0
    for car, by_m in data["cars"].items():
        for m, rec in by_m.items():
            names = [c["name"] for c in rec["ranked"]]
            best = rec["ranked"][0]
            best_fig12 = next(c for c in rec["ranked"] if c["name"].startswith("No "))
            no1 = rec["ranked"][names.index("No 1")]
            holds += bool(rec["advice_holds"])
            among += best_fig12["name"] in advice
            total += 1
            parts.append(f"{car} {m}: most robust {best['name']} (feasible on "
                         f"{best['feasible']} of {N_MODELS}), of the Fig. 12 optima "
                         f"{best_fig12['name']} ({best_fig12['feasible']}), No 1 feasible on "
                         f"{no1['feasible']} (rank {names.index('No 1') + 1} of {len(names)})")
    return ("; ".join(parts) + f". The advice (a zero-freeplay optimum is the most robust "
            f"signal) holds in {holds} of these {total} cases, and among the Fig. 12 optima "
            f"alone in {among}.")


def _drift_m(v: VehicleParams, speed_kmh: float, corridor_m: float) -> float:
    """Lateral drift [m] over a corridor of a car whose wheels are held ``DRIFT_OFFSET_RAD``
    off: the linear single-track yaw rate V delta / (L + K_us V^2), integrated twice over the
    corridor time (small heading)."""
    speed = speed_kmh / 3.6
    t = corridor_m / speed
    return 0.5 * speed * v.yaw_rate_gain(speed) * DRIFT_OFFSET_RAD * t * t


def _best_over(rows: Sequence[Row], m: str, key: str) -> str:
    """How close the runs ``rows`` came to one property of ``m``, against the paper."""
    st = [r.stats[m] for r in rows]
    p = paper_stats(m)
    if key == "nominal_robust":
        return (f"No 1 feasible on at most {max(s.nominal_feasible_others for s in st)} of "
                f"the other {N_MODELS - 1}")
    if key == "nominal_near_optimal":
        best = min(s.worst_penalty for s in st)
        if math.isinf(best):
            return "No 1 infeasible on another model in every run"
        return (f"No 1's worst penalty at least {_x(100 * best, 1)} % against the paper's "
                f"{_x(100 * p.worst_penalty, 2)} %")
    if key in ("freeplay_growth", "friction_growth"):
        attr = key.replace("_growth", "")
        g = [getattr(s, f"growth_{attr}") for s in st]
        fin = [v for v in g if math.isfinite(v)]
        return (f"own optima growing {_x(min(fin))}-{_x(max(fin))} x with {attr} against the "
                f"paper's {_x(getattr(p, f'growth_{attr}'))} x")
    return (f"friction flipping feasibility in at least {min(s.flips_friction for s in st)} "
            f"pairs against the paper's {p.flips_friction}")


def _closing(facts: PaperFacts, cmp: Comparison, preset: Row | None,
             eff: Mapping[tuple[str, str, str], Effect], ot_share: float) -> str:
    av = facts.manoeuvres["avoiding"]
    d = cmp.default
    s1 = (f"Our default model differs from the paper because its optima have no margins and "
          f"its signals are small against the freeplay: the avoiding optima run at the a_y "
          f"limit ({av.near_limit} of {N_MODELS}) {av.nominal_d_min:.3f} m from a cone, the "
          f"overtaking pulse loses {_pct(ot_share)} of itself to the largest freeplay and "
          f"the open-loop hold turns friction's wheel offsets into drift, so the nominal signal "
          f"stays feasible on {d.stats['avoiding'].nominal_feasible_others} and "
          f"{d.stats['overtaking'].nominal_feasible_others} of the other {N_MODELS - 1} models "
          f"(the paper's on all) and re-optimising compensates freeplay instead of paying for "
          f"it (overtaking growth {_x(d.stats['overtaking'].growth_freeplay)} x against the "
          f"paper's {_x(paper_stats('overtaking').growth_freeplay)} x).")
    toward = [r.name for r in cmp.rows if cmp.verdicts[r.name] == "toward"]
    if preset is None:
        s2 = (f"The assumptions that move our tables toward the paper's are "
              f"{', '.join(toward) or 'none'}; their combination (the preset) is not computed "
              "yet.")
    elif preset.standing.reproduces:
        s2 = (f"The preset {preset.name} ({preset.hypothesis}) reproduces the paper's pattern "
              "on both manoeuvres.")
    else:
        rows = [cmp.default, *cmp.rows, preset]
        held = " and ".join(f"{_held(preset, m)} of {len(PROPERTIES)} properties in {m}"
                            for m in MANOEUVRES)
        missing = [(m, k) for m in MANOEUVRES
                   for k, v in properties(preset.stats[m], m).items() if not v]
        why = "; ".join(f"{m}: {_best_over(rows, m, k)}" for m, k in missing)
        s2 = (f"Of the ablations, {', '.join(toward) or 'none'} move our tables toward the "
              f"paper's; the preset {preset.name}, which combines {', '.join(COMBINES)} "
              f"({preset.hypothesis}), holds {held} ({preset.standing.held} of "
              f"{preset.standing.n_properties}, the default {cmp.default.standing.held}), and "
              f"no run of this model class holds the rest ({why}).")
    yes_t, yes_a, n = _torque_summary(eff)
    tq = [e.stats for (_, exc, _), e in eff.items() if exc == "torque"]
    s3 = (f"Under torque excitation friction takes over freeplay's role in {yes_t} of {n} "
          f"car-manoeuvre tables (under angle excitation in {yes_a}): friction steps flip "
          f"feasibility in {min(x.flips_friction for x in tq)}-"
          f"{max(x.flips_friction for x in tq)} of {tq[0].pairs} neighbour pairs, freeplay "
          f"steps in {min(x.flips_freeplay for x in tq)}-{max(x.flips_freeplay for x in tq)}, "
          "as the paper conjectured." if n else "The torque excitation is not computed yet.")
    return " ".join([s1, s2, s3])


def discussion_text(out: str | Path, facts: PaperFacts) -> str:
    """The discussion for ``OUT/README.md`` (empty without the reproduction's tables)."""
    out = Path(out)
    cmp = comparison(out, "ablations", ABLATIONS)
    if cmp is None:
        return ""
    pre_cmp = comparison(out, "preset", PRESETS)
    preset_text, preset = _preset_text(pre_cmp, cmp.default)
    eff = effects(out)
    av, ot = facts.manoeuvres["avoiding"], facts.manoeuvres["overtaking"]
    d = cmp.default
    steering = SteeringParams()
    car = VehicleParams()
    gate = get_track(MANOEUVRES["avoiding"], width_m=facts.car_width_m).gates[0]
    d_start = 0.5 * (gate.y_left_m - gate.y_right_m - facts.car_width_m)
    start_term = CriterionParams().w2 / d_start**2
    paper_av = paper_table("avoiding").nominal_jw
    a1 = ot.a1_by_freeplay[0]
    offset = max(FRICTION.paper_grid) / steering.wheel_stiffness_nm_per_rad
    wheel = a1 / steering.gear_ratio
    rows = [cmp.default, *cmp.rows, *([preset] if preset is not None else [])]
    return Template(TEMPLATE.read_text(encoding="utf-8")).substitute(
        stats_rows=_stats_rows(d),
        property_list="; ".join(f"`{k}`: {v}" for k, v in PROPERTIES.items()),
        default_held_text=" and ".join(
            f"{', '.join(_names(properties(d.stats[m], m), True)) or 'none'} in {m}"
            for m in MANOEUVRES),
        reproduced=_property_sentences(d, True), not_reproduced=_property_sentences(d, False),
        near_limit_margin=f"{NEAR_LIMIT_MPS2:g}", av_near_limit=av.near_limit,
        n_models=N_MODELS, av_d_min=f"{av.nominal_d_min:.3f}", paper_av_jw=f"{paper_av:g}",
        start_gate_term=f"{start_term:.2f}", start_gate_d=f"{d_start:.3f}",
        car_width=f"{facts.car_width_m:g}", paper_av_rest=f"{paper_av - start_term:.2f}",
        speed_precision=", ".join(
            f"{p['speed_kmh']:g} km/h {p['terms']['precision']:.1f}" if p["feasible"]
            else f"{p['speed_kmh']:g} km/h ∞" for p in facts.speeds),
        ot_a1=f"{a1:.3f}", freeplay_max=f"{max(FREEPLAY.paper_grid):g}",
        ot_freeplay_share=_pct(max(FREEPLAY.paper_grid) / a1),
        friction_offset_mrad=f"{1e3 * offset:.2f}", friction_offset_share=_pct(offset / wheel),
        ot_wheel_mrad=f"{1e3 * wheel:.1f}", corridor=f"{facts.corridor_m:g}",
        drift_per_mrad=f"{_drift_m(car, ot.speed_kmh, facts.corridor_m):.2f}",
        ot_speed=f"{ot.speed_kmh:g}",
        ot_fr_flips=d.stats["overtaking"].flips_friction,
        ot_fp_flips=d.stats["overtaking"].flips_freeplay, n_pairs=d.stats["overtaking"].pairs,
        a1_by_freeplay=" / ".join(f"{v:.3f}" for v in ot.a1_by_freeplay),
        freeplay_labels=" / ".join(f"{v:g}" for v in FREEPLAY.paper_grid),
        ot_growth_fp=_x(d.stats["overtaking"].growth_freeplay),
        paper_ot_growth_fp=_x(paper_stats("overtaking").growth_freeplay),
        verdict_rule=(f"more properties held (both manoeuvres) without losing {AGREEMENT_STEP} "
                      "of the 162 cells that agree with the paper's feasibility, or as many "
                      f"properties and at least {AGREEMENT_STEP} more agreeing cells, is "
                      "'toward'; the reverse 'away'; else 'no clear change'."),
        n_props=len(PROPERTIES), ablation_rows=_ablation_rows(cmp),
        toward=_group(cmp, "toward"), away=_group(cmp, "away"),
        unchanged=_group(cmp, "no clear change"),
        property_reach=_reach(rows, len(cmp.rows), preset is not None),
        chain_torque="K luz(psi - p phi, a + b), 1/K = 1/K_column + 1/K_gear",
        preset_text=preset_text,
        torque_text=(f"Answer per car and manoeuvre ('yes' when friction beats freeplay in "
                     f"at least two of the three measures below): {answer_sentence(eff)}"),
        torque_rows=_torque_rows(eff), recommendation_text=_recommendation_text(out),
        av_nominal_jw=fmt_jw(av.nominal_jw), ot_nominal_jw=fmt_jw(ot.nominal_jw),
        paper_ot_jw=f"{paper_table('overtaking').nominal_jw:g}", av_speed=f"{av.speed_kmh:g}",
        a_y_limit=f"{av.a_y_limit_mps2:g}", ot_d_min=f"{ot.nominal_d_min:.3f}",
        closing_note=_closing(facts, cmp, preset, eff, max(FREEPLAY.paper_grid) / a1))


def part_walls(out: str | Path) -> dict[str, float]:
    """The compute time [s] of each extra part, from its written tables and caches."""
    out = Path(out)
    walls: dict[str, float] = {}
    for name, group, variants in (("ablations", "ablations", ABLATIONS),
                                  ("preset", "preset", PRESETS)):
        cmp = comparison(out, group, variants)
        if cmp is not None and cmp.rows:
            walls[name] = sum(r.compute_wall_s for r in cmp.rows)
    tor = comparison(out, "torque", TORQUE_VARIANTS)
    if tor is not None and tor.rows:
        walls["torque"] = sum(r.compute_wall_s for r in tor.rows)
    robust = [json.loads(p.read_text(encoding="utf-8")).get("wall_s", 0.0)
              for p in (out / "recommendation").glob("*/robust-*.json")]
    if robust:
        walls["recommendation"] = float(sum(robust))
    return walls


def readme_text(out: str | Path, fig12: Mapping[str, Fig12Result], fig10: Sequence[Fig10Point],
                speeds: Sequence[Mapping[str, Any]], walls: Mapping[str, float], command: str,
                seed: int) -> str:
    """``OUT/README.md``: the reproduction's facts (``readme_from_facts``), the discussion from
    every part written in ``out``, and the wall times (``walls``: this invocation's [s])."""
    facts = paper_facts(fig12, fig10, speeds)
    return readme_from_facts(facts, walls, command, seed, compute_walls(out),
                             discussion_text(out, facts), part_walls(out))


__all__ = ["DRIFT_OFFSET_RAD", "discussion_text", "part_walls", "readme_text"]
