"""experiments.grid and ``steer-env grid``: the runner, its resumable cache, outputs and the grid
specification's errors."""

import json
import math
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from baselines.driver import PreviewDriver
from experiments import controllers, grid
from experiments.cli import main
from experiments.grid import local  # the local backend calls run_cell from there

ROOT = Path(__file__).resolve().parents[1]
SPEC = grid.GridSpec("iso3888-2", (0.0, 0.05), (0.0, 4.05))
CONTROLLERS = ["optimum-nominal", "driver"]


def _table(result):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in result.rows]


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    return out, grid.run_grid(SPEC, CONTROLLERS, out, progress=False)


def test_runner_on_a_2x2_grid_with_two_controllers(full):
    _, res = full
    assert res.computed == 8 and res.cached == 0
    assert len(res.rows) == 8
    by = {(r["controller"], r["freeplay_rad"], r["friction_nm"]): r for r in res.rows}
    for r in res.rows:
        assert r["track"] == "iso3888-2" and r["speed_kmh"] == 40.0
        assert r["n_episodes"] == 1  # deterministic controllers run one seed
        if r["success_rate"] == 1.0:
            assert math.isfinite(r["jw"]) and r["failures"] == {}
            terms = r["jw_steering"] + r["jw_precision"] + r["jw_comfort"]
            assert terms == pytest.approx(r["jw"], rel=1e-9)
        else:
            assert math.isinf(r["jw"]) and sum(r["failures"].values()) == 1
    nominal = by[("optimum-nominal", 0.0, 0.0)]
    if nominal["jw_optimum_cell"] is not None:  # results/paper is in this checkout
        assert nominal["success_rate"] == 1.0
        assert nominal["regret"] == pytest.approx(0.0, abs=1e-6)
        # Fig. 12: the nominal signal breaks at freeplay 0.05 (its side over a cone, issue 11)
        fp = by[("optimum-nominal", 0.05, 0.0)]
        assert fp["success_rate"] == 0.0 and fp["failures"] == {"boundary": 1}
        assert math.isinf(fp["regret"])
    assert all(by[("driver", fp, fr)]["success_rate"] == 1.0 for fp in (0.0, 0.05)
               for fr in (0.0, 4.05))


def test_outputs(full, tmp_path):
    _, res = full
    paths = grid.write_outputs(res, tmp_path, command="test", plots=True)
    data = json.loads(paths["json"].read_text())
    assert len(data["rows"]) == 8 and data["spec"]["freeplay_rad"] == [0.0, 0.05]
    row = data["rows"][0]
    for key in ("controller", "freeplay_rad", "friction_nm", "success_rate", "jw",
                "jw_steering", "jw_precision", "jw_comfort", "failures", "regret"):
        assert key in row
    assert {f["controller"] for f in data["frontier"]} == set(CONTROLLERS)
    lines = paths["csv"].read_text().splitlines()
    assert lines[0].startswith("# made by: test; commit: ")  # provenance, then the table
    assert lines[1].split(",")[:3] == ["controller", "track", "speed_kmh"] and len(lines) == 10
    md = paths["md"].read_text()
    assert "### driver: success rate" in md and "Frontier" in md
    for name in CONTROLLERS:
        assert (tmp_path / "heatmaps" / f"{name}_success_rate.png").stat().st_size > 0
    assert (tmp_path / "grid_overview.png").is_file() and (tmp_path / "frontier.png").is_file()


def test_resume_after_an_interruption_gives_the_same_table(full, tmp_path, monkeypatch):
    calls = []
    real = local.run_cell

    def counting(ctrl, track, cell, seeds, envs):
        calls.append((ctrl.name, cell))
        return real(ctrl, track, cell, seeds, envs)

    monkeypatch.setattr(local, "run_cell", counting)

    class Stop(Exception):
        pass

    def stop_after_three(name, cell):
        if len(calls) == 3:
            raise Stop

    with pytest.raises(Stop):
        grid.run_grid(SPEC, CONTROLLERS, tmp_path, progress=False, on_unit_done=stop_after_three)
    again = grid.run_grid(SPEC, CONTROLLERS, tmp_path, progress=False)
    assert again.cached == 3 and again.computed == 5
    assert len(calls) == 8 and len(set(calls)) == 8  # no unit done twice
    assert _table(again) == _table(full[1])
    # a third run computes nothing
    assert grid.run_grid(SPEC, CONTROLLERS, tmp_path, progress=False).computed == 0


class _SlowDriver(PreviewDriver):
    """The driver, slowed down so that a SIGKILL lands mid-sweep."""

    def reset(self, env, info):
        time.sleep(float(os.environ.get("SLOW_DRIVER_S", "0")))
        super().reset(env, info)


