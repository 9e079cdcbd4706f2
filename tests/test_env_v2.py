"""The v2 ids (issue 22): the return of a successful episode is -log(1 + Jw), a monotone
function of Jw at every clearance down to ``d_floor_m`` = 0.1 mm; every reward is bounded by
``reward_bound`` and every successful episode returns more than every violating one; and the
return ranks feasible episodes exactly as -Jw does (the alignment check)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from test_env_v1 import ZERO, _extreme_policies, play, signal_policy

import steer_env
from experiments.alignment import episodes, false_ties, signal_variants, spearman
from steer_env.envs import V1_KWARGS, env_kwargs
from steer_env.envs.config import failure_name
from steer_env.envs.registry import V2_KWARGS
from steer_env.signals import two_pulse_samples

V2_IDS = sorted(i for i in steer_env.ENV_IDS if i.endswith("-v2") and "Torque" not in i)
TORQUE_ID = "steer_env/ISO3888-2-Torque-v2"


def test_v2_registration_changes_the_reward_only():
    assert len(V2_IDS) == 3
    for env_id in V2_IDS:
        kw = env_kwargs(env_id)
        v1 = env_kwargs(env_id.replace("-v2", "-v1"))
        assert {k for k in kw if kw[k] != v1.get(k)} == {"reward_mode", "d_floor_m",
                                                         "penalty_base", "penalty_progress"}
        assert gym.spec(env_id).kwargs == kw
    assert V2_KWARGS["reward_mode"] == "log" and set(V1_KWARGS) <= set(V2_KWARGS)


@pytest.mark.parametrize("env_id", V2_IDS)
def test_reward_bounded_and_success_beats_every_violation(env_id):
    """The proof (``steer_env.envs.reward``): a successful episode's rewarded criterion is at
    most the bound B, so it returns >= -log(1 + B) = -success_bound; a violating one pays the
    penalty success_bound + penalty_base + ... > success_bound on its last step and nothing
    positive before. Checked on extreme policies and the stored feasible signal."""
    rng = np.random.default_rng(0)
    env = gym.make(env_id)
    u = env.unwrapped
    bound, success_bound = u.reward_bound, u.success_bound
    assert np.isfinite(bound) and bound > success_bound > 0
    returns = {"success": [], "violation": []}
    for seed in range(3):
        pols = {**_extreme_policies(rng), "signal": signal_policy(env, u.config.track)}
        for name, pol in pols.items():
            rew, infos = play(env, pol, seed=seed, options=ZERO if name == "signal" else None)
            assert np.all(np.abs(rew) <= bound) and np.all(rew <= 0.0), name
            end = infos[-1]
            if end["is_success"]:
                returns["success"].append(rew.sum())
                assert rew.sum() == pytest.approx(-np.log1p(end["jw"]), rel=1e-12)
            elif failure_name(end["failure_code"]) != "time_limit":
                returns["violation"].append(rew.sum())
    assert returns["success"] and returns["violation"]
    assert min(returns["success"]) >= -success_bound > max(returns["violation"])


def _episodes(env_id: str, rng: np.random.Generator, n_signals: int = 24, n_driver: int = 6):
    """(Jw, return, the info at the end) of every feasible episode of a spread of policies:
    open-loop signals played through the env on random friction cells, the preview driver on
    the env's own draws."""
    from baselines.driver import PreviewDriver

    env = gym.make(env_id)
    u = env.unwrapped
    h = u.config.control_dt
    out = []
    for k, x in enumerate(signal_variants(u.config.track, n_signals, rng)):
        cell = {"freeplay_rad": 0.0, "friction_nm": float(rng.uniform(0.0, 8.1))}

        def pol(obs, step, x=x):  # psi at each step's end, as an angle action
            return float(two_pulse_samples(x, (step + 1) * h)[0]) / float(u.core.rows.scale[0])

        rew, infos = play(env, pol, seed=k, options=cell)
        if infos[-1]["is_success"]:
            out.append((infos[-1]["jw"], rew.sum(), infos[-1]))
    driver = PreviewDriver()
    for seed in range(n_driver):
        obs, info = env.reset(seed=seed)
        driver.reset(env, info)
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, info = env.step(driver.act(obs))
            total += r
            done = term or trunc
        if info["is_success"]:
            out.append((info["jw"], total, info))
    return out


