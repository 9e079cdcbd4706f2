"""The single Gymnasium env: API checks, determinism, reward == -Jw, errors, randomisation."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import steer_env
from experiments.cli.simulate import DEFAULT_SIGNALS
from steer_env.batch import pack_params
from steer_env.envs.config import EnvConfig, failure_name
from steer_env.envs.lane_change import LaneChangeEnv
from steer_env.physics import layout
from steer_env.simulate import simulate

IDS = sorted(steer_env.CURRENT_IDS)
HAS_RENDERING = importlib.util.find_spec("steer_env.render.topdown") is not None
ZERO = {"freeplay_rad": 0.0, "friction_nm": 0.0}


def two_pulse(track: str):
    from baselines.sinusoid import TwoPulse

    return TwoPulse(*DEFAULT_SIGNALS[track])


def angle_actions(track: str, n: int, psi_max: float = 4.0) -> np.ndarray:
    """The track's feasible two-pulse signal sampled at 20 Hz as angle-mode actions (float32)."""
    sig = two_pulse(track)
    t = 0.05 * np.arange(1, n + 1)
    return (sig(t) / psi_max).astype(np.float32)


def run_episode(env: gym.Env, actions: np.ndarray, seed: int | None = 0, options=None):
    obs, info = env.reset(seed=seed, options=options)
    obs_list, rewards, infos = [obs], [], [info]
    term = trunc = False
    for a in actions:
        obs, r, term, trunc, info = env.step(np.array([a], dtype=np.float32))
        obs_list.append(obs)
        rewards.append(r)
        infos.append(info)
        if term or trunc:
            break
    return np.array(obs_list), np.array(rewards), infos, term, trunc


# --- API checkers --------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("kwargs", [{}, {"privileged": True, "action_mode": "angle"},
                                    {"action_mode": "torque", "speed_range_kmh": (30.0, 90.0)}])
def test_gymnasium_and_sb3_check_env(env_id, kwargs):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, **kwargs)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=not HAS_RENDERING)
        sb3_check_env(env.unwrapped, warn=True)
    env.close()
    messages = [str(w.message) for w in caught]
    assert messages == [], messages


def test_spaces_and_obs_layout():
    env = LaneChangeEnv(track="iso3888-2", privileged=True, **ZERO)
    obs, _ = env.reset(seed=3)
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape == (33,)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    assert len(env.observation_names) == obs.shape[0]
    names = dict(zip(env.observation_names, obs.tolist(), strict=True))
    st = env.core.kb.S[0]
    # the start: centred in the first gate, at rest
    assert names["y_m"] == pytest.approx(st[layout.S_Y]) and names["psi_rad"] == 0.0
    assert names["speed_mps"] == pytest.approx(40 / 3.6, rel=1e-6)
    gate = env.track.bounds_at(st[layout.S_X])
    assert names["preview_0m_right_m"] == pytest.approx(gate.y_right_m - st[layout.S_Y], abs=1e-6)
    assert names["preview_0m_left_m"] == pytest.approx(gate.y_left_m - st[layout.S_Y], abs=1e-6)
    # 15 m ahead of the CG is the gap before gate 2: the preview shows gate 2's edges
    g2 = env.track.segments[1]
    assert not (env.track.segments[0].x_end_m >= st[layout.S_X] + 15 >= g2.x_start_m)
    assert names["preview_15m_right_m"] == pytest.approx(g2.y_right_m - st[layout.S_Y], abs=1e-6)
    assert names["stuck"] == 1.0 and names["freeplay_rad"] == 0.0


def test_info_keys_single_and_vector_agree():
    from steer_env.envs.config import INFO_FLOAT_KEYS
    from steer_env.envs.vector import LaneChangeVectorEnv

    keys = [*INFO_FLOAT_KEYS, "failure_code", "is_success"]
    env = LaneChangeEnv()
    _, info = env.reset(seed=0)
    assert list(info) == keys
    _, _, _, _, info = env.step(np.zeros(1, dtype=np.float32))
    assert list(info) == keys
    # NumPy scalars: TorchRL's default_info_dict_reader takes each value's dtype
    assert {type(v) for v in info.values()} == {np.float64, np.int64, np.bool_}
    assert type(info["failure_code"]) is np.int64 and type(info["is_success"]) is np.bool_
    venv = LaneChangeVectorEnv(num_envs=2)
    _, vinfo = venv.reset(seed=0)
    assert [k for k in vinfo if not k.startswith("_")] == keys
    for k in keys:
        assert vinfo[k][0] == env.reset(seed=0)[1][k], k


def test_observation_stays_in_bounds_and_finite_over_episodes():
    env = LaneChangeEnv(track="iso3888-1", privileged=True)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    for _ in range(400):
        obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        assert env.observation_space.contains(obs)
        assert np.isfinite(r)
        if term or trunc:
            env.reset()


