"""The Fig. 12 / Fig. 10 protocol: tables, checkpoints (resume), atomic writes, the CLI."""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from baselines.optimise import OptimiseConfig
from experiments import paper
from experiments.cli import main
from experiments.paper import protocol

TINY = OptimiseConfig(popsize=4, n_starts=1, max_generations=2, n_screen=4, patience=2,
                      min_restart_generations=1)
TINY_POLISH = OptimiseConfig(popsize=4, n_starts=1, max_generations=1, n_screen=0,
                             sigma0=0.05, min_restart_generations=10)


def _run(out: Path, seed: int = 0) -> paper.Fig12Result:
    return paper.run_fig12("avoiding", out, seed=seed, config=TINY, polish=TINY_POLISH,
                           polish_rounds=1, log=lambda _m: None)


@pytest.fixture(scope="module")
def fig12(tmp_path_factory: pytest.TempPathFactory) -> tuple[paper.Fig12Result, Path]:
    out = tmp_path_factory.mktemp("paper")
    return _run(out), out


def test_grid_numbering_follows_the_paper() -> None:
    cells = paper.grid_cells()
    assert [c.no for c in cells] == list(range(1, 10))
    assert (cells[0].freeplay_rad, cells[0].friction_nm) == (0.0, 0.0)
    assert (cells[1].freeplay_rad, cells[1].friction_nm) == (0.0, 4.05)
    assert (cells[3].freeplay_rad, cells[3].friction_nm) == (0.05, 0.0)
    assert (cells[8].freeplay_rad, cells[8].friction_nm) == (0.10, 8.10)
    assert cells[8].steering.friction_static_nm == 8.10


def test_cross_table_diagonal_is_own_model(fig12) -> None:
    res, _ = fig12
    t = res.table
    assert t.jw.shape == (9, 9) and t.terms.shape == (9, 9, 3)
    for i, run in enumerate(res.runs):
        assert run.spec.steering.freeplay_rad == res.cells[i].freeplay_rad
        assert run.jw == t.jw[i, i] or (math.isinf(run.jw) and math.isinf(t.jw[i, i]))
    assert np.array_equal(np.isfinite(t.jw), t.feasible)