@pytest.mark.parametrize("env_id", V2_IDS)
def test_the_return_ranks_feasible_episodes_as_minus_jw(env_id):
    """Alignment: the rank correlation between return and -Jw over feasible episodes of a
    spread of policies is 1 (>= 0.99 asked), and no two returns tie where their Jw differ."""
    eps = _episodes(env_id, np.random.default_rng(1))
    jw = np.array([e[0] for e in eps])
    ret = np.array([e[1] for e in eps])
    assert len(jw) >= 10 and jw.max() > 1.05 * jw.min()
    assert spearman(ret, -jw) >= 0.99
    np.testing.assert_allclose(ret, -np.log1p(jw), rtol=1e-12)
    order = np.argsort(jw)
    strictly = np.diff(jw[order]) > 0.0
    assert np.all(np.diff(ret[order])[strictly] < 0.0)


def test_the_shipped_agents_episodes_rank_as_minus_jw_too():
    """The alignment check with the shipped Overtaking-v2 agents beside open loops, noisy open
    loops and the driver (experiments.alignment; the full figures: results/alignment.md)."""
    eps = episodes("steer_env/Overtaking-v2", 2, np.random.default_rng(3))
    sources = {e.source for e in eps}
    assert {"agents", "signals", "driver"} <= sources, sources
    jw = np.array([e.jw for e in eps])
    ret = np.array([e.ret for e in eps])
    assert spearman(ret, -jw) >= 0.99 and false_ties(eps) == 0


def test_v1_was_blind_below_its_floor_where_v2_sees():
    """On ISO 3888-2 every feasible pass of these policies is closer than v1's 0.1 m floor: v1's
    return pays the capped precision w2 / 0.1^2 = 100 for all of them (the ties of issue 22),
    v2's the exact one."""
    eps = _episodes("steer_env/ISO3888-2-v1", np.random.default_rng(1), n_driver=0)
    assert len(eps) >= 5
    for _, ret, info in eps:
        assert info["jw_precision"] > 100.0  # d_min < 0.1 m
        assert ret == pytest.approx(-(100.0 + info["jw_steering"] + info["jw_comfort"]),
                                    rel=1e-9)
    eps2 = _episodes("steer_env/ISO3888-2-v2", np.random.default_rng(1), n_driver=0)
    for _, ret, info in eps2:
        assert ret == pytest.approx(-np.log1p(info["jw"]), rel=1e-12)


def test_the_torque_id_is_the_v2_task_with_torque_actions():
    """ISO 3888-2 with the driver's torque as the action: the v2 reward and its ordering; a
    steady torque moves the steering wheel against the gear (freeplay inside the loop)."""
    kw = env_kwargs(TORQUE_ID)
    assert kw["action_mode"] == "torque" and kw["control_hz"] == 20.0
    v2 = env_kwargs("steer_env/ISO3888-2-v2")
    assert {**v2, "action_mode": "torque", "control_hz": 20.0} == kw
    rng = np.random.default_rng(0)
    env = gym.make(TORQUE_ID)
    u = env.unwrapped
    assert u.core.rows.scale[0] == u.config.torque_max_nm
    for name, pol in _extreme_policies(rng).items():
        rew, infos = play(env, pol, seed=1)
        assert np.all(np.abs(rew) <= u.reward_bound) and np.all(rew <= 0.0), name
        if failure_name(infos[-1]["failure_code"]) not in (None, "time_limit"):
            assert rew.sum() < -u.success_bound
    env = gym.make(TORQUE_ID, freeplay_rad=0.1, friction_nm=0.0)
    rew, infos = play(env, lambda obs, k: 0.02 if k < 4 else 0.0)
    psi = env.unwrapped.core.kb.S[0, 1]  # S_PSI: the wheel turned by the torque
    assert abs(psi) > 0.0
