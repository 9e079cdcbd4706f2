"""The v1 ids: speed-scaled actions, bounded reward with the success/violation ordering, the
exact Jw in the info, scaled observations, the next-gate preview, residual mode, curriculum and
start perturbation."""

from __future__ import annotations

import itertools

import gymnasium as gym
import numpy as np
import pytest

import steer_env
from steer_env.envs import V1_KWARGS, env_kwargs
from steer_env.envs.config import EnvConfig, failure_name
from steer_env.envs.lane_change import LaneChangeEnv
from steer_env.signals import DEFAULT_SIGNALS, two_pulse_samples
from steer_env.simulate import simulate

V1_IDS = sorted(i for i in steer_env.ENV_IDS if i.endswith("-v1"))
ZERO = {"freeplay_rad": 0.0, "friction_nm": 0.0}


def play(env: gym.Env, policy, seed: int = 0, options=None):
    """Run one episode; ``policy(obs, k)`` -> action. Returns (rewards, infos); the actions
    taken are in ``infos[0]["actions"]``."""
    obs, info = env.reset(seed=seed, options=options)
    rewards, infos, actions = [], [info], []
    info["actions"] = actions
    for k in range(10_000):
        a = np.array([policy(obs, k)], dtype=np.float32)
        actions.append(float(a[0]))
        obs, r, term, trunc, info = env.step(a)
        rewards.append(r)
        infos.append(info)
        if term or trunc:
            break
    return np.array(rewards), infos


def signal_policy(env: gym.Env, track: str):
    """The track's stored feasible signal as angle actions of ``env`` (psi at each step end)."""
    u = env.unwrapped
    h = u.config.control_dt
    scale = float(u.core.rows.scale[0])
    return lambda obs, k: float(two_pulse_samples(DEFAULT_SIGNALS[track], (k + 1) * h)[0]) / scale


def test_v1_registration_and_v0_untouched():
    assert len(V1_IDS) == 3
    for env_id in V1_IDS:
        spec = gym.spec(env_id)
        assert {k: spec.kwargs[k] for k in V1_KWARGS} == V1_KWARGS
        assert env_kwargs(env_id) == spec.kwargs
    v0 = gym.make("steer_env/ISO3888-2-Paper-v0").unwrapped.config
    assert v0 == EnvConfig(track="iso3888-2")
    assert v0.reward_mode == "paper" and v0.control_hz == 20.0


@pytest.mark.parametrize("kmh", [40.0, 60.0, 80.0, 120.0])
def test_action_scale_follows_speed_steady_state(kmh):
    """Holding psi = psi_ay_limit(V) with linear tyres and no freeplay settles at a_y = limit."""
    cfg = EnvConfig(track="iso3888-2", action_mode="angle", action_scaling="speed",
                    speed_kmh=kmh)
    psi = cfg.psi_ay_limit_rad(kmh)
    assert cfg.action_scale(kmh) == pytest.approx(min(4.0, cfg.action_margin * psi))
    from steer_env import SteeringParams, VehicleParams
    from steer_env.simulate import make_run_spec, simulate_batch

    sig = np.full((1, 400), psi)
    sig[0, :20] = psi * np.arange(20) / 20  # a 1 s ramp, then hold for 19 s
    spec = make_run_spec(None, kmh, SteeringParams(), VehicleParams(tyre="linear"),
                         duration_s=20.0)
    r = simulate_batch(sig, [spec], signal_dt=0.05)
    assert abs(r.run(0).a_y[-1]) == pytest.approx(4.0, rel=0.01)


def test_scale_decreases_with_speed():
    cfg = EnvConfig(track="iso3888-2", action_mode="angle", action_scaling="speed")
    s = [cfg.action_scale(v) for v in (40, 60, 80, 100)]
    assert all(a > b for a, b in itertools.pairwise(s))
    assert 0.55 < cfg.psi_ay_limit_rad(80) < 0.65  # issue 13: about 0.6 rad at 80 km/h


def _extreme_policies(rng):
    return {
        "zero": lambda obs, k: 0.0,
        "left": lambda obs, k: 1.0,
        "bang-bang": lambda obs, k: 1.0 if k % 2 else -1.0,
        "random": lambda obs, k: float(rng.uniform(-1, 1)),
        "random-small": lambda obs, k: float(rng.uniform(-0.3, 0.3)),
        "slow-sine": lambda obs, k: float(np.sin(0.3 * k)),
    }


