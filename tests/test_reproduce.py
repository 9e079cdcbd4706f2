"""``steer-env reproduce``: the pipeline on one track's 2x2 grid (paper stage from a copied cache,
two controllers and, with the rl extra, one shipped agent) into tmp_path; the README's table and
its generated sentences against the grid's numbers; the headline's templates on synthetic
grids; the CLI."""

from __future__ import annotations

import importlib.util
import json
import math
import re
import shutil
from pathlib import Path

import pytest
from scipy.stats import trim_mean

from experiments import headline, protocol, reproduce, results_readme, tables
from experiments.cli import build_parser, main
from experiments.reference import Reference
from steer_env.quantities import Cell

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "results" / "paper"
AGENT = "ppo_overtaking_v2_s0"
HAVE_RL = all(importlib.util.find_spec(m) is not None for m in ("torch", "stable_baselines3"))
FP, FR = (0.0, 0.05), (0.0, 4.05)


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    if not (PAPER / "cache" / "fig12_overtaking.json").is_file():
        pytest.skip("results/paper/cache is not in this checkout")
    out = tmp_path_factory.mktemp("results")
    shutil.copytree(PAPER, out / "paper")  # the committed cache: the paper stage is a replay
    logs: list[str] = []
    res = reproduce.run_reproduce(out, tracks=["overtaking"],
                                  controllers=["optimum-nominal", "driver"],
                                  agents=[AGENT] if HAVE_RL else [],
                                  agents_dir=ROOT / "results" / "agents", freeplay_rad=FP,
                                  friction_nm=FR, progress=False, command="test reproduce",
                                  log=logs.append)
    return out, res, logs


def _rows(out: Path) -> dict[tuple[str, float, float], dict]:
    data = json.loads((out / "grid" / "overtaking" / "grid.json").read_text())
    return {(r["controller"], r["freeplay_rad"], r["friction_nm"]): r for r in data["rows"]}


def test_pipeline_writes_every_stage(job):
    out, res, logs = job
    assert (out / "paper" / "README.md").is_file()
    assert (out / "grid" / "overtaking" / "grid.json").is_file()
    assert (out / "grid" / "overtaking" / "grid_overview.png").stat().st_size > 0
    assert res.readme == out / "README.md" and res.figure.stat().st_size > 0
    assert [s for s in logs if s.startswith("[reproduce")] == [
        "[reproduce 1/3] paper reproduction -> " f"{out / 'paper'} (cached in "
        f"{out / 'paper' / 'cache'})",
        f"[reproduce 2/3] grid overtaking: {2 + HAVE_RL} controllers x 2 x 2 cells -> "
        f"{out / 'grid' / 'overtaking'}",
        f"[reproduce 3/3] headline -> {out / 'README.md'}"]
    assert res.walls["paper"] < 60.0  # replayed from the cache
    # atomic writes leave no temporary files; the job's lock file stays (like a run's)
    assert [p.name for p in out.glob(".*")] == [".lock"]


def test_readme_table_first_then_links(job):
    out, res, _ = job
    text = res.readme.read_text()
    assert text.index("## Headline") < text.index("![headline](headline.png)") \
        < text.index("| track | controller |") < text.index("## Detailed results")
    assert "[The paper reproduction (Fig. 12, Fig. 10, speeds)](paper/README.md)" in text
    assert "(grid/overtaking/grid.md)" in text
    rows = _rows(out)
    nominal_ok = sum(rows[("optimum-nominal", fp, fr)]["success_rate"] == 1.0
                     for fp in FP for fr in FR)
    assert f"| overtaking | optimum-nominal | open-loop | {nominal_ok} of 4 |" in text
    if HAVE_RL:
        assert f"| overtaking | {AGENT} (PPO, randomised, from scratch) | closed-loop (RL " \
               "agent) |" in text


