"""The Controller protocol and its adapters (``baselines.controller``), the named controllers
(``baselines.named``), the registry (``experiments.controllers``) and the robust open-loop
baseline's ranking."""

import math
import sys

import gymnasium as gym
import numpy as np
import pytest

import steer_env  # noqa: F401  (registers the ids)
from baselines import controller, named
from baselines.driver import PreviewDriver, default_signal
from baselines.optimise import MISS_OFFSET, OptimiseConfig
from baselines.robust import aggregate, optimise_robust
from baselines.sinusoid import TwoPulse
from experiments import controllers
from steer_env import SteeringParams, simulate


def run_episode(env, ctrl, seed, options):
    """One episode; returns (success, Jw) with Jw = inf when infeasible."""
    obs, info = env.reset(seed=seed, options=options)
    ctrl.reset(env, info)
    while True:
        obs, _, terminated, truncated, info = env.step(ctrl.act(obs))
        if terminated or truncated:
            break
    ok = bool(info["is_success"])
    return ok, info["jw_so_far"] if ok else math.inf


def _env(track_id, **kw):
    # the open loops play at 100 Hz, longer episodes than the id's spec's TimeLimit
    return gym.make(f"steer_env/{track_id}", max_episode_steps=-1, **kw)


def test_every_adapter_satisfies_the_protocol():
    sig = controller.OpenLoopSignal(TwoPulse(*default_signal("iso3888-2")))
    pol = controller.PolicyController(lambda obs: 0.0)
    for ctrl in (sig, pol, PreviewDriver()):
        assert isinstance(ctrl, controller.Controller)
        assert isinstance(ctrl.env_kwargs, dict)


def test_open_loop_signal_reproduces_simulate_exactly():
    """Angle mode at 100 Hz is the optimiser's signal_dt = 0.01 s: the same Jw, not close."""
    sig = TwoPulse(*default_signal("iso3888-2"))
    ctrl = controller.OpenLoopSignal(sig)
    env = _env("ISO3888-2-Paper-v0", **ctrl.env_kwargs)
    opts = {"freeplay_rad": 0.05, "friction_nm": 4.05}
    ok, jw = run_episode(env, ctrl, 0, opts)
    ref = simulate(sig, track="iso3888-2", signal_dt=0.01,
                   steering=SteeringParams(freeplay_rad=0.05, friction_nm=4.05))
    assert ok == ref.feasible
    assert jw == pytest.approx(ref.jw, rel=1e-12)


def test_open_loop_signal_checks_the_env():
    ctrl = controller.OpenLoopSignal(TwoPulse(*default_signal("iso3888-2")))
    env = _env("ISO3888-2-Paper-v0", action_mode="angle")  # 20 Hz, not 100 Hz
    _, info = env.reset(seed=0)
    with pytest.raises(ValueError, match="control_hz"):
        ctrl.reset(env, info)
    env = _env("ISO3888-2-Paper-v0", control_hz=100.0)  # rate mode
    _, info = env.reset(seed=0)
    with pytest.raises(ValueError, match="action_mode"):
        ctrl.reset(env, info)
    with pytest.raises(ValueError, match="psi"):
        controller.OpenLoopSignal(lambda t: np.ones_like(t))


def test_optimum_cell_on_a_paper_cell_is_the_fig12_diagonal():
    jw = named.paper_optimum_jw("overtaking", 80.0, 0.05, 4.05)
    if jw is None:
        pytest.skip("results/paper/fig12_overtaking.json is not in this checkout")
    ctx = controller.CellContext("overtaking", 80.0, 0.05, 4.05)
    ctrl = controllers.CONTROLLERS["optimum-cell"](ctx)
    env = _env("Overtaking-Paper-v0", **ctrl.env_kwargs)
    ok, jw_env = run_episode(env, ctrl, 0, {"freeplay_rad": 0.05, "friction_nm": 4.05})
    assert ok
    assert jw_env == pytest.approx(jw, rel=1e-8)  # the JSON stores 10 digits
    assert named.paper_optimum_jw("iso3888-1", 60.0, 0.0, 0.0) is None
    assert named.paper_optimum_jw("overtaking", 80.0, 0.05, 4.05, static_ratio=2.0) is None


def test_policy_controller_clips_and_checks_the_shape():
    pol = controller.PolicyController(lambda obs: [3.0], name="p")
    assert pol.act(np.zeros(3)).tolist() == [1.0]
    assert pol.act(np.zeros(3)).dtype == np.float32
    bad = controller.PolicyController(lambda obs: np.zeros(2), name="two")
    with pytest.raises(ValueError, match="2 actions"):
        bad.act(np.zeros(3))
    seen = []
    hooked = controller.PolicyController(lambda obs: 0.0,
                                         on_reset=lambda env, info: seen.append(info))
    hooked.reset(None, {"a": 1})
    assert seen == [{"a": 1}]