def test_fig12_files(fig12, tmp_path: Path) -> None:
    res, _ = fig12
    paths = paper.write_fig12(res, tmp_path, "steer-env reproduce-paper (test)")
    names = {p.name for p in paths}
    assert names == {"fig12_avoiding.md", "fig12_avoiding.csv", "fig12_avoiding_long.csv",
                     "fig11_avoiding.png", "paths_avoiding.png", "fig12_avoiding.json"}
    md = (tmp_path / "fig12_avoiding.md").read_text(encoding="utf-8")
    assert "steer-env reproduce-paper (test)" in md
    bold = [line for line in md.splitlines() if line.startswith("|") and "**" in line]
    assert len(bold) == 9 and all(line.count("**") == 2 for line in bold)  # own model
    rows = [r for r in csv.reader(line for line in
                                  (tmp_path / "fig12_avoiding.csv").read_text().splitlines()
                                  if not line.startswith("#"))]
    assert rows[0][-3:] == ["jw_model_freeplay_0.00", "jw_model_freeplay_0.05",
                            "jw_model_freeplay_0.10"]
    assert len(rows) == 1 + 27
    for r, (s, j) in zip(rows[1:], [(s, j) for s in range(9) for j in range(3)], strict=True):
        for i in range(3):
            v = res.table.jw[s, 3 * i + j]
            assert r[-3 + i] == (paper.INF_SIGN if math.isinf(v) else f"{v:.6f}")
    long_rows = [line for line in (tmp_path / "fig12_avoiding_long.csv").read_text()
                 .splitlines() if not line.startswith("#")]
    assert len(long_rows) == 1 + 81
    data = json.loads((tmp_path / "fig12_avoiding.json").read_text())
    assert data["provenance"]["command"] == "steer-env reproduce-paper (test)"
    assert "commit" in data["provenance"] and "versions" in data["provenance"]
    assert len(data["jw_signal_by_model"]) == 9
    for name in names:
        assert not name.startswith(".")
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_results_are_written_atomically(fig12, tmp_path: Path,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    res, _ = fig12
    import steer_env.io as sio

    seen: list[tuple[str, str]] = []
    real_replace = os.replace

    def spy(src: str, dst: str) -> None:
        # the content is complete in a temp file beside the target before the rename
        assert Path(src).parent == Path(dst).parent
        assert Path(src).name.startswith(".") and Path(src).stat().st_size > 0
        assert not Path(dst).exists() or Path(dst).stat().st_ino != Path(src).stat().st_ino
        seen.append((src, dst))
        real_replace(src, dst)

    monkeypatch.setattr(sio.os, "replace", spy)
    paths = paper.write_fig12(res, tmp_path, "test")
    assert {Path(d) for _, d in seen} == set(paths)
    assert all(not Path(s).exists() for s, _ in seen)


def test_resume_reuses_checkpoint_and_new_seed_recomputes(fig12,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    res, out = fig12
    assert (out / "cache" / "fig12_avoiding.json").exists()

    def boom(*_a, **_k):
        raise AssertionError("optimise_many called although the checkpoint matches")

    monkeypatch.setattr(protocol, "optimise_many", boom)
    again = _run(out)
    for a, b in zip(res.params, again.params, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(res.table.jw, again.table.jw)
    with pytest.raises(AssertionError, match="checkpoint"):
        _run(out, seed=1)


def test_cells_to_polish() -> None:
    jw = np.full((9, 9), 10.0)
    np.fill_diagonal(jw, 5.0)
    jw[0, 1] = 4.0          # signal 1 beats model 2's own optimum
    jw[2, 2] = np.inf       # model 3's own optimum infeasible
    jw[4, 4] = 50.0         # model 5 an outlier
    table = paper.CrossTable(jw=jw, terms=np.zeros((9, 9, 3)), feasible=np.isfinite(jw),
                             failure=[[None] * 9] * 9, miss=np.zeros((9, 9)),
                             a_y_max=np.zeros((9, 9)))
    assert paper.cells_to_polish(table) == [1, 2, 4]


def test_transfer_candidates_compensate_freeplay() -> None:
    cells = paper.grid_cells()
    params = [np.array([0.5, 1.0 + k, 0.4, 3.0, 2.0 + k, 0.4]) for k in range(9)]
    cand = paper.transfer_candidates(params, cells, cells[6])  # target freeplay 0.10
    assert cand.shape == (18 + 36, 6)
    np.testing.assert_array_equal(cand[0], params[0])
    assert cand[1][1] == pytest.approx(params[0][1] + 0.10)
    assert cand[1][4] == pytest.approx(params[0][4] + 0.10)
    assert cand[7][1] == pytest.approx(params[3][1] + 0.05)  # from freeplay 0.05
    np.testing.assert_array_equal(cand[13], params[6])        # same freeplay: unchanged
    np.testing.assert_allclose(cand[18], 0.5 * (params[0] + params[1]))
    np.testing.assert_allclose(cand[-1], 0.5 * (params[7] + params[8]))


def test_fmt_and_neighbour_effects(fig12) -> None:
    res, _ = fig12
    assert paper.fmt_jw(math.inf) == "∞" and paper.fmt_jw(1.23456) == "1.235"
    ne = paper.neighbour_effects(res.table.jw)
    assert ne["freeplay"]["pairs"] == ne["friction"]["pairs"] == 54
    for v in ne.values():
        assert 0 <= v["flips"] + v["both_feasible"] <= 54


def test_cli_optimise_writes_json_and_plot(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["optimise", "--track", "iso3888-2", "--popsize", "4", "--starts", "1",
               "--generations", "2", "--screen", "4", "--seed", "7", "--out-dir",
               str(tmp_path), "--name", "t", "--no-progress"])
    assert rc == 0
    data = json.loads((tmp_path / "t.json").read_text())
    assert data["provenance"]["seed"] == 7
    assert data["result"]["model"]["speed_kmh"] == 40.0
    assert set(data["result"]["terms"]) == {"steering", "precision", "comfort"}
    assert (tmp_path / "t.png").stat().st_size > 0
    assert "Jw = " in capsys.readouterr().out


def test_cli_bad_option_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["optimise", "--freeplay-rad", "-1", "--out-dir", str(tmp_path), "--no-progress"])
    assert exc.value.code == 2
    assert "freeplay_rad" in capsys.readouterr().err


def test_problem_seeds_are_distinct_across_parts_and_run_seeds() -> None:
    """SeedSequence children: no two problems of any part or run seed share a seed, and a key
    always gives the same seed."""
    cells = paper.grid_cells()
    seeds = []
    for run_seed in range(4):
        seeds += [protocol.problem_seed(run_seed, protocol.FIG12_KEY, stage, k, c.no)
                  for stage in range(protocol.POLISH_ROUNDS + 1) for k in range(2) for c in cells]
        seeds += [protocol.problem_seed(run_seed, protocol.FIG10_KEY, round(1000 * L),
                                        round(1000 * V))
                  for L in protocol.FIG10_CORRIDORS_M for V in protocol.FIG10_SPEEDS_KMH]
        seeds += [protocol.problem_seed(run_seed, protocol.SPEEDS_KEY, round(1000 * v))
                  for v in protocol.SPEED_CHECK_KMH]
    assert len(set(seeds)) == len(seeds)
    assert all(isinstance(s, int) and 0 <= s < 2**32 for s in seeds)
    assert protocol.problem_seed(0, protocol.FIG12_KEY, 0, 0, 1) == \
        protocol.problem_seed(0, protocol.FIG12_KEY, 0, 0, 1)