def test_generated_sentences_match_the_numbers(job):
    out, res, _ = job
    text = res.readme.read_text()
    rows = _rows(out)
    cells = [(fp, fr) for fp in FP for fr in FR]
    ok = {n: [c for c in cells if rows[(n, *c)]["success_rate"] == 1.0]
          for n in ("optimum-nominal", "driver")}
    fails = [c for c in cells if c not in ok["optimum-nominal"]]
    assert fails  # Fig. 12: the nominal overtaking signal breaks with freeplay
    drv = ok["driver"]
    ref = Reference.load("overtaking")
    scores = [protocol.score(rows[("driver", *c)]["jw"], c in drv,
                             ref.jw_ref(Cell(80.0, 1.0, *c))) for c in cells]
    iqm = float(trim_mean(scores, 0.25))
    closed = "4 (driver)" + (f" and 4 ({AGENT})" if HAVE_RL and all(
        rows[(AGENT, *c)]["success_rate"] == 1.0 for c in cells) else "")
    if HAVE_RL and closed == "4 (driver)":
        pytest.skip("the agent does not finish every cell: covered by the synthetic tests")
    sentence = (f"**overtaking** (80 km/h, 4 cells): closed-loop control finishes {closed} of 4 "
                f"cells where the nominal open-loop optimum finishes {len(ok['optimum-nominal'])}")
    assert sentence in text
    assert f"IQM scores {iqm:.3f} (driver, d_min" in text
    if len(drv) == 4:  # the driver finishes every cell: "yes"
        assert res.finding.verdict == "yes"
        assert (f"Closed-loop control removes the open-loop optimum's freeplay sensitivity on "
                f"this grid: the nominal open-loop optimum breaks on {len(fails)} of the 4 "
                "cells (all of them with freeplay > 0)") in text
        assert f"the driver {len(fails)} of {len(fails)}" in text


def test_rerun_is_cached(job, tmp_path):
    out, res, _ = job
    logs: list[str] = []
    grid_json = (out / "grid" / "overtaking" / "grid.json").read_bytes()
    again = reproduce.run_reproduce(out, tracks=["overtaking"], controllers=["optimum-nominal",
                                                                             "driver"],
                                    agents=[AGENT] if HAVE_RL else [],
                                    agents_dir=ROOT / "results" / "agents", freeplay_rad=FP,
                                    friction_nm=FR, progress=False, command="test reproduce",
                                    log=logs.append)
    assert f"  overtaking: 0 units computed, {4 * (2 + HAVE_RL)} from the cache" in logs
    strip = re.compile(r"(commit `[^`]*`, [^)]*\)|Stage wall times.*)")
    assert strip.sub("", again.readme.read_text()) == strip.sub("", res.readme.read_text())
    # Done when (issue 23): a rerun rewrites grid.json bitwise (its invocation: grid_run.json)
    assert (out / "grid" / "overtaking" / "grid.json").read_bytes() == grid_json


def test_a_corrupt_frontier_grid_is_a_warning_and_the_readme_is_written(job, tmp_path):
    """Finding 7: a corrupt <track>_frontier/grid.json stopped reproduce at its last stage with
    a KeyError after headline.png was written but not README.md."""
    src, _, _ = job
    out = tmp_path / "results"
    shutil.copytree(src, out, ignore=shutil.ignore_patterns(".lock"))
    front = out / "grid" / "overtaking_frontier"
    front.mkdir()
    (front / "grid.md").write_text("# a frontier\n", encoding="utf-8")
    for corrupt in ('{"rows": []}', '{"spec": {"freeplay_rad": [], "friction_nm": [1]}}',
                    '{"spec": {"freeplay_rad": [0.1, NaN], "friction_nm": [1]}}', "{trunc"):
        (front / "grid.json").write_text(corrupt, encoding="utf-8")
        (out / "README.md").unlink()
        logs: list[str] = []
        res = reproduce.run_reproduce(out, tracks=["overtaking"],
                                      controllers=["optimum-nominal", "driver"],
                                      agents=[AGENT] if HAVE_RL else [],
                                      agents_dir=ROOT / "results" / "agents", freeplay_rad=FP,
                                      friction_nm=FR, progress=False,
                                      command="test reproduce", log=logs.append)
        warned = [s for s in logs if s.startswith("warning:")]
        assert len(warned) == 1 and str(front / "grid.json") in warned[0], (corrupt, logs)
        assert warned[0].endswith("the README does not link that sweep")
        text = res.readme.read_text()
        assert "robustness frontier" not in text and res.figure.is_file()


# --- the headline's templates on synthetic grids --------------------------------------------------
def _synthetic(finish: dict[str, set[tuple[float, float]]], jw: float = 2.0) -> list[dict]:
    rows = []
    for name, done in finish.items():
        for fp in FP:
            for fr in FR:
                ok = (fp, fr) in done
                rows.append({"controller": name, "track": "overtaking", "speed_kmh": 80.0,
                             "static_ratio": 1.0, "freeplay_rad": fp, "friction_nm": fr,
                             "success_rate": 1.0 if ok else 0.0,
                             "jw": (jw if name != "optimum-nominal" else 3.0) if ok
                             else math.inf, "d_min_m": 0.1 if ok else None,
                             "a_y_max_mps2": 3.0 if ok else None})
    return rows


