"""Issue 25: the paper's tables as data, the statistics of a Fig. 12 table, the protocol's
variants (margins, torque excitation, the grid-plus-simplex optimiser), their comparison and
the pages, on tiny budgets."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import steer_env as se
from baselines.evaluation import evaluate, make_spec, model_dict, sample_rows
from baselines.optimise import OptimiseConfig, Problem
from baselines.simplex import SimplexConfig, coarse_grid, optimise_grid_simplex
from baselines.sinusoid import TorqueBounds, TorquePulse, TorquePulseFamily, TwoPulseFamily
from experiments.paper import analysis, reference
from experiments.paper.ablations import comparison, comparison_markdown, run_variants
from experiments.paper.cells import grid_cells, model_index
from experiments.paper.fidelity import (
    AGREEMENT_STEP,
    PROPERTIES,
    Standing,
    agreement,
    properties,
    table_stats,
    verdict,
)
from experiments.paper.protocol import manoeuvre_spec
from experiments.paper.variants import ABLATIONS, DEFAULT, TORQUE_VARIANTS, Variant, by_name
from steer_env.batch import control_segments

TINY = OptimiseConfig(popsize=4, n_starts=1, max_generations=2, n_screen=4, patience=2,
                      min_restart_generations=1)
TINY_POLISH = OptimiseConfig(popsize=4, n_starts=1, max_generations=1, n_screen=0,
                             sigma0=0.05, min_restart_generations=10)
TINY_SIMPLEX = SimplexConfig(levels=2, max_evaluations=8)
COORDS = [(i, j) for i in range(3) for j in range(3)]  # model index -> (freeplay i, friction j)


# --- the paper's tables ---------------------------------------------------------------------------
def test_the_paper_tables_are_read_as_printed():
    raw = json.loads(reference.DATA.read_text(encoding="utf-8"))["manoeuvres"]
    ot = reference.paper_table("overtaking")
    printed_inf = sum(v == "∞" for rows in raw["overtaking"]["signals"].values()
                      for row in rows for v in row)
    assert ot.jw.shape == (9, 9) and int(np.isinf(ot.jw).sum()) == printed_inf
    # block No 8, friction row 8.10, freeplay 0.00 is printed 35.678
    assert ot.jw[7, model_index(0, 2)] == 35.678 and ot.text[7][model_index(0, 2)] == "35.678"
    assert ot.nominal_line("freeplay") == ("4.659", "6.569", "32.148")
    assert {(7, model_index(i, 2)) for i in range(3)} <= ot.doubtful_models()
    av = reference.paper_table("avoiding")
    assert av.shared_block and not av.doubts and np.all(av.jw == av.jw[0])
    assert av.nominal_line("friction") == ("32.466", "32.466", "32.469")


def test_the_analysis_quotes_the_paper_from_the_data_file():
    for m in ("avoiding", "overtaking"):
        t = reference.paper_table(m)
        assert analysis.PAPER_NOMINAL_JW[m] == t.nominal_jw
        assert analysis.PAPER_NOMINAL_SIGNAL[m]["freeplay"] == t.nominal_line("freeplay")


def _flips_by_brute_force(jw: np.ndarray, axis: int) -> int:
    feasible = np.isfinite(jw)
    n = 0
    for s in range(9):
        for a, ca in enumerate(COORDS):
            for b, cb in enumerate(COORDS):
                step = [cb[k] - ca[k] for k in range(2)]
                if step[axis] == 1 and step[1 - axis] == 0 and feasible[s, a] != feasible[s, b]:
                    n += 1
    return n


def test_the_statistics_of_the_paper_s_overtaking_table():
    jw = reference.paper_table("overtaking").jw
    s = table_stats(jw)
    assert s.nominal_feasible_others == 8
    assert s.flips_freeplay == _flips_by_brute_force(jw, 0)
    assert s.flips_friction == _flips_by_brute_force(jw, 1)
    own = np.diag(jw)
    assert s.nominal_penalty[model_index(2, 0) - 1] == pytest.approx(32.148 / own[6] - 1)
    assert s.own_by_freeplay == (own[0], own[3], own[6])
    assert all(properties(s, "overtaking").values())


def test_a_diagonal_table_holds_only_the_flat_growths_of_avoiding():
    diag = np.full((9, 9), np.inf)
    np.fill_diagonal(diag, 2.0)
    s = table_stats(diag)
    assert s.nominal_feasible_others == 0 and math.isinf(s.worst_penalty)
    assert s.flips_freeplay == _flips_by_brute_force(diag, 0)
    av, ot = properties(s, "avoiding"), properties(s, "overtaking")
    assert not av["nominal_robust"] and not av["nominal_near_optimal"]
    assert av["freeplay_growth"] and av["friction_growth"]  # flat, as the paper's avoiding
    assert not ot["freeplay_growth"] and ot["friction_growth"]  # not the paper's 7.5
    # an optimiser that failed (no feasible own optimum) says nothing about the pattern
    assert not any(properties(table_stats(np.full((9, 9), np.inf)), "avoiding").values())


@pytest.mark.parametrize("fp_growth, like", [(3.0, False), (7.0, True), (9.0, True),
                                              (10.0, False)])
def test_growth_follows_the_own_optima(fp_growth, like):
    jw = np.full((9, 9), 10.0)
    for k, (i, j) in enumerate(COORDS):
        jw[k, k] = 10.0 * fp_growth ** (i / 2) * (1.0 + 0.1 * j)  # friction: +20 %
    s = table_stats(jw)
    assert s.growth_freeplay == pytest.approx(fp_growth)
    assert s.growth_friction == pytest.approx(1.2)
    assert properties(s, "overtaking")["freeplay_growth"] is like
    assert properties(s, "overtaking")["friction_growth"]  # 1.2 against the paper's 1.01
    assert agreement(jw, reference.paper_table("avoiding").jw) == 81


def test_the_verdict_counts_properties_then_agreement():
    base = Standing(held=2, agreement=60, n_properties=10)
    step = AGREEMENT_STEP
    assert verdict(Standing(3, 60 - step + 1, 10), base) == "toward"
    assert verdict(Standing(3, 60 - step, 10), base) == "no clear change"  # more held, worse
    assert verdict(Standing(1, 60 + step - 1, 10), base) == "away"
    assert verdict(Standing(2, 60 + step, 10), base) == "toward"
    assert verdict(Standing(2, 60 - step, 10), base) == "away"
    assert verdict(Standing(2, 61, 10), base) == "no clear change"
    assert Standing(10, 0, 10).reproduces and len(PROPERTIES) == 5


# --- variants and their runs ----------------------------------------------------------------------
def test_the_default_variant_builds_the_reproduction_s_runs():
    for m in ("avoiding", "overtaking"):
        assert [DEFAULT.spec(m, c) for c in grid_cells()] == [manoeuvre_spec(m, c)
                                                              for c in grid_cells()]
    # so the reproduction's checkpoint keys are unchanged: the default model's dict is as before
    assert set(model_dict(manoeuvre_spec("avoiding", grid_cells()[4]))) == {
        "track", "speed_kmh", "freeplay_rad", "friction_nm", "friction_static_nm",
        "a_y_limit_mps2"}


def test_a_variant_changes_what_it_names_and_keys_it():
    v = by_name(ABLATIONS)
    cell = grid_cells()[8]
    ksc = v["centring_1000"].spec("overtaking", cell)
    assert ksc.steering.centring_stiffness_nm_per_rad == 1000.0
    assert ksc.steering.friction_static_nm == cell.friction_nm
    assert model_dict(ksc)["steering.centring_stiffness_nm_per_rad"] == 1000.0
    margin = v["a_y_margin"]
    assert margin.spec("avoiding", cell, optimise=True).criterion.a_y_limit_mps2 == 3.6
    assert margin.spec("avoiding", cell).criterion.a_y_limit_mps2 == 4.0
    torque = TORQUE_VARIANTS[1].spec("avoiding", cell)
    assert torque.excitation == "torque" and torque.vehicle.model == "twin_track"
    assert model_dict(torque)["excitation"] == "torque"
    assert math.isfinite(torque.psi_max_rad)
    assert v["slower"].speed_kmh("avoiding") == 35.0
    assert v["stiff"].base_steering().damping_ratio == pytest.approx(
        se.SteeringParams().damping_ratio)


@pytest.mark.parametrize("kwargs, field", [
    ({"steering": (("gear_ratoi", 20.0),)}, "gear_ratoi"),
    ({"steering": (("freeplay_rad", 0.1),)}, "freeplay_rad"),
    ({"steering": (("gear_ratio", 500.0),)}, "gear_ratio"),
    ({"vehicle": "bus"}, "vehicle"),
    ({"speeds_kmh": (("slalom", 30.0),)}, "speeds_kmh"),
    ({"excitation": "force"}, "excitation"),
    ({"optimiser": "bayes"}, "optimiser"),
    ({"optimise_a_y_limit_mps2": 0.0}, "a_y_limit_mps2"),
])
def test_a_bad_variant_names_its_field(kwargs, field):
    with pytest.raises((ValueError, TypeError), match=field):
        Variant("bad", "x", **kwargs)


def test_torque_signals_reach_the_kernel_as_simulate_gives_them():
    spec = TORQUE_VARIANTS[0].spec("avoiding", grid_cells()[4])
    fam = TORQUE_VARIANTS[0].family("avoiding")
    assert isinstance(fam, TorquePulseFamily) and isinstance(fam.bounds, TorqueBounds)
    x = fam.decode(np.full((1, 6), 0.6))
    assert fam.bounds.amplitude_min_nm <= x[0, 1] <= fam.bounds.amplitude_max_nm
    sig = fam.signal(x[0])
    assert isinstance(sig, TorquePulse) and fam.names[1] == "a1_nm"
    n_seg = control_segments([spec], 0.01)
    ev = evaluate(sample_rows(fam, x, n_seg, 0.01), [spec], 0.01, 1e-3)
    run = se.simulate_batch([sig], [spec], signal_dt=0.01, record=False)
    assert ev.jw[0] == run.jw[0] or (math.isinf(ev.jw[0]) and math.isinf(run.jw[0]))
    assert ev.terms[0, 0] == run.terms["steering"][0]
    with pytest.raises(ValueError, match="a1_nm"):
        TorquePulse(0.0, 500.0, 0.5, 2.0, 1.0, 0.5)


def test_the_grid_plus_simplex_is_deterministic_and_no_worse_than_its_grid():
    spec = make_spec("iso3888-2")
    fam = TwoPulseFamily(DEFAULT.family("avoiding").bounds)
    problem = Problem(spec=spec, family=fam, label="nominal")
    a, b = (optimise_grid_simplex([problem], TINY_SIMPLEX)[0] for _ in range(2))
    assert np.array_equal(a.params, b.params)
    grid = coarse_grid(6, TINY_SIMPLEX.levels)
    assert grid.shape == (64, 6) and set(np.unique(grid)) == {0.25, 0.75}
    n_seg = control_segments([spec], 0.01)
    best_grid = evaluate(sample_rows(fam, fam.decode(grid), n_seg, 0.01), [spec] * 64
                         ).rank_value.min()
    assert a.rank <= best_grid
    assert a.evaluations <= 64 + TINY_SIMPLEX.max_evaluations + 1


@pytest.fixture(scope="module")
def variant_runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("variants")
    variants = [by_name(ABLATIONS)["a_y_margin"], by_name(ABLATIONS)["paper_precision"],
                TORQUE_VARIANTS[0]]
    logs: list[str] = []
    run_variants(variants, out, "ablations", command="test variants", log=logs.append,
                 config=TINY, polish=TINY_POLISH, polish_rounds=2, simplex=TINY_SIMPLEX)
    return out, variants, logs


def test_each_variant_writes_its_own_folder_and_cache(variant_runs):
    out, variants, logs = variant_runs
    for v in variants:
        folder = out / "ablations" / v.name
        data = json.loads((folder / "fig12_avoiding.json").read_text())
        assert data["variant"]["name"] == v.name
        assert (folder / "cache" / "fig12_overtaking.json").is_file()
        assert not list(folder.glob("*.png"))
    simplex = json.loads((out / "ablations" / "paper_precision" / "fig12_avoiding.json")
                         .read_text())
    assert [s["stage"] for s in simplex["stages"]] == ["optimised", "polish 1"]
    torque = json.loads((out / "ablations" / "torque_single_track" / "fig12_avoiding.json")
                        .read_text())
    assert "a1_nm" in torque["cells"][0]["params"]
    assert any("optimised 9 models" in s for s in logs)


def test_a_rerun_reuses_every_variant_s_cache(variant_runs):
    out, variants, _ = variant_runs
    before = (out / "ablations" / "a_y_margin" / "fig12_avoiding.json").read_text()
    logs: list[str] = []
    run_variants(variants, out, "ablations", command="test variants", log=logs.append,
                 config=TINY, polish=TINY_POLISH, polish_rounds=2, simplex=TINY_SIMPLEX)
    assert not [s for s in logs if "optimised" in s or "polish round" in s]
    after = json.loads((out / "ablations" / "a_y_margin" / "fig12_avoiding.json").read_text())
    assert after["jw_signal_by_model"] == json.loads(before)["jw_signal_by_model"]


def test_the_comparison_reads_every_written_table(variant_runs, tmp_path):
    out, variants, _ = variant_runs
    assert comparison(out, "ablations", variants) is None  # no default tables in out
    default = Path(__file__).resolve().parents[1] / "results" / "paper"
    if not (default / "fig12_avoiding.json").is_file():
        pytest.skip("results/paper is not in this checkout")
    cmp = comparison(out, "ablations", [*variants, by_name(ABLATIONS)["stiff"]], default)
    assert cmp is not None and [r.name for r in cmp.rows] == [v.name for v in variants]
    assert cmp.missing == ["stiff"]
    for r in cmp.rows:
        jw = json.loads((out / "ablations" / r.name / "fig12_overtaking.json").read_text())
        assert r.stats["overtaking"].feasible == sum(v != "∞" for row in
                                                     jw["jw_signal_by_model"] for v in row)
        assert cmp.verdicts[r.name] == verdict(r.standing, cmp.default.standing)
    page = comparison_markdown(cmp, "t", "cmd")
    assert "| paper | 8 |" in page and "Not computed yet: stiff." in page
