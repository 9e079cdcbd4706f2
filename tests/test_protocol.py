"""The benchmark protocol (issue 21): the splits, the metrics, the reference table and the
scorecard command, resumable and keyed by what each unit depends on."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from experiments import protocol
from experiments.reference import REFERENCE_DIR, Reference
from steer_env.quantities import FREEPLAY, FRICTION
from steer_env.tracks import TRACK_NAMES

ROOT = Path(__file__).resolve().parents[1]


def _box(c):
    (f0, f1), (r0, r1) = FREEPLAY.default_range, FRICTION.default_range
    return f0 <= c.freeplay_rad <= f1 and r0 <= c.friction_nm <= r1


@pytest.mark.parametrize("track", TRACK_NAMES)
def test_the_splits_are_what_the_protocol_says(track):
    s = protocol.by_split(track)
    assert [len(s[k]) for k in protocol.SPLITS] == [16, 9, 8, 128]
    grid = set(s["grid"])
    assert all(_box(c) for c in s["train"]) and all(_box(c) for c in s["held_out"])
    assert not grid & set(s["held_out"])
    assert not any(_box(c) for c in s["out_of_range"])
    assert max(c.freeplay_rad for c in s["out_of_range"]) == pytest.approx(0.3)
    assert max(c.friction_nm for c in s["out_of_range"]) == pytest.approx(30.0)
    assert protocol.split_cells(track, "train") == s["train"]  # published: drawn the same
    assert len(set(protocol.all_cells(track))) == len(protocol.all_cells(track)) == 161
    with pytest.raises(ValueError, match="split"):
        protocol.split_cells(track, "test")


def test_the_score_and_the_margin():
    assert protocol.score(200.0, True, 100.0) == 0.5
    assert protocol.score(50.0, True, 100.0) == 2.0  # better than every open-loop signal
    assert protocol.score(np.inf, False, 100.0) == 0.0
    assert protocol.score(10.0, False, 100.0) == 0.0
    assert protocol.margin_success(True, 0.05) and not protocol.margin_success(True, 0.049)
    assert not protocol.margin_success(False, 0.5) and not protocol.margin_success(True, None)


def test_the_aggregate_is_rliables_iqm_with_an_interval():
    rng = np.random.default_rng(0)
    scores = rng.random((5, 12))
    ok = scores > 0.1
    a = protocol.aggregate("grid", scores, ok, ok & (scores > 0.5), [[0.1] * 12] * 5,
                           [[1.0] * 12] * 5, [[3.5] * 12] * 5)
    s = np.sort(scores.ravel())
    q = len(s) // 4
    assert a.iqm == pytest.approx(s[q:len(s) - q].mean())
    assert a.ci_low < a.iqm < a.ci_high
    assert a.success == pytest.approx(ok.mean()) and a.n_seeds == 5 and a.n_cells == 12
    one = protocol.aggregate("grid", scores[:1], ok[:1], ok[:1], [[0.1] * 12], [[1.0] * 12],
                             [[3.5] * 12])
    assert one.ci_low == one.iqm == one.ci_high
    prof = protocol.performance_profile(scores, np.linspace(0, 1, 11))
    assert prof[0] == 1.0 and np.all(np.diff(prof) <= 0.0)


def test_the_interval_is_the_same_on_every_call_and_leaves_numpys_state_alone():
    """Reproducible: the bootstrap interval depends on the scores and the seed only (rliable
    draws from NumPy's global generator; aggregate seeds it and gives it back)."""
    scores = np.random.default_rng(1).random((5, 9))
    ok = np.ones_like(scores, dtype=bool)
    args = ("grid", scores, ok, ok, [[0.1] * 9] * 5, [[1.0] * 9] * 5, [[3.5] * 9] * 5)
    np.random.seed(123)  # noqa: NPY002 (the global generator is what is checked)
    before = np.random.random()  # noqa: NPY002
    np.random.seed(123)  # noqa: NPY002
    first = protocol.aggregate(*args)
    assert np.random.random() == before  # noqa: NPY002 (the caller's state is untouched)
    again = protocol.aggregate(*args)
    assert (first.ci_low, first.ci_high) == (again.ci_low, again.ci_high)
    other = protocol.aggregate(*args, seed=1)
    assert (other.ci_low, other.ci_high) != (first.ci_low, first.ci_high)


@pytest.mark.parametrize("track", TRACK_NAMES)
def test_the_committed_reference_covers_every_cell(track):
    ref = Reference.load(track)
    for cell in protocol.all_cells(track):
        jw = ref.jw_ref(cell)
        assert jw is None or (np.isfinite(jw) and jw > 0.0)
    feasible = [d for d in ref.d_min_m.values() if d is not None]
    # the v2 reward sees every clearance above its 0.1 mm floor: every reference is above it
    assert min(feasible) > 1e-4


def test_a_bad_reference_file_is_refused_naming_it(tmp_path):
    (tmp_path / "overtaking.json").write_text('{"cells": [{"jw_ref": -1}]}')
    with pytest.raises(ValueError, match=r"overtaking\.json"):
        Reference.load("overtaking", tmp_path)
    with pytest.raises(ValueError, match="steer-env reference"):
        Reference.load("iso3888-1", tmp_path)


def _score(out, methods, splits=("grid",)):
    from experiments.score import parse_methods, run_score, write_outputs

    logs: list[str] = []
    res = run_score("iso3888-2", parse_methods(methods, "iso3888-2"), out, splits=splits,
                    log=logs.append)
    paths = write_outputs(res, out, "test score")
    return res, json.loads(paths["json"].read_text()), logs


def test_score_runs_resumes_and_recomputes_what_changed(tmp_path, monkeypatch):
    """Two methods on the grid: the driver and a module:function policy. A rerun takes every
    unit from the cache; a changed policy source recomputes its units only; a corrupt unit is a
    warning naming it, and is recomputed."""
    pol = tmp_path / "mypol.py"
    pol.write_text("import numpy as np\n\ndef act(obs):\n    return np.zeros(1)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "score"
    res, data, _ = _score(out, ["driver", "mypol:act"])
    assert res.computed == 18 and res.cached == 0
    by = {m["name"]: m for m in data["methods"]}
    assert by["mypol:act"]["splits"]["grid"]["success"] == 0.0  # straight into the cones
    assert by["driver"]["splits"]["grid"]["success"] > 0.5
    assert all(c["d_min_m"] is None or c["d_min_m"] > 0 for c in by["driver"]["cells"])
    res2, data2, _ = _score(out, ["driver", "mypol:act"])
    assert res2.computed == 0 and res2.cached == 18
    assert data2["methods"] == data["methods"]
    pol.write_text("import numpy as np\n\ndef act(obs):\n    return np.zeros(1)  # edited\n")
    res3, _, _ = _score(out, ["driver", "mypol:act"])
    assert res3.computed == 9 and res3.cached == 9
    unit = next((out / "units" / "driver").rglob("*.json"))
    unit.write_text('{"key": ')
    res4, _, logs = _score(out, ["driver", "mypol:act"])
    assert res4.computed == 1 and any(str(unit) in line for line in logs)


def test_a_run_directory_scores_like_the_grid_and_groups_its_seeds(tmp_path):
    """Two tiny PPO runs of one method: grouped as two seeds (the interval is over them), each
    cell's outcome the grid's for the same run."""
    from agents.train import train
    from experiments import grid

    tiny = {"n_envs": 2, "n_steps": 32, "batch_size": 32, "n_epochs": 1, "curriculum": None}
    runs = []
    for s in (0, 1):
        run = tmp_path / f"ppo_tiny_s{s}"
        train("ppo", "steer_env/ISO3888-2-v2", run, timesteps=64, seed=s, overrides=tiny,
              eval_every=0, eval_episodes=1, progress=False)
        runs.append(str(run))
    _, data, _ = _score(tmp_path / "score", runs)
    (m,) = data["methods"]
    assert m["name"] == "ppo_tiny" and len(m["members"]) == 2
    assert m["splits"]["grid"]["n_seeds"] == 2
    assert m["members"][0]["training"]["timesteps"] == 64
    g = grid.run_grid(grid.GridSpec("iso3888-2"), [runs[0]], tmp_path / "g", progress=False)
    mine = {(c["freeplay_rad"], c["friction_nm"]): c for c in m["cells"]
            if c["member"] == "ppo_tiny_s0"}
    for r in g.rows:
        c = mine[(r["freeplay_rad"], r["friction_nm"])]
        assert c["success"] == r["success_rate"]
        if r["success_rate"]:
            assert c["jw"] == pytest.approx(r["jw"], rel=1e-12)


def test_a_zip_needs_trust_and_unknown_methods_are_named(tmp_path):
    from experiments.score import parse_methods

    with pytest.raises(ValueError, match="trust-pickle"):
        parse_methods([f"zip:{tmp_path / 'x.zip'}"], "overtaking")
    with pytest.raises(ValueError, match="no-such"):
        parse_methods(["no-such"], "overtaking")
    with pytest.raises(ValueError, match="given twice"):
        parse_methods(["a=driver,driver"], "overtaking")
    with pytest.raises(ValueError, match="not an id of track 'overtaking'"):
        parse_methods(["driver"], "overtaking", env_id="steer_env/ISO3888-2-v2")
    with pytest.raises(ValueError, match="unknown: allowed"):
        parse_methods(["driver"], "monza")


def test_a_task_takes_only_its_track_and_its_shipped_runs(tmp_path):
    """A run of another track is refused; the torque task's shipped methods are its finished
    torque runs only (the named controllers steer by angle)."""
    import shutil

    from agents.shipped import RUNS
    from experiments.leaderboard import shipped_methods
    from experiments.score import parse_methods
    from steer_env.envs.registry import TORQUE_ID

    src = next(p for p in sorted((REFERENCE_DIR.parent / "agents").glob("*overtaking*"))
               if (p / "train.json").is_file())
    with pytest.raises(ValueError, match="trained on"):
        parse_methods([str(src)], "iso3888-2")
    torque = [r for r in RUNS if r.env_id == TORQUE_ID][:2]
    assert torque, "no shipped torque runs"
    for r, complete in zip(torque, (True, False), strict=True):
        run = tmp_path / r.name
        shutil.copytree(src, run)
        meta = json.loads((run / "train.json").read_text())
        (run / "train.json").write_text(json.dumps({**meta, "complete": complete}))
    specs = shipped_methods("iso3888-2-torque", tmp_path)
    assert specs == [f"{torque[0].method}={tmp_path / torque[0].name}"]
    assert "driver" in shipped_methods("iso3888-2", tmp_path)


def test_freeplay_against_friction_reads_the_axes():
    """axis_effects on a made-up method: Jw ratios at the grid's far corners of each axis and
    the reach along each axis (the first failure ends it)."""
    from experiments.leaderboard import axis_effects

    cells = [((0.0, 0.0), 1, 2.0), ((0.1, 0.0), 1, 3.0), ((0.15, 0.0), 1, 4.0),
             ((0.2, 0.0), 0, None), ((0.25, 0.0), 1, 9.0), ((0.0, 8.1), 0, None),
             ((0.0, 4.05), 1, 2.5), ((0.05, 4.05), 0, None)]
    m = {"cells": [{"member": "a_s0", "freeplay_rad": fp, "friction_nm": fr, "success": ok,
                    "jw": math.inf if jw is None else jw} for (fp, fr), ok, jw in cells]}
    e = axis_effects(m)
    assert e == {"freeplay_jw_ratio": 1.5, "friction_jw_ratio": math.inf,
                 "freeplay_reach_rad": 0.15, "friction_reach_nm": 4.05}
    m["cells"].append({**m["cells"][0], "member": "a_s1", "success": 0, "jw": math.inf})
    assert axis_effects(m)["freeplay_jw_ratio"] is None  # a seed fails the nominal cell


def test_the_leaderboard_reads_its_numbers_back_from_the_scores(tmp_path):
    """Every ratio on the leaderboard page is the score.json's (one metric, one definition)."""
    from experiments.leaderboard import leaderboard_text

    out = tmp_path / "score"
    _, data, _ = _score(out, ["driver", "optimum-cell"], splits=("grid", "held_out"))
    text = leaderboard_text([data], "test leaderboard")
    for m in data["methods"]:
        for s in ("grid", "held_out"):
            a = m["splits"][s]
            assert protocol.iqm_text(a) in text
            assert f"{100 * a['success']:.0f}% / {100 * a['margin_success']:.0f}%" in text
    # every Jw on the page has the clearance and a_ymax beside it
    import re

    assert re.findall(r"Jw [0-9.e+]+", text)
    assert not re.findall(r"Jw [0-9.e+]++(?!, d_min [0-9.]+ cm, a_ymax [0-9.]+)", text)
    opt = next(m for m in data["methods"] if m["name"] == "optimum-cell")
    assert opt["splits"]["grid"]["iqm"] <= 1.0 + 1e-9  # the reference is the best found


def test_the_protocol_page_states_the_splits():
    text = protocol.docs()
    for s in protocol.SPLITS:
        assert s in text
    assert str(protocol.TRAIN_SEED) in text


def test_the_reference_dir_is_committed_for_every_track():
    assert sorted(p.stem for p in REFERENCE_DIR.glob("*.json")) == sorted(TRACK_NAMES)


@pytest.mark.parametrize("task", ["overtaking", "iso3888-2-torque"])
def test_score_reproduces_the_committed_scorecard(tmp_path, task):
    """The committed scorecard is what ``steer-env score`` gives: a shipped run's first seed,
    scored afresh on the grid split, has its committed cells exactly (every float bitwise)."""
    from experiments.score import parse_methods, run_score, write_outputs

    path = ROOT / "results" / "scores" / task / "score.json"
    if not path.is_file():
        pytest.skip(f"{path} is not in this checkout")
    data = json.loads(path.read_text())
    method = next(m for m in data["methods"] if m["members"][0]["kind"] != "named")
    member = method["members"][0]
    res = run_score(task, parse_methods([f"{method['name']}={ROOT / member['source']}"], task),
                    tmp_path, splits=["grid"], log=lambda line: None)
    fresh = json.loads(write_outputs(res, tmp_path, "test")["json"].read_text())
    grid = {(c.freeplay_rad, c.friction_nm) for c in protocol.split_cells(data["track"], "grid")}

    def cells(m):
        return {(c["freeplay_rad"], c["friction_nm"]): c for c in m["cells"]
                if c["member"] == member["label"] and (c["freeplay_rad"], c["friction_nm"]) in grid}

    assert len(grid) == 9 and cells(fresh["methods"][0]) == cells(method)


def _committed_scorecards() -> list[dict]:
    """Every task's committed results/scores/<task>/score.json."""
    return [json.loads(f.read_text())
            for f in sorted((ROOT / "results" / "scores").glob("*/score.json"))]


def test_the_leaderboard_sentences_name_the_best_and_who_finishes_the_most():
    """results/README.md's leaderboard lines: the best method's grid IQM as the table shows it,
    and the out-of-range leader named apart only when it is another method."""
    from experiments.leaderboard import best_rows, headline_sentences

    scores = _committed_scorecards()
    sentences = headline_sentences(scores)
    assert len(sentences) == len(scores) >= 4
    for data, text in zip(scores, sentences, strict=True):
        label, m = best_rows(data, "grid")[0]
        assert f"**{label}** {protocol.iqm_text(m['splits']['grid'])}" in text
        assert f"the most, {label}," not in text
        assert ("the most of any method" in text) != ("; the most, " in text)


def test_the_readme_headline_cites_the_committed_scorecards():
    """The headline in README.md is written from the leaderboard: every IQM it cites with an
    interval is one of the committed scorecards' (a method's split, shown as iqm_text)."""
    import re

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    head = text[text.index("<!-- section: overview -->"):text.index("## What is in the box")]
    cited = re.findall(r"\d\.\d{3}\s+\[\d\.\d{3},\s+\d\.\d{3}\]", head)
    assert len(cited) >= 4
    shown = {protocol.iqm_text(a) for data in _committed_scorecards()
             for m in data["methods"] for a in m["splits"].values()}
    for c in cited:
        assert re.sub(r"\s+", " ", c) in shown, c