@pytest.mark.parametrize("env_id", V1_IDS)
def test_reward_bounded_and_success_beats_every_violation(env_id):
    rng = np.random.default_rng(0)
    env = gym.make(env_id)
    u = env.unwrapped
    bound, success_bound = u.reward_bound, u.success_bound
    assert np.isfinite(bound) and bound > success_bound > 0
    track = u.config.track
    returns = {"success": [], "violation": []}
    for seed in range(3):
        pols = {**_extreme_policies(rng), "signal": signal_policy(env, track)}
        for name, pol in pols.items():
            opts = ZERO if name == "signal" else None
            rew, infos = play(env, pol, seed=seed, options=opts)
            assert np.all(np.abs(rew) <= bound), name
            assert np.all(rew <= 0.0)
            end = infos[-1]
            if end["is_success"]:
                returns["success"].append(rew.sum())
                assert np.isfinite(end["jw"]) and end["jw"] == end["jw_so_far"]
            elif failure_name(end["failure_code"]) != "time_limit":
                returns["violation"].append(rew.sum())
                assert end["jw"] == np.inf
    assert returns["success"] and returns["violation"]
    # the proof: success >= -success_bound > -success_bound - penalty >= violation
    assert min(returns["success"]) >= -success_bound
    assert max(returns["violation"]) < -success_bound
    assert min(returns["success"]) > max(returns["violation"])


@pytest.mark.parametrize("track", ["iso3888-2", "iso3888-1", "overtaking"])
def test_return_is_minus_jw_and_info_jw_matches_simulate(track):
    env_id = {t: i for i, t in steer_env.ENV_IDS.items() if i.endswith("-v1")}[track]
    env = gym.make(env_id, **ZERO)
    rew, infos = play(env, signal_policy(env, track))
    end = infos[-1]
    assert end["is_success"], failure_name(end["failure_code"])
    # the same psi(t) through simulate (angle samples at 5 Hz, linear ramps)
    h = env.unwrapped.config.control_dt
    psi = np.concatenate([[0.0], np.array(infos[0]["actions"]) * env.unwrapped.core.rows.scale[0]])
    sim = simulate(psi, track=track, signal_dt=h)
    assert np.isfinite(sim.jw)
    assert end["jw"] == pytest.approx(sim.jw, rel=1e-9)
    d_min = min(i["d_m"] for i in infos)
    if d_min >= env.unwrapped.config.d_floor_m:
        assert -rew.sum() == pytest.approx(end["jw"], rel=1e-9)


def test_kappa_cap_below_floor_and_paper_flag():
    """A pass closer than d_floor pays the capped precision; reward_mode='paper' restores the
    exact reward on the same env."""
    env = gym.make("steer_env/Overtaking-v1", **ZERO)
    cfg = env.unwrapped.config
    # hug the corridor's edge: a deliberately imprecise policy
    pol = signal_policy(env, "overtaking")
    rew, infos = play(env, lambda o, k: pol(o, k) * 1.08)
    paper = gym.make("steer_env/Overtaking-v1", reward_mode="paper", **ZERO)
    rew_p, infos_p = play(paper, lambda o, k: pol(o, k) * 1.08)
    assert [i["jw_so_far"] for i in infos] == [i["jw_so_far"] for i in infos_p]
    if infos[-1]["is_success"]:
        assert -rew_p.sum() == pytest.approx(infos_p[-1]["jw"], rel=1e-9)
        d_min = min(i["d_m"] for i in infos)
        expected = (infos[-1]["jw_steering"] + infos[-1]["jw_comfort"]
                    + min(infos[-1]["jw_precision"], 1.0 / cfg.d_floor_m**2))
        assert -rew.sum() == pytest.approx(expected, rel=1e-9)
        assert (d_min < cfg.d_floor_m) == (-rew.sum() < infos[-1]["jw"] - 1e-9)


@pytest.mark.parametrize("env_id", V1_IDS)
def test_observations_are_order_one(env_id):
    rng = np.random.default_rng(1)
    env = gym.make(env_id, privileged=True)
    scale = env.unwrapped.observation_scale
    assert env.observation_space.shape == scale.shape
    worst = 0.0
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        for _ in range(200):
            obs, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
            assert env.observation_space.contains(obs)
            worst = max(worst, float(np.abs(obs).max()))
            if term or trunc:
                break
    assert worst < 10.0