# --- determinism and seeding ---------------------------------------------------------------------
def test_same_seed_same_episode_and_different_seed_different_parameters():
    actions = np.random.default_rng(1).uniform(-1, 1, 200).astype(np.float32)
    e1, e2 = gym.make("steer_env/ISO3888-2-Paper-v0"), gym.make("steer_env/ISO3888-2-Paper-v0")
    o1, r1, i1, *_ = run_episode(e1, actions, seed=7)
    o2, r2, i2, *_ = run_episode(e2, actions, seed=7)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    assert i1[0]["freeplay_rad"] == i2[0]["freeplay_rad"]
    _, _, i3, *_ = run_episode(e2, actions, seed=8)
    assert i3[0]["freeplay_rad"] != i1[0]["freeplay_rad"]
    # the generator continues across resets without a seed: a new draw each episode
    draws = {e1.reset()[1]["friction_nm"] for _ in range(5)}
    assert len(draws) == 5


# --- reward and criterion ------------------------------------------------------------------------
@pytest.mark.parametrize("track", ["iso3888-2", "iso3888-1", "overtaking"])
def test_default_speed_is_feasible_and_return_equals_minus_jw(track):
    """The two-pulse signal sampled at 20 Hz in angle mode passes at the default speed under
    a_y <= 4 m/s^2 (so a feasible run exists), and the return equals -Jw of ``simulate`` on
    the same piecewise-linear psi(t) to 1e-9 relative."""
    env = LaneChangeEnv(track=track, action_mode="angle", **ZERO)
    acts = angle_actions(track, 2000)
    _, rewards, infos, term, trunc = run_episode(env, acts)
    assert term and not trunc
    assert failure_name(infos[-1]["failure_code"]) is None and infos[-1]["is_success"]
    ret = float(np.sum(rewards))
    jw_env = infos[-1]["jw_so_far"]
    assert ret == pytest.approx(-jw_env, rel=1e-12)
    n = len(rewards)
    psi = np.concatenate([[0.0], acts[:n].astype(np.float64) * 4.0])
    res = simulate(psi, track=track, signal_dt=0.05)
    assert res.feasible and res.a_y_max <= 4.0
    assert ret == pytest.approx(-res.jw, rel=1e-9)
    assert infos[-1]["jw_steering"] == pytest.approx(res.terms["steering"], rel=1e-9)
    assert infos[-1]["jw_precision"] == pytest.approx(res.terms["precision"], rel=1e-9)
    assert infos[-1]["jw_comfort"] == pytest.approx(res.terms["comfort"], rel=1e-9)
    kb_terms = env.core.kb.terms()[0]  # the batch's own definition of the three terms
    assert [infos[-1][k] for k in ("jw_steering", "jw_precision", "jw_comfort")] == \
        pytest.approx(kb_terms.tolist(), rel=1e-14)
    assert env.unwrapped.get_params()["speed_kmh"] == steer_env.tracks.DEFAULT_SPEED_KMH[track]


def test_potential_shaping_shifts_the_return_by_the_start_potential_only():
    """shaping_weight > 0: the feasible return is -Jw - Phi(s_0), Phi(s_0) = -k |e_0|; the
    episode itself (observations, Jw) is unchanged."""
    acts = angle_actions("iso3888-2", 2000)
    plain = LaneChangeEnv(track="iso3888-2", action_mode="angle", **ZERO)
    shaped = LaneChangeEnv(track="iso3888-2", action_mode="angle", shaping_weight=2.0, **ZERO)
    o1, r1, i1, *_ = run_episode(plain, acts)
    o2, r2, i2, *_ = run_episode(shaped, acts)
    np.testing.assert_array_equal(o1, o2)
    assert i1[-1]["jw_so_far"] == i2[-1]["jw_so_far"] and i2[-1]["is_success"]
    assert not np.array_equal(r1, r2)
    obs0, _ = shaped.reset(seed=0)
    offset0 = 0.5 * (float(obs0[8 + 2 * 4]) + float(obs0[8 + 2 * 4 + 1]))  # 20 m preview
    assert offset0 > 3.0  # 20 m ahead of the start the next gate (3.5 m to the left) is seen
    assert np.sum(r2) == pytest.approx(-i2[-1]["jw_so_far"] + 2.0 * abs(offset0), rel=1e-9)
    with pytest.raises(ValueError, match="shaping_preview_m"):
        LaneChangeEnv(shaping_weight=1.0, shaping_preview_m=7.0)


