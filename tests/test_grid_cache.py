"""The grid's caches know what they cached (issue 23, findings 1, 4, 5, 9): a unit's key holds
the controller's identity (a run's weights, a signal's parameters, the driver's config) and the
code version, a mismatch recomputes and the summary says why; every cache file goes through
the validated reader (a bad one is a warning naming it, and its unit or signal is recomputed);
signal files are keyed by their cell, checkpointed per chunk; figures of controllers no longer
in the sweep are removed; grid.json is bitwise the same when a sweep is rerun."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from baselines import named
from baselines.controller import PolicyController
from baselines.optimise import OptimiseConfig
from experiments import controllers, grid
from experiments.cli import main
from experiments.grid import cache, runner

ROOT = Path(__file__).resolve().parents[1]
SPEC = grid.GridSpec("iso3888-2", (0.0, 0.05), (0.0,))
TINY = OptimiseConfig(popsize=4, n_starts=1, max_generations=3, n_screen=8, patience=2,
                      min_restart_generations=1)


def _table(result):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in result.rows]


class _Gain:
    """A controller factory whose identity is its gain (what the unit keys see)."""

    ship_controller = True

    def __init__(self, gain: float) -> None:
        self.gain = gain

    def identity(self, ctx):
        return {"kind": "gain", "gain": self.gain}

    def __call__(self, ctx):
        g = self.gain
        return PolicyController(lambda obs: [g * float(obs[2])], name="gain",
                                env_kwargs={"action_mode": "angle"})


@pytest.fixture
def gain(monkeypatch):
    def set_gain(g: float) -> None:
        monkeypatch.setitem(controllers.CONTROLLERS, "gain", _Gain(g))

    set_gain(0.0)
    return set_gain


def test_a_changed_controller_or_code_recomputes_and_says_why(tmp_path, gain, monkeypatch):
    first = grid.run_grid(SPEC, ["gain", "driver"], tmp_path, progress=False)
    assert first.recomputed == {cache.NEW: 4}
    again = grid.run_grid(SPEC, ["gain", "driver"], tmp_path, progress=False)
    assert again.computed == 0 and again.cached == 4 and runner.summary(again) == \
        "0 units computed, 4 from the cache"
    gain(0.5)  # the same name, another controller
    changed = grid.run_grid(SPEC, ["gain", "driver"], tmp_path, progress=False)
    assert changed.recomputed == {"the controller changed": 2} and changed.cached == 2
    assert runner.summary(changed) == \
        "2 units computed (2 the controller changed), 2 from the cache"
    monkeypatch.setattr(runner, "code_version", lambda: "another code")
    code = grid.run_grid(SPEC, ["gain", "driver"], tmp_path, progress=False)
    assert code.recomputed == {"the code changed": 4}
    forced = grid.run_grid(SPEC, ["driver"], tmp_path, progress=False, force=True)
    assert forced.recomputed == {cache.FORCED: 2}


def test_every_named_controller_has_an_identity_of_what_it_plays(tmp_path):
    from baselines.controller import CellContext

    ctx = CellContext("iso3888-2", 40.0, 0.05, 4.05, 1.0, tmp_path)
    opt = cache.controller_identity(named.NAMED_CONTROLLERS["optimum-cell"], ctx)
    nominal = cache.controller_identity(named.NAMED_CONTROLLERS["optimum-nominal"], ctx)
    assert opt["kind"] == "optimum-cell" and set(opt["signal"]) == {
        "t1_s", "a1_rad", "f1_hz", "t2_s", "a2_rad", "f2_hz"}
    assert opt["signal"] != nominal["signal"]  # the cell's own optimum, not the nominal one
    drv = cache.controller_identity(named.NAMED_CONTROLLERS["driver"], ctx)
    assert drv["kind"] == "driver" and drv["config"]["q_y"] == 300.0


AGENT = ROOT / "results" / "agents" / "ppo_overtaking_rand_s0"
OTHER = ROOT / "results" / "agents" / "ppo_overtaking_rand_s1"


@pytest.mark.skipif(not (AGENT / "params.pt").is_file() or not (OTHER / "params.pt").is_file(),
                    reason="the shipped runs are not in this checkout")
def test_a_run_retrained_in_place_is_recomputed(tmp_path):
    """Finding 1: the cache knew the run by its name only; now by its weights."""
    pytest.importorskip("stable_baselines3")
    run = tmp_path / "runs" / "ppo"
    shutil.copytree(AGENT, run)
    spec = grid.GridSpec("overtaking", (0.05,), (4.05,))
    out = tmp_path / "grid"
    before = grid.run_grid(spec, [str(run)], out, progress=False)
    assert grid.run_grid(spec, [str(run)], out, progress=False).computed == 0
    for name in ("params.pt", "vecnormalize.npz"):  # "retrained": another seed's weights
        if (OTHER / name).is_file():
            shutil.copy(OTHER / name, run / name)
    after = grid.run_grid(spec, [str(run)], out, progress=False)
    assert after.recomputed == {"the controller changed": 1}
    fresh = grid.run_grid(spec, [str(OTHER)], tmp_path / "fresh", progress=False)
    assert _table(after)[0]["jw"] == _table(fresh)[0]["jw"] != _table(before)[0]["jw"]


# --- the validated reader -------------------------------------------------------------------------
def _nan(d):
    return json.dumps(d).replace('"success_rate": 1.0', '"success_rate": NaN')


def _edit(**change):
    def f(d):
        d["result"].update(change)
        return json.dumps(d)

    return f


def _drop(key):
    def f(d):
        del d["result"][key]
        return json.dumps(d)

    return f


CORRUPTIONS = {
    "nan": (_nan, "holds NaN"),
    "success_rate 5": (_edit(success_rate=5.0), "result.success_rate: 5.0 is out of range"),
    "negative jw": (_edit(jw=-1e9), "result.jw: -1000000000.0 is out of range"),
    "missing key": (_drop("jw_worst"), "no field 'result.jw_worst'"),
    "null result": (lambda d: json.dumps({**d, "result": None}), "result is not a JSON object"),
    "a list": (lambda d: "[1, 2]", "the file is not a JSON object"),
    "a string": (lambda d: '"cell"', "the file is not a JSON object"),
    "truncated": (lambda d: json.dumps(d)[:57], "not valid JSON, truncated?"),
    "episodes disagree": (_edit(n_episodes=3), "result.n_episodes = 3 but 1 episodes"),
}


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    out = tmp_path_factory.mktemp("clean")
    return out, grid.run_grid(SPEC, ["driver"], out, progress=False)


@pytest.mark.parametrize("kind", list(CORRUPTIONS))
def test_a_bad_unit_file_is_a_warning_naming_it_and_recomputed(kind, clean, tmp_path):
    src, ref = clean
    shutil.copytree(src, tmp_path, dirs_exist_ok=True)
    path = next((tmp_path / "cells" / "driver").glob("*fp0.05*.json"))
    corrupt, why = CORRUPTIONS[kind]
    path.write_text(corrupt(json.loads(path.read_text())), encoding="utf-8")
    logs: list[str] = []
    res = grid.run_grid(SPEC, ["driver"], tmp_path, progress=False, log=logs.append)
    assert res.recomputed == {cache.BAD: 1} and res.cached == 1
    assert len(logs) == 1 and logs[0].startswith(f"warning: {path} is not a sound grid unit (")
    assert why in logs[0] and logs[0].endswith("; recomputing it")
    assert _table(res) == _table(ref)
    json.loads(path.read_text())  # rewritten whole


# --- signal files ---------------------------------------------------------------------------------
@pytest.fixture
def tiny(monkeypatch):
    monkeypatch.setattr(named, "CELL_CONFIG", TINY)
    named._VERIFIED.clear()
    yield TINY
    named._VERIFIED.clear()


def _ctxs(cache_dir, cells=((0.01, 1.0), (0.02, 1.0), (0.03, 2.0))):
    from baselines.controller import CellContext

    return [CellContext("iso3888-1", 60.0, fp, fr, 1.0, cache_dir) for fp, fr in cells]


def test_signals_are_checkpointed_per_chunk_with_the_same_numbers(tiny, tmp_path, monkeypatch):
    one = tmp_path / "one"
    assert named.optimise_cells(_ctxs(one)) == 3
    monkeypatch.setattr(named, "SIGNAL_CHUNK", 1)
    chunked = tmp_path / "chunked"
    logs: list[str] = []
    assert named.optimise_cells(_ctxs(chunked), log=logs.append) == 3
    assert logs == [f"optimising signals {k}-{k} of 3 (optimum-cell)" for k in (1, 2, 3)]
    for a, b in zip(sorted(one.glob("*.json")), sorted(chunked.glob("*.json")), strict=True):
        da, db = json.loads(a.read_text()), json.loads(b.read_text())
        assert da["params"] == db["params"] and da["key"] == db["key"]
        assert da["provenance"]["command"] and da["provenance"]["commit"]
    assert named.optimise_cells(_ctxs(chunked)) == 0  # all cached, nothing redone


def test_a_signal_file_of_another_cell_is_refused(tiny, tmp_path, capsys):
    """Finding 4: a swapped-in signal was played silently (success 1.0 became 0.0)."""
    ctxs = _ctxs(tmp_path)
    named.optimise_cells(ctxs)
    paths = [named.signal_cache_path(c, "optimum-cell", True) for c in ctxs]
    own = json.loads(paths[1].read_text())["params"]
    shutil.copy(paths[0], paths[1])  # cell 0's file under cell 1's name
    named._VERIFIED.clear()
    assert named.optimise_cells(ctxs) == 1
    err = capsys.readouterr().out
    assert f"warning: {paths[1]} holds the signal of another problem (its freeplay_rad " \
           "differ); re-optimising it" in err
    assert json.loads(paths[1].read_text())["params"] == own
    # a file without a key (the format before) is checked by replaying it on its cell
    legacy = {k: v for k, v in json.loads(paths[0].read_text()).items() if k != "key"}
    paths[2].write_text(json.dumps(legacy), encoding="utf-8")  # cell 0's, keyless, at cell 2
    named._VERIFIED.clear()
    assert named.optimise_cells(ctxs) == 1
    assert f"warning: {paths[2]} is not a sound cached signal (its stored Jw does not replay " \
           "on its cell" in capsys.readouterr().out
    paths[0].write_text(json.dumps(legacy), encoding="utf-8")  # keyless at its own cell: kept
    named._VERIFIED.clear()
    assert named.optimise_cells(ctxs) == 0 and capsys.readouterr().out == ""
    paths[0].write_text(paths[0].read_text()[:40], encoding="utf-8")  # truncated
    named._VERIFIED.clear()
    assert named.optimise_cells(ctxs) == 1
    assert f"warning: {paths[0]} is not a sound cached signal (not valid JSON, truncated?" in \
        capsys.readouterr().out


def test_the_committed_signals_replay_on_their_cells():
    """Every keyless signal file in results/grid replays its stored Jw on its cell (the check
    that lets them stand without a re-optimisation)."""
    import re

    from baselines.controller import CellContext

    pat = re.compile(r"optimum-cell_(.+)_([\d.]+)kmh_fp([\d.e-]+)_fr([\d.e-]+)_ratio([\d.e-]+)")
    files = sorted((ROOT / "results" / "grid").glob("*/signals/optimum-cell_*.json"))
    if not files:
        pytest.skip("no committed signals")
    ctxs = []
    for f in files:
        track, speed, fp, fr, ratio = pat.search(f.stem).groups()
        ctxs.append(CellContext(track, float(speed), float(fp), float(fr), float(ratio),
                                f.parent))
    named._VERIFIED.clear()
    warnings: list[str] = []
    found = named._read_signals(ctxs, "optimum-cell", warn=warnings.append)
    assert warnings == [] and all(d is not None for d in found)


# --- outputs --------------------------------------------------------------------------------------
def test_figures_of_controllers_no_longer_in_the_sweep_are_removed(clean, tmp_path, capsys):
    argv = ["grid", "--track", "iso3888-2", "--freeplay-rad", "0", "0.05", "--friction-nm",
            "0", "--out-dir", str(tmp_path), "--no-progress"]
    assert main([*argv, "--controllers", "driver", "optimum-nominal"]) == 0
    assert (tmp_path / "heatmaps" / "optimum-nominal_success_rate.png").is_file()
    capsys.readouterr()
    assert main([*argv, "--controllers", "driver"]) == 0
    out = capsys.readouterr().out
    stale = sorted(p.name for p in (tmp_path / "heatmaps").glob("optimum-nominal_*"))
    assert stale == []
    assert "removed 3 figures of controllers no longer in this sweep: " \
           "heatmaps/optimum-nominal_jw.png" in out
    run = json.loads((tmp_path / "grid_run.json").read_text())
    assert run["removed_stale"] == [f"heatmaps/optimum-nominal_{m}.png"
                                    for m in ("jw", "regret", "success_rate")]
    assert (tmp_path / "heatmaps" / "driver_success_rate.png").is_file()


def test_a_rerun_rewrites_grid_json_bitwise(tmp_path):
    """Done when: rerunning a sweep gives bitwise-identical grid.json (and csv, md, figures);
    the invocation's time, walls and counts are in grid_run.json."""
    argv = ["grid", "--track", "iso3888-2", "--controllers", "driver", "--freeplay-rad", "0",
            "0.05", "--friction-nm", "0", "--out-dir", str(tmp_path), "--no-progress"]
    assert main(argv) == 0
    files = ["grid.json", "grid.csv", "grid.md", "grid_overview.png",
             "heatmaps/driver_success_rate.png"]
    first = {f: (tmp_path / f).read_bytes() for f in files}
    run1 = json.loads((tmp_path / "grid_run.json").read_text())
    assert main(argv) == 0
    assert {f: (tmp_path / f).read_bytes() for f in files} == first
    run2 = json.loads((tmp_path / "grid_run.json").read_text())
    assert (run1["units_computed"], run2["units_computed"]) == (2, 0)
    assert "created_utc" not in json.loads(first["grid.json"])["provenance"]
    assert "created_utc" in run2["provenance"]