def test_scaled_observation_is_si_times_scale():
    a = LaneChangeEnv(track="overtaking", preview_features="bounds+gate", **ZERO)
    b = LaneChangeEnv(track="overtaking", preview_features="bounds+gate",
                      observation_scaling=True, **ZERO)
    oa, _ = a.reset(seed=0)
    ob, _ = b.reset(seed=0)
    for _ in range(30):
        act = np.array([0.05], dtype=np.float32)
        oa = a.step(act)[0]
        ob = b.step(act)[0]
    assert np.allclose(ob * b.observation_scale, oa, rtol=1e-6, atol=1e-6)


def test_next_gate_preview_tells_the_overtaking_transitions_apart():
    env = LaneChangeEnv(track="overtaking", preview_features="bounds+gate", **ZERO)
    env.reset(seed=0)
    names = env.observation_names
    track = env.track
    entry = track.segments[1]
    exit_ = track.segments[3]
    corridor, finish = track.segments[2], track.segments[4]
    st = env.core.kb.S[0]
    seen = {}
    for label, seg in (("entry", entry), ("exit", exit_)):
        st[steer_env.physics.layout.S_X] = 0.5 * (seg.x_start_m + seg.x_end_m) - 20.0
        st[steer_env.physics.layout.S_Y] = 0.0
        obs = env.step(np.zeros(1, np.float32))[0]
        seen[label] = dict(zip(names, obs.tolist(), strict=True))
    # the bounds in force 20 m ahead are the same road edges in both transitions ...
    for side in ("right", "left"):
        assert seen["entry"][f"preview_20m_{side}_m"] == pytest.approx(
            seen["exit"][f"preview_20m_{side}_m"], abs=0.05)
    # ... but the next gate is the left-lane corridor on entry and the right lane on exit
    y_entry = seen["entry"]["y_m"]
    y_exit = seen["exit"]["y_m"]
    assert seen["entry"]["preview_20m_gate_left_m"] + y_entry == pytest.approx(
        corridor.y_left_m, abs=1e-4)
    assert seen["exit"]["preview_20m_gate_right_m"] + y_exit == pytest.approx(
        finish.y_right_m, abs=1e-4)


@pytest.mark.parametrize("track", ["iso3888-1", "overtaking"])
def test_residual_zero_action_plays_the_stored_signal(track):
    env_id = {t: i for i, t in steer_env.ENV_IDS.items() if i.endswith("-v1")}[track]
    res = gym.make(env_id, residual_signal="default", **ZERO)
    plain = gym.make(env_id, **ZERO)
    rew_r, inf_r = play(res, lambda o, k: 0.0)
    assert inf_r[-1]["is_success"]
    h = res.unwrapped.config.control_dt
    k = np.arange(1, len(rew_r) + 1)
    psi = np.concatenate([[0.0], two_pulse_samples(DEFAULT_SIGNALS[track], k * h)[0]])
    sim = simulate(psi, track=track, signal_dt=h)
    assert inf_r[-1]["jw"] == pytest.approx(sim.jw, rel=1e-9)
    assert res.unwrapped.core.rows.scale[0] == pytest.approx(
        res.unwrapped.config.residual_gain * plain.unwrapped.core.rows.scale[0])


def test_residual_needs_angle_mode_and_valid_signal():
    with pytest.raises(ValueError, match="residual_signal"):
        EnvConfig(track="iso3888-1", action_mode="rate", residual_signal="default")
    with pytest.raises(ValueError, match="residual_signal"):
        EnvConfig(track="iso3888-1", action_mode="angle", residual_signal=(1, 2, 3))
    with pytest.raises(ValueError, match="residual_signal"):
        EnvConfig(track="iso3888-1", action_mode="angle", residual_signal="best")