ALL = {(fp, fr) for fp in FP for fr in FR}
NO_FP = {(0.0, fr) for fr in FR}


@pytest.mark.parametrize("finish, verdict, words", [
    ({"optimum-nominal": NO_FP, "driver": ALL, "ppo_x": ALL}, "yes",
     "every closed-loop controller finishes all of them: the driver 2 of 2 and the RL agents "
     "2 of 2"),
    ({"optimum-nominal": NO_FP, "driver": NO_FP | {(0.05, 0.0)}, "ppo_x": ALL}, "partly",
     "removes most of the open-loop optimum's freeplay sensitivity: the nominal open-loop "
     "optimum breaks on 2 of the 4 cells (all of them with freeplay > 0); of these, the driver "
     "1 of 2 and the RL agents 2 of 2"),
    ({"optimum-nominal": NO_FP, "driver": NO_FP}, "no", "does not remove"),
    ({"optimum-nominal": ALL, "driver": ALL}, "untested",
     "the nominal open-loop optimum finishes every cell"),
])
def test_templates_follow_the_numbers(finish, verdict, words):
    t = headline.summarise_track(_synthetic(finish), jw_ref=lambda cell: 1.0)
    f = headline.finding([t])
    assert f.verdict == verdict
    text = " ".join(results_readme.finding_sentences(f))
    assert words in text
    drv = t.get("driver")
    # jw 2 against a reference of 1: 0.5 on each finished cell, 0 elsewhere; IQM of the four
    scores = [0.5 if c in finish["driver"] else 0.0 for c in sorted(ALL)]
    assert drv.score_iqm == pytest.approx(trim_mean(scores, 0.25))
    if verdict != "untested":
        assert f"the driver {drv.score_iqm:.3f}" in text
    assert drv.finished == len(finish["driver"]) and drv.median_jw == 2.0
    assert drv.median_d_min_m == 0.1 and drv.median_a_y_max_mps2 == 3.0
    table = results_readme.comparison_table([t])
    assert f"| overtaking | driver | closed-loop (driver) | {drv.finished} of 4 |" in table
    assert f"| 2 | 10.0 | 3.00 | {tables.fmt_jw(drv.worst_jw)} | " \
           f"{drv.score_iqm:.3f} |" in table


def test_the_grid_score_is_the_protocols():
    """Without a given reference the track's reference table scores the grid, as on the
    leaderboard's grid split."""
    rows = _synthetic({"optimum-nominal": NO_FP, "driver": ALL}, jw=4.0)
    t = headline.summarise_track(rows)
    ref = Reference.load("overtaking")
    scores = [ref.jw_ref(Cell(80.0, 1.0, *c)) / 4.0 for c in sorted(ALL)]
    assert "results/reference/overtaking.json" in t.reference
    assert t.get("driver").score_iqm == pytest.approx(trim_mean(scores, 0.25))


def test_agents_need_a_run_and_the_rl_extra(tmp_path, monkeypatch):
    found, notes = reproduce.find_agents(["nobody"], tmp_path)
    assert found == [] and "nobody: no trained run" in notes[0]
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "stable_baselines3" else real(name, *a))
    found, notes = reproduce.find_agents([AGENT], ROOT / "results" / "agents")
    assert found == [] and len(notes) == 1
    assert "the rl extra is not installed (pip install 'steer-env[rl]')" in notes[0]


def test_cli_commands(tmp_path, capsys):
    parser = build_parser()
    assert parser.parse_args(["reproduce"]).func.__name__ == "run_main"
    assert parser.parse_args(["reproduce-paper"]).func.__name__ == "run_paper"
    argv = ["reproduce", "--out", str(tmp_path), "--tracks", "iso3888-2", "--controllers",
            "optimum-nominal", "driver", "--agents", "--freeplay-rad", "0", "0.1",
            "--friction-nm", "0", "--skip-paper", "--no-progress"]
    (tmp_path / "speed").mkdir()
    (tmp_path / "speed" / "README.md").write_text("# Speed benchmarks\n", encoding="utf-8")
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "steer-env reproduce:" in printed
    text = (tmp_path / "README.md").read_text()
    assert "Written by `steer-env reproduce (called from Python)`" in text
    assert "## Where the nominal open-loop optimum breaks" in text
    assert "(speed/README.md)" in text  # the speed benchmarks are linked where present
    with pytest.raises(SystemExit) as exc:
        main([*argv[:-1], "--freeplay-rad", "0.1", "0"])
    assert exc.value.code == 2 and "--freeplay-rad" in capsys.readouterr().err