def test_resume_after_sigkill_mid_sweep(full, tmp_path, monkeypatch):
    out = tmp_path / "killed"
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(ROOT / "tests")!r})
        from experiments import controllers
        from experiments.grid import GridSpec, run_grid
        from test_grid import _SlowDriver
        controllers.register_controller("slow-driver", lambda ctx: _SlowDriver())
        spec = GridSpec("iso3888-2", (0.0, 0.05), (0.0, 4.05))
        run_grid(spec, ["slow-driver", "optimum-nominal"], sys.argv[1], progress=False)
    """)
    env = {**os.environ, "SLOW_DRIVER_S": "0.5", "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", script, str(out)], env=env, cwd=ROOT)
    cells = out / "cells" / "slow-driver"
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if cells.is_dir() and len(list(cells.glob("*.json"))) >= 1:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the sweep ended before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    done = list((out / "cells").glob("*/*.json"))
    assert 1 <= len(done) < 8
    for f in done:  # every cell file is whole
        json.loads(f.read_text())
    monkeypatch.setitem(controllers.CONTROLLERS, "slow-driver", lambda ctx: _SlowDriver())
    res = grid.run_grid(SPEC, ["slow-driver", "optimum-nominal"], out, progress=False)
    assert res.cached == len(done) and res.computed == 8 - len(done)
    ref = {(r["controller"], r["freeplay_rad"], r["friction_nm"]): r for r in _table(full[1])}
    for r in _table(res):
        name = "driver" if r["controller"] == "slow-driver" else r["controller"]
        assert {**r, "controller": name} == ref[(name, r["freeplay_rad"], r["friction_nm"])]


@pytest.mark.parametrize("tokens, match", [
    ([], "no values"),
    (["0.1", "0.05"], "strictly increasing"),
    (["0.05", "0.05"], "strictly increasing"),
    (["0.1:0:3"], "reversed"),
    (["nan"], "not a finite number"),
    (["inf"], "not a finite number"),
    (["x"], "not a number"),
    (["0:0.1:0"], "out of range"),
    (["0:0.1"], "start:stop:num"),
    (["0.6"], r"out of range: allowed \[0.0, 0.5\]"),
    (["-0.1"], "out of range"),
])
def test_bad_axis_specs_raise(tokens, match):
    with pytest.raises(ValueError, match=match) as err:
        grid.parse_axis("--freeplay-rad", tokens, 0.0, 0.5)
    assert "--freeplay-rad" in str(err.value)


def test_axis_ranges_and_spec_limits():
    assert grid.parse_axis("--x", ["0:0.1:11"], 0.0, 0.5) == tuple(round(0.01 * k, 12)
                                                             for k in range(11))
    assert grid.parse_axis("--x", ["0", "0.05:0.1:2"], 0.0, 0.5) == (0.0, 0.05, 0.1)
    with pytest.raises(ValueError, match="--friction-nm"):
        grid.GridSpec("overtaking", (0.0,), (0.0, 300.0), static_ratio=(2.0,))  # 600 Nm static
    with pytest.raises(ValueError, match="--track"):
        grid.GridSpec("moon")
    with pytest.raises(ValueError, match="--seeds"):
        grid.GridSpec("overtaking", seeds=(0, 0))
    with pytest.raises(ValueError, match="--speed-kmh"):
        grid.GridSpec("overtaking", speed_kmh=(300.0,))
    assert len(grid.GridSpec("overtaking", speed_kmh=(60.0, 80.0)).cells) == 18


@pytest.mark.parametrize("argv, match", [
    (["--freeplay-rad", "0.1:0:3"], "--freeplay-rad"),
    (["--friction-nm", "nan"], "--friction-nm"),
    (["--freeplay-rad", "1"], r"allowed \[0.0, 0.5\]"),
    (["--controllers", "nobody"], "unknown"),
    (["--backend", "cluster"], "--backend"),
])
def test_cli_bad_specs_exit_2_with_the_option_named(argv, match, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["grid", "--out-dir", str(tmp_path), "--no-progress", *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "steer-env grid: error" in err
    assert re.search(match, err)


def test_cli_runs_and_resumes(full, tmp_path, capsys):
    argv = ["grid", "--track", "iso3888-2", "--controllers", "driver", "--freeplay-rad", "0",
            "0.05", "--friction-nm", "0", "--out-dir", str(tmp_path), "--no-progress",
            "--no-plots"]
    assert main(argv) == 0
    assert "2 units computed (2 not cached yet), 0 from the cache" in capsys.readouterr().out
    assert main(argv) == 0
    assert "0 units computed, 2 from the cache" in capsys.readouterr().out
    rows = json.loads((tmp_path / "grid.json").read_text())["rows"]
    assert [r["controller"] for r in rows] == ["driver", "driver"]


def test_frontier_is_the_first_freeplay_below_95_percent():
    spec = grid.GridSpec("overtaking", (0.0, 0.1, 0.2), (0.0, 10.0))
    success = {(0.0, 0.0): 1.0, (0.1, 0.0): 0.96, (0.2, 0.0): 0.5,
               (0.0, 10.0): 0.9, (0.1, 10.0): 1.0, (0.2, 10.0): 1.0}
    rows = [{"controller": "c", "speed_kmh": 80.0, "static_ratio": 1.0, "freeplay_rad": fp,
             "friction_nm": fr, "success_rate": s} for (fp, fr), s in success.items()]
    res = grid.GridResult(spec=spec, controllers=["c"], rows=rows, computed=0, cached=6, wall_s=0.0)
    f = {r["friction_nm"]: r for r in grid.frontier(res)}
    assert f[0.0]["first_failing_freeplay_rad"] == 0.2
    assert f[0.0]["max_robust_freeplay_rad"] == 0.1
    assert f[10.0]["first_failing_freeplay_rad"] == 0.0  # fails at once: later cells ignored
    assert f[10.0]["max_robust_freeplay_rad"] is None
    rows[2]["success_rate"] = 1.0
    assert grid.frontier(res)[0]["first_failing_freeplay_rad"] is None  # robust up to the edge