def test_curriculum_widens_gates_from_next_reset():
    env = gym.make("steer_env/ISO3888-2-v1", **ZERO)
    _, info0 = env.reset(seed=0)
    env.unwrapped.set_curriculum(gate_widen_m=0.5)
    assert env.unwrapped.gate_widen_m == 0.5
    _, info1 = env.reset(seed=0)
    assert info1["d_m"] == pytest.approx(info0["d_m"] + 0.5, abs=1e-9)
    with pytest.raises(ValueError, match="gate_widen_m"):
        env.unwrapped.set_curriculum(gate_widen_m=-1.0)
    env.unwrapped.set_curriculum(gate_widen_m=0.0)
    _, info2 = env.reset(seed=0)
    assert info2["d_m"] == info0["d_m"]


def test_start_offset_draws_only_when_on():
    a = LaneChangeEnv(track="iso3888-1")
    b = LaneChangeEnv(track="iso3888-1", start_offset_range_m=0.2)
    ys = []
    for seed in range(4):
        _, ia = a.reset(seed=seed)
        _, ib = b.reset(seed=seed)
        assert ia["freeplay_rad"] == ib["freeplay_rad"]  # same draws before the offset
        ys.append(float(b.core.kb.S[0, steer_env.physics.layout.S_Y]))
        assert a.core.kb.S[0, steer_env.physics.layout.S_Y] == 0.0
    assert len(set(ys)) == 4 and max(abs(y) for y in ys) <= 0.2


def test_vector_and_sb3_agree_with_single_on_v1():
    from steer_env.adapters.sb3 import make_sb3_vec_env

    n = 3
    rng = np.random.default_rng(2)
    acts = rng.uniform(-0.5, 0.5, (40, n)).astype(np.float32)
    venv = gym.make_vec("steer_env/Overtaking-v1", num_envs=n,
                        vectorization_mode="vector_entry_point")
    sb3 = make_sb3_vec_env("steer_env/Overtaking-v1", n_envs=n, seed=7)
    singles = [gym.make("steer_env/Overtaking-v1") for _ in range(n)]
    ov, _ = venv.reset(seed=7)
    os_ = sb3.reset()
    o1 = np.stack([s.reset(seed=7 + i)[0] for i, s in enumerate(singles)])
    assert np.array_equal(ov, o1) and np.array_equal(os_, o1)
    for k in range(40):
        ov, rv, *_ = venv.step(acts[k][:, None])
        os_, rs, *_ = sb3.step(acts[k][:, None])
        outs = [s.step(acts[k][i : i + 1]) for i, s in enumerate(singles)]
        if any(o[2] or o[3] for o in outs):
            break
        assert np.array_equal(ov, np.stack([o[0] for o in outs]))
        assert np.array_equal(rv, np.array([o[1] for o in outs]))
        assert np.array_equal(os_, ov) and np.array_equal(rs, rv.astype(np.float32))


def test_unknown_keyword_uses_pythons_wording():
    """TorchRL's GymEnv retries without ``frameskip`` only on Python's standard message."""
    with pytest.raises(TypeError, match="got an unexpected keyword argument 'frameskip'"):
        gym.make("steer_env/Overtaking-v1", frameskip=1)


def test_constrained_mode_costs_a_violation_and_goes_on():
    """terminate_on_violation=False: the violating episode continues without a penalty, each
    step's cost is the increment of the violation measure, and the end reports Jw = inf."""
    hard = gym.make("steer_env/ISO3888-1-v1", **ZERO)
    soft = gym.make("steer_env/ISO3888-1-v1", terminate_on_violation=False, **ZERO)
    rew_h, inf_h = play(hard, lambda o, k: 0.0)  # straight on: into the offset gate
    rew_s, inf_s = play(soft, lambda o, k: 0.0)
    assert failure_name(inf_h[-1]["failure_code"]) == "boundary" and len(rew_s) > len(rew_h)
    costs = np.array([i["cost"] for i in inf_s[1:]])
    assert np.all(costs >= 0.0) and costs.sum() > 0.0
    assert np.all(costs[: len(rew_h) - 1] == 0.0)  # nothing before the first violation
    assert np.all(rew_s >= -soft.unwrapped.success_bound)  # no penalty anywhere
    end = inf_s[-1]
    assert end["jw"] == np.inf and not end["is_success"]
    assert failure_name(end["failure_code"]) == "boundary"
    # a clean episode costs nothing
    _, inf_c = play(soft, signal_policy(soft, "iso3888-1"))
    assert inf_c[-1]["is_success"] and all(i["cost"] == 0.0 for i in inf_c)