def test_registry_names_aliases_and_the_sb3_hook(tmp_path, monkeypatch):
    assert controllers.resolve_controller("optimum")[0] == "optimum-nominal"
    for name in ("optimum-nominal", "optimum-cell", "robust-worst", "robust-mean", "driver"):
        assert controllers.resolve_controller(name)[0] == name
    with pytest.raises(ValueError, match=r"unknown.*driver"):
        controllers.resolve_controller("no-such-controller")
    # a run directory needs agents.controller; when it cannot be imported, say so
    monkeypatch.setitem(sys.modules, "agents.controller", None)
    with pytest.raises(ValueError, match=r"agents\.controller"):
        controllers.resolve_controller(str(tmp_path))
    f = tmp_path / "model.zip"
    f.write_text("x")
    with pytest.raises(ValueError, match="run directory"):
        controllers.resolve_controller(str(f))
    # the agents layer may add names
    monkeypatch.setitem(controllers.CONTROLLERS, "zero",
                        lambda ctx: controller.PolicyController(lambda o: 0.0))
    assert controllers.resolve_controller("zero")[0] == "zero"
    with pytest.raises(ValueError, match="controller name"):
        controllers.register_controller("bad name!", lambda ctx: None)


def test_robust_ranking_prefers_all_feasible_then_fewer_misses():
    big = MISS_OFFSET
    rank = np.array([
        [3.0, 5.0, 4.0],  # feasible everywhere: worst 5, mean 4
        [2.0, 2.0, 9.0],  # feasible everywhere: worst 9, mean 4.33
        [2.0, 2.0, big * 1.1],  # one model infeasible (small miss)
        [2.0, big * 1.1, big * 1.1],  # two infeasible
        [2.0, 2.0, big * 50.0],  # one infeasible, far off
    ])
    feas = rank < 0.5 * big
    worst = aggregate(rank, feas, "worst")
    mean = aggregate(rank, feas, "mean")
    assert worst[:2].tolist() == [5.0, 9.0]
    assert mean[:2].tolist() == pytest.approx([4.0, 13.0 / 3.0])
    for v in (worst, mean):
        assert np.all(v[2:] > v[1])  # all-feasible first
        assert v[2] < v[4] < v[3]  # fewer infeasible models first; a nearer miss first


def test_optimise_robust_tiny_budget_is_deterministic_and_reports_every_model():
    cfg = OptimiseConfig(popsize=4, n_starts=1, max_generations=2, n_screen=4,
                         min_restart_generations=1)
    kw = {"freeplay_grid": (0.0, 0.1), "friction_grid": (0.0,), "config": cfg,
          "families": ("symmetric",), "x0": [TwoPulse(*default_signal("iso3888-2"))]}
    a = optimise_robust("iso3888-2", 40.0, "worst", **kw)
    b = optimise_robust("iso3888-2", 40.0, "worst", **kw)
    assert a.signal == b.signal and a.value == b.value
    assert a.models == [(0.0, 0.0), (0.1, 0.0)]
    assert a.jw.shape == (2,) and a.terms.shape == (2, 3) and len(a.failures) == 2
    s = a.summary()
    assert set(s["params"]) == {"t1_s", "a1_rad", "f1_hz", "t2_s", "a2_rad", "f2_hz"}
    assert len(s["models"]) == 2
    if a.feasible_models == 2:
        assert a.value == pytest.approx(float(np.max(a.jw)))
    with pytest.raises(ValueError, match="objective"):
        optimise_robust("iso3888-2", 40.0, "median", **kw)
    assert math.isfinite(a.wall_s)


def test_a_cell_runs_every_seed_where_the_env_still_draws_a_start():
    """One seed suffices for a deterministic controller only if the env draws nothing on a
    fixed cell: with a random start offset every seed is an episode of its own."""
    from baselines.rollout import run_cell
    from steer_env.quantities import Cell

    zero = controller.PolicyController(lambda obs: 0.0, env_id="steer_env/ISO3888-2-v1")
    cell = Cell(40.0, 1.0, 0.0, 0.0)
    assert run_cell(zero, "iso3888-2", cell, (0, 1, 2), {})["n_episodes"] == 1
    offset = controller.PolicyController(lambda obs: 0.0, env_id="steer_env/ISO3888-2-v1",
                                         env_kwargs={"start_offset_range_m": 0.2})
    res = run_cell(offset, "iso3888-2", cell, (0, 1, 2), {})
    assert res["n_episodes"] == 3
    assert len({e["precision"] for e in res["episodes"]}) == 3  # three starts, three closest passes