def test_violation_penalty_replaces_the_precision_increment():
    env = LaneChangeEnv(track="iso3888-2", **ZERO)
    _, rewards, infos, term, trunc = run_episode(env, np.zeros(500, dtype=np.float32))
    last, prev = infos[-1], infos[-2]
    assert term and not trunc and not last["is_success"]
    assert failure_name(last["failure_code"]) == "boundary"
    penalty = 100.0 + 100.0 * (1.0 - last["progress"])
    expected = -((last["jw_steering"] - prev["jw_steering"])
                 + (last["jw_comfort"] - prev["jw_comfort"])) - penalty
    assert rewards[-1] == pytest.approx(expected, rel=1e-12)
    assert 100.0 < -rewards[-1] < 200.0
    # all the other rewards are the plain increments
    assert np.sum(rewards[:-1]) == pytest.approx(-prev["jw_so_far"], rel=1e-12)


def test_penalty_parameters_and_lateral_acceleration_failure():
    env = LaneChangeEnv(track="iso3888-2", a_y_limit_mps2=0.5, penalty_base=10.0,
                        penalty_progress=0.0, **ZERO)
    _, rewards, infos, term, _ = run_episode(env, np.full(100, 1.0, dtype=np.float32))
    assert term and failure_name(infos[-1]["failure_code"]) == "lateral_acceleration"
    d = infos[-1]
    p = infos[-2]
    assert rewards[-1] == pytest.approx(
        -((d["jw_steering"] - p["jw_steering"]) + (d["jw_comfort"] - p["jw_comfort"])) - 10.0)


def test_truncation_at_the_time_limit_has_no_penalty():
    env = LaneChangeEnv(track="overtaking", **ZERO)
    env.reset(seed=0)
    env.core.kb.P[0, layout.P_TMAX] = 0.3  # reach the time limit after 6 control steps
    flags = []
    for _ in range(10):
        _, r, term, trunc, info = env.step(np.zeros(1, dtype=np.float32))
        flags.append((term, trunc))
        if term or trunc:
            break
    assert flags[-1] == (False, True) and len(flags) == 6
    assert failure_name(info["failure_code"]) == "time_limit" and r > -1.0


def test_rate_mode_steering_lock():
    env = LaneChangeEnv(track="overtaking", psi_max_rad=0.3, a_y_limit_mps2=50.0, **ZERO)
    obs, _ = env.reset(seed=0)
    psis = []
    for _ in range(6):
        obs, *_ = env.step(np.ones(1, dtype=np.float32))
        psis.append(float(env.core.kb.S[0, layout.S_PSI]))
    # 8 rad/s * 0.05 s = 0.4 rad per step: the lock stops psi at 0.3 and psi_dot drops to 0
    assert psis[0] == pytest.approx(0.3) and max(psis) == pytest.approx(0.3)
    assert obs[1] == 0.0


def test_torque_mode_moves_the_steering_wheel():
    env = LaneChangeEnv(track="overtaking", action_mode="torque", **ZERO)
    env.reset(seed=0)
    obs, *_ = env.step(np.array([0.5], dtype=np.float32))
    assert env.core.kb.S[0, layout.S_MD] == pytest.approx(7.5) and obs[0] > 0.0


def test_out_of_range_actions_saturate():
    e1 = LaneChangeEnv(track="iso3888-2", **ZERO)
    e2 = LaneChangeEnv(track="iso3888-2", **ZERO)
    e1.reset(seed=0)
    e2.reset(seed=0)
    o1 = e1.step(np.array([7.0], dtype=np.float32))[0]
    o2 = e2.step(np.array([1.0], dtype=np.float32))[0]
    assert np.array_equal(o1, o2)


