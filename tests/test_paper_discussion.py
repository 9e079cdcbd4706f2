"""results/paper/README.md's discussion (issue 25): generated from the written tables of every
part, its sentences following the numbers, a part not yet computed named as such; the
side-by-side page; the torque answer and the recommendation on synthetic results."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from experiments.paper import discussion, recommendation, sidebyside, torque
from experiments.paper.ablations import comparison, comparison_json
from experiments.paper.cells import grid_cells, model_index
from experiments.paper.fidelity import TableStats, properties, table_stats
from experiments.paper.reference import paper_table
from experiments.paper.variants import ABLATIONS
from experiments.reproduce import reproduce_paper

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "results" / "paper"


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    """The committed reproduction replayed from its caches into a copy, README included."""
    if not (PAPER / "cache" / "fig12_overtaking.json").is_file():
        pytest.skip("results/paper is not in this checkout")
    out = tmp_path_factory.mktemp("paper") / "paper"
    shutil.copytree(PAPER, out)
    (out / "README.md").unlink()
    logs: list[str] = []
    reproduce_paper(out, progress=False, command="test replay", log=logs.append)
    return out, (out / "README.md").read_text(encoding="utf-8"), logs


def test_the_replay_writes_the_readme_and_the_side_by_side_page(replay):
    out, text, logs = replay
    assert not [s for s in logs if "optimised 9 models" in s]  # a replay: nothing optimised
    assert "$" not in text.replace("$$", "")  # every placeholder filled
    page = (out / sidebyside.NAME).read_text(encoding="utf-8")
    assert page.count("| 9 | 0.10 | 8.10 |") == 2  # both manoeuvres, block No 9
    assert "Made by `test replay`" in page


def test_the_ablation_table_of_the_readme_is_the_ablation_page_s(replay):
    out, text, _ = replay
    cmp = comparison(out, "ablations", ABLATIONS)
    assert cmp is not None
    for row in cmp.rows:
        held = [sum(properties(row.stats[m], m).values()) for m in ("avoiding", "overtaking")]
        line = next(x for x in text.splitlines() if x.startswith(f"| {row.name} |"))
        cells = [c.strip() for c in line.split("|")[1:-1]]
        assert cells[2:4] == [str(held[0]), str(held[1])]
        assert cells[5] == str(row.standing.agreement) and cells[6] == cmp.verdicts[row.name]
    data = comparison_json(cmp, "t")
    assert [r["name"] for r in data["rows"]] == [r.name for r in cmp.rows]


def test_the_statistics_rows_follow_the_tables(replay):
    out, text, _ = replay
    jw = json.loads((out / "fig12_overtaking.json").read_text())["jw_signal_by_model"]
    ours = table_stats(np.array([[float("inf") if v == "∞" else float(v) for v in r]
                                 for r in jw]))
    line = next(x for x in text.splitlines() if x.startswith("| No 1 feasible on the other 8"))
    cells = [c.strip() for c in line.split("|")[1:-1]]
    assert cells[3:5] == [str(ours.nominal_feasible_others),
                          str(table_stats(paper_table("overtaking").jw).nominal_feasible_others)]
    flips = next(x for x in text.splitlines() if x.startswith("| flips freeplay / friction"))
    assert f"| {ours.flips_freeplay} / {ours.flips_friction} |" in flips


def test_a_part_not_computed_is_named(tmp_path, replay):
    out, _, _ = replay
    bare = tmp_path / "paper"
    shutil.copytree(out, bare, ignore=shutil.ignore_patterns("preset", "preset.*", "torque",
                                                             "torque.*", "recommendation*"))
    logs: list[str] = []
    reproduce_paper(bare, progress=False, command="test bare", log=logs.append)
    text = (bare / "README.md").read_text(encoding="utf-8")
    assert "Not computed yet: `steer-env reproduce-paper --parts preset`" in text
    assert "Not computed yet: `steer-env reproduce-paper --parts recommendation`" in text
    assert "The torque excitation is not computed yet." in text


def _effect(flips_fp: int, flips_fr: int, g_fp: float, g_fr: float, nom_fr: float,
            nom_fp: float) -> torque.Effect:
    s = TableStats(81, 9, 8, (0.0,) * 8, (1.0,) * 3, (1.0,) * 3, g_fp, g_fr, flips_fp,
                   flips_fr, 54)
    return torque.Effect(s, nom_fr, nom_fp)


def test_the_torque_answer_counts_the_measures_friction_wins():
    assert _effect(3, 30, 1.0, 1.1, np.inf, 1.2).answer == "yes"
    assert _effect(3, 30, 1.2, 1.1, 1.0, 1.2).answer == "partly"
    assert _effect(30, 3, 1.2, 1.1, 1.0, 1.2).answer == "no"
    jw = np.full((9, 9), 2.0)
    jw[0, model_index(0, 2)] = 3.0
    jw[0, model_index(2, 0)] = np.inf
    assert torque.nominal_effects(jw) == (1.5, np.inf)
    eff = {("single_track", "torque", "avoiding"): _effect(3, 30, 1.0, 1.1, 2.0, 1.0),
           ("single_track", "angle", "avoiding"): _effect(30, 3, 1.1, 1.0, 1.0, 2.0)}
    assert discussion._torque_summary(eff) == (1, 0, 1)
    assert "single_track avoiding: yes under torque" in torque.answer_sentence(eff)


def test_the_most_robust_signal_is_the_most_feasible_then_the_cheapest():
    own = np.full(9, 2.0)
    a = recommendation.Candidate("No 1", "", np.full(9, 2.2), own)
    b = recommendation.Candidate("No 7", "", np.r_[np.full(8, 2.0), np.inf], own)
    c = recommendation.Candidate("robust-worst", "", np.full(9, 2.4), own)
    ranked = sorted([b, c, a], key=recommendation.robustness_key)
    assert [x.name for x in ranked] == ["No 1", "robust-worst", "No 7"]
    assert a.mean_ratio == pytest.approx(1.1) and b.feasible == 8
    assert recommendation.advice_holds(ranked) and not recommendation.advice_holds([c, a])


def test_the_fig12_candidates_are_the_rows_of_the_table(replay):
    out, _, _ = replay
    from experiments.paper.summary import load_fig12

    s = load_fig12(out, "overtaking")
    cands = recommendation.fig12_candidates(s)
    assert [c.name for c in cands] == [f"No {c.no}" for c in grid_cells()]
    assert np.array_equal(cands[3].jw, s.jw[3]) and np.array_equal(cands[0].own, np.diag(s.jw))


def test_the_drift_sentence_is_the_linear_model_s():
    from steer_env.params import VehicleParams

    car = VehicleParams()
    d = discussion._drift_m(car, 80.0, 200.0)
    v = 80.0 / 3.6
    assert d == pytest.approx(0.5 * v * car.yaw_rate_gain(v) * 1e-4 * (200.0 / v) ** 2)
    assert re.match(r"\d", f"{d:.2f}")
