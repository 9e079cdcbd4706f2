"""The stable-baselines3 VecEnv adapter: SB3 conventions, attributes, training smoke test, and
the README's training example."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import VecMonitor

from steer_env.adapters.sb3 import LaneChangeSB3VecEnv, make_sb3_vec_env
from steer_env.envs.config import failure_name

README = Path(__file__).resolve().parents[1] / "README.md"


def test_terminal_observation_truncation_flag_and_reset_infos():
    venv = make_sb3_vec_env("steer_env/ISO3888-2-Paper-v0", n_envs=3, seed=0, freeplay_rad=0.0,
                            friction_nm=0.0)
    obs = venv.reset()
    assert obs.shape == (3, 24) and obs.dtype == np.float32
    assert venv.reset_infos[0]["t_s"] == 0.0
    for _ in range(200):
        obs, _rew, done, infos = venv.step(np.zeros((3, 1), dtype=np.float32))
        if done.any():
            break
    assert done.all()  # driving straight: the same boundary failure in every sub-env
    for i in range(3):
        assert failure_name(infos[i]["failure_code"]) == "boundary"
        assert infos[i]["TimeLimit.truncated"] is False
        term_obs = infos[i]["terminal_observation"]
        assert term_obs.shape == (24,) and not np.array_equal(term_obs, obs[i])
        assert venv.reset_infos[i]["t_s"] == 0.0
    assert np.array_equal(obs[:, :8], venv.reset()[:, :8])  # the new episodes' start


def test_truncation_sets_timelimit_truncated():
    venv = LaneChangeSB3VecEnv(2, env_id="steer_env/Overtaking-Paper-v0")
    venv.seed(1)
    venv.reset()
    venv.core.kb.P[:, 29] = 0.2  # P_TMAX: reach the time limit in 4 steps
    for _ in range(4):
        _, _, done, infos = venv.step(np.zeros((2, 1), dtype=np.float32))
    assert done.all() and all(i["TimeLimit.truncated"] for i in infos)
    assert all(failure_name(i["failure_code"]) == "time_limit" for i in infos)


def test_seed_reproduces_and_attributes():
    a = np.random.default_rng(0).uniform(-1, 1, (50, 2, 1)).astype(np.float32)
    runs = []
    for _ in range(2):
        venv = make_sb3_vec_env("steer_env/ISO3888-1-Paper-v0", n_envs=2)
        venv.seed(42)
        obs = [venv.reset()]
        obs += [venv.step(x)[0] for x in a]
        runs.append(np.array(obs))
    assert np.array_equal(runs[0], runs[1])
    assert venv.get_attr("render_mode") == [None, None]
    params = venv.env_method("get_params")
    assert params[0]["freeplay_rad"] != params[1]["freeplay_rad"]
    venv.set_attr("freeplay_rad", 0.07, indices=[1])
    venv.env_method("set_params", friction_nm=2.0, indices=0)
    venv.reset()
    p = venv.env_method("get_params")
    assert p[1]["freeplay_rad"] == 0.07 and p[0]["friction_nm"] == 2.0
    assert venv.get_attr("freeplay_rad") == [None, 0.07]
    venv.set_options({"speed_kmh": 55.0})
    venv.reset()
    assert [q["speed_kmh"] for q in venv.env_method("get_params")] == [55.0, 55.0]
    venv.reset()  # options are used once
    assert venv.env_method("get_params")[0]["speed_kmh"] == 60.0
    with pytest.raises(AttributeError, match="no attribute"):
        venv.get_attr("nonexistent")
    with pytest.raises(ValueError, match="unknown"):
        venv.env_method("set_params", friction=1.0)
    assert venv.env_is_wrapped(VecMonitor) == [False, False]


def test_errors():
    with pytest.raises(ValueError, match="env_id"):
        LaneChangeSB3VecEnv(2, env_id="steer_env/Nope-v0")
    with pytest.raises(TypeError, match="allowed"):
        LaneChangeSB3VecEnv(2, env_id="steer_env/ISO3888-2-Paper-v0", frcition_nm=1.0)
    venv = LaneChangeSB3VecEnv(2, env_id="steer_env/ISO3888-2-Paper-v0")
    venv.reset()
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.array([[0.0], [np.nan]], dtype=np.float32))


def test_ppo_learns_a_few_steps_through_vecmonitor():
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy

    venv = VecMonitor(make_sb3_vec_env("steer_env/ISO3888-2-Paper-v0", n_envs=4, seed=0))
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=512)
    mean, _ = evaluate_policy(model, venv, n_eval_episodes=4)
    assert np.isfinite(mean) and mean < 0.0


def readme_example() -> str:
    text = README.read_text()
    m = re.search(r"<!-- section: envs -->(.*?)<!-- /section: envs -->", text, re.S)
    assert m, "README envs section missing"
    blocks = re.findall(r"```python\n(.*?)```", m.group(1), re.S)
    train = [b for b in blocks if "learn(" in b]
    assert train, "no training example in the README envs section"
    return train[0]


def test_readme_training_example_runs():
    code = readme_example()
    assert len(code.strip().splitlines()) <= 10
    small = re.sub(r"total_timesteps=[\d_]+", "total_timesteps=256", code)
    small = re.sub(r"n_steps=\d+", "n_steps=32", small)
    small = re.sub(r"batch_size=\d+", "batch_size=64", small)
    small = re.sub(r"\.save\([^)]*\)", ".policy", small)
    exec(compile(small, "README example", "exec"), {})


def test_set_attr_and_set_params_are_validated_at_the_call():
    from steer_env.adapters.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env("steer_env/Overtaking-v1", n_envs=2, seed=0)
    with pytest.raises(ValueError, match=r"freeplay_rad.*\[0.0, 0.5\]"):
        venv.set_attr("freeplay_rad", 5.0)
    with pytest.raises(ValueError, match="must be a number"):
        venv.env_method("set_params", freeplay_rad="x")
    with pytest.raises(ValueError, match="must be a number"):
        venv.set_attr("friction_nm", True)
    assert venv.get_attr("freeplay_rad") == [None, None]  # nothing was stored


def test_step_before_reset_is_refused():
    from steer_env.adapters.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env("steer_env/Overtaking-v1", n_envs=2, seed=0)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros((2, 1), dtype=np.float32))


def test_curriculum_through_env_method_and_get_attr():
    from steer_env.adapters.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env("steer_env/ISO3888-2-v1", n_envs=2, seed=0,
                            freeplay_rad=0.0, friction_nm=0.0)
    venv.reset()
    d0 = [i["d_m"] for i in venv.reset_infos]
    venv.env_method("set_curriculum", gate_widen_m=0.5, indices=[0])
    assert venv.get_attr("gate_widen_m") == [0.5, 0.5]
    venv.reset()
    assert [i["d_m"] for i in venv.reset_infos] == pytest.approx([d + 0.5 for d in d0])