# --- errors --------------------------------------------------------------------------------------
@pytest.mark.parametrize("action, match", [
    (np.array([np.nan], dtype=np.float32), "finite"),
    (np.array([np.inf]), "finite"),
    (np.zeros(2, dtype=np.float32), "shape"),
    (np.zeros((1, 2), dtype=np.float32), "shape"),
    (np.array(["a"]), "real numbers"),
])
def test_bad_actions_raise(action, match):
    env = gym.make("steer_env/ISO3888-2-Paper-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError, match="reset"):
        LaneChangeEnv().step(np.zeros(1, dtype=np.float32))


def test_unknown_kwarg_is_a_type_error_listing_allowed():
    with pytest.raises(TypeError, match=r"freeplay\b.*allowed:.*freeplay_rad"):
        gym.make("steer_env/ISO3888-2-Paper-v0", freeplay=0.1)


@pytest.mark.parametrize("kwargs, match", [
    ({"freeplay_rad": -0.1}, "freeplay_rad"),
    ({"friction_range_nm": (5.0, 1.0)}, "friction_range_nm"),
    ({"action_mode": "steer"}, "action_mode"),
    ({"control_hz": 30.0}, "whole number"),
    ({"speed_kmh": 40.0, "speed_range_kmh": (30.0, 50.0)}, "not both"),
    ({"corridor_m": 100.0}, "corridor_m"),
    ({"preview_m": (10.0, 5.0)}, "increasing"),
    ({"speed_kmh": float("nan")}, "speed_kmh"),
])
def test_bad_kwargs_raise_value_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LaneChangeEnv(track="iso3888-2", **kwargs)


def test_bad_reset_options_raise():
    env = LaneChangeEnv()
    with pytest.raises(ValueError, match=r"unknown.*freeplay"):
        env.reset(seed=0, options={"freeplay": 0.1})
    with pytest.raises(ValueError, match="friction_nm"):
        env.reset(seed=0, options={"friction_nm": -1.0})


# --- randomisation -------------------------------------------------------------------------------
def test_default_randomisation_ranges_and_fixed_values():
    env = LaneChangeEnv(track="iso3888-2")
    env.reset(seed=0)
    fp, fr = [], []
    for _ in range(200):
        info = env.reset()[1]
        fp.append(info["freeplay_rad"])
        fr.append(info["friction_nm"])
        assert info["friction_static_nm"] == info["friction_nm"]
    assert 0.0 <= min(fp) < 0.01 and 0.09 < max(fp) <= 0.10
    assert 0.0 <= min(fr) < 0.5 and 7.6 < max(fr) <= 8.10
    fixed = LaneChangeEnv(track="iso3888-2", freeplay_rad=0.05, friction_nm=4.05,
                          friction_static_ratio=1.5)
    for s in range(3):
        info = fixed.reset(seed=s)[1]
        assert (info["freeplay_rad"], info["friction_nm"]) == (0.05, 4.05)
        assert info["friction_static_nm"] == pytest.approx(6.075)
        assert fixed.core.kb.P[0, layout.P_MS] == pytest.approx(6.075)


def test_reset_options_fix_one_episode_only():
    env = LaneChangeEnv(track="iso3888-2")
    info = env.reset(seed=0, options={"freeplay_rad": 0.2, "friction_nm": 20.0,
                                      "friction_static_nm": 25.0, "speed_kmh": 35.0})[1]
    assert (info["freeplay_rad"], info["friction_nm"], info["friction_static_nm"],
            info["speed_kmh"]) == (0.2, 20.0, 25.0, 35.0)
    obs = env.reset(seed=0)[0]
    info = env.reset()[1]
    assert info["freeplay_rad"] != 0.2 and info["speed_kmh"] == 40.0
    assert obs[6] == pytest.approx(40 / 3.6)


def test_speed_randomisation_changes_the_kernel_parameters_consistently():
    env = LaneChangeEnv(track="iso3888-1", speed_range_kmh=(50.0, 70.0))
    speeds = set()
    for s in range(5):
        info = env.reset(seed=s)[1]
        speeds.add(info["speed_kmh"])
        assert 50.0 <= info["speed_kmh"] <= 70.0
        core = env.core
        assert np.array_equal(core.kb.P[0], core.rows.packed_params(0))
        assert core.kb.T_nominal[0] == pytest.approx(125.0 / (info["speed_kmh"] / 3.6))
    assert len(speeds) == 5


def test_fast_parameter_path_equals_pack_params():
    env = LaneChangeEnv(track="overtaking", corridor_m=150.0, action_mode="torque",
                        friction_static_ratio=2.0)
    for s in range(4):
        env.reset(seed=s)
        ep = env.core.episode_params(0)
        assert np.array_equal(env.core.kb.P[0], pack_params(env.core.rows.spec_for(ep)))


def test_config_lists_every_kwarg():
    cfg = EnvConfig.from_kwargs({"track": "ISO3888_1", "privileged": True})
    assert cfg.track == "iso3888-1" and cfg.obs_dim == 33 and cfg.n_sub == 50


# --- registration and import weight --------------------------------------------------------------
def test_registration_make_and_module_id_form():
    for env_id in steer_env.CURRENT_IDS:
        track = steer_env.ENV_IDS[env_id]
        spec = gym.spec(env_id)
        assert spec.vector_entry_point == "steer_env.envs.vector:LaneChangeVectorEnv"
        env = gym.make(env_id)
        assert env.unwrapped.track.name == track
    env = gym.make("steer_env:steer_env/Overtaking-Paper-v0", corridor_m=120.0)
    assert env.unwrapped.track.segments[2].x_end_m - env.unwrapped.track.segments[2].x_start_m \
        == pytest.approx(120.0)


def test_import_steer_env_stays_light():
    code = ("import sys, steer_env, gymnasium as gym; gym.make('steer_env/ISO3888-2-Paper-v0'); "
            "print(sorted(m for m in ('torch', 'stable_baselines3', 'pygame', 'highway_env') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
