"""Ray RLlib against the real package: one PPO iteration on a remote env runner and an env
runner on the native vector env, both by Gymnasium's ``"module:EnvId"`` form alone (issue 24:
no registration needed), and the older creators of ``steer_env.adapters.rllib``, which still
work."""

from __future__ import annotations

import subprocess
import sys

import pytest

pytest.importorskip(
    "ray.rllib", reason="ray[rllib] is not installed (pip install 'steer-env[dist]')")

import gymnasium as gym
import numpy as np
import ray
from ray.rllib.algorithms.ppo import PPOConfig

import steer_env
from steer_env.adapters.rllib import make_rllib_env, register_rllib_envs
from steer_env.envs.registry import VERSIONS


def test_import_steer_env_does_not_import_ray():
    code = ("import sys, steer_env; "
            "print('ray' in sys.modules, 'steer_env.adapters.rllib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False False"


def test_register_covers_every_id_and_rejects_unknown():
    from ray.tune.registry import ENV_CREATOR, _global_registry

    assert register_rllib_envs() == list(steer_env.ENV_IDS)
    # every track in every version, and the torque id
    assert len(steer_env.CURRENT_IDS) == 3 * len(VERSIONS) + 1
    assert all(_global_registry.contains(ENV_CREATOR, i) for i in steer_env.ENV_IDS)
    with pytest.raises(ValueError, match="unknown"):
        register_rllib_envs(["steer_env/Nope-v1"])


def test_creator_single_and_native_vector():
    env = make_rllib_env("steer_env/Overtaking-v1", {"freeplay_rad": 0.05, "friction_nm": 1.0})
    obs, info = env.reset(seed=0)
    assert obs.shape == (40,) and info["freeplay_rad"] == 0.05
    venv = make_rllib_env("steer_env/ISO3888-2-v1", {"num_envs": 3})
    assert isinstance(venv, gym.vector.VectorEnv) and venv.num_envs == 3
    assert type(venv.unwrapped).__name__ == "LaneChangeVectorEnv"
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (3, 40)
    with pytest.raises(TypeError, match="unexpected keyword argument"):
        make_rllib_env("steer_env/Overtaking-v1", {"no_such_keyword": 1})


def test_env_runner_on_the_native_vector_env():
    from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner

    config = (
        PPOConfig()
        .environment("steer_env:steer_env/ISO3888-2-v2", env_config={"freeplay_rad": 0.05})
        .env_runners(num_envs_per_env_runner=4, gym_env_vectorize_mode="vector_entry_point")
    )
    runner = SingleAgentEnvRunner(config=config)  # local: no Ray cluster needed
    try:
        assert type(runner.env.unwrapped).__name__ == "LaneChangeVectorEnv"
        episodes = runner.sample(num_timesteps=200)
    finally:
        runner.stop()
    assert sum(len(e) for e in episodes) >= 200  # whole vector steps: may overshoot
    done = [e for e in episodes if e.is_done]
    assert done and all(np.isfinite(e.get_return()) for e in done)
    assert all(e.get_infos()[-1]["freeplay_rad"] == 0.05 for e in done)


def test_ppo_iteration_on_a_remote_env_runner():
    # README's RLlib snippet (run as it stands by test_readme_snippets.py), plus a check that
    # the env was made on the remote runner
    ray.init(address="local", num_cpus=2, include_dashboard=False)
    try:
        config = (
            PPOConfig()
            .environment("steer_env:steer_env/Overtaking-v2", env_config={"freeplay_rad": 0.05})
            .env_runners(num_env_runners=1, num_envs_per_env_runner=1)
            .training(train_batch_size=200, minibatch_size=64, num_epochs=1)
        )
        algo = config.build_algo()
        try:
            result = algo.train()
            # the env was made on the remote runner (a bare id fails there: NamespaceNotFound;
            # the steer_env: prefix imports the package in the runner's process)
            names = algo.env_runner_group.foreach_env_runner(
                lambda r: type(r.env.unwrapped.envs[0].unwrapped).__name__,
                local_env_runner=False)
        finally:
            algo.stop()
    finally:
        ray.shutdown()
    assert names == ["LaneChangeEnv"]
    sampled = result["env_runners"]["num_env_steps_sampled"]
    assert sampled >= 200
    assert np.isfinite(result["learners"]["default_policy"]["total_loss"])
