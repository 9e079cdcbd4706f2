"""TorchRL against the real package: ``GymEnv`` on a registered id (with its info readers),
``GymEnv(num_envs=...)`` (Gymnasium's AsyncVectorEnv underneath), and ``GymWrapper`` on the
native vector env, each through TorchRL's ``check_env_specs`` (issue 24: the info's Python
scalars and its ``failure`` None broke the readers)."""

from __future__ import annotations

import pytest

pytest.importorskip(
    "torchrl", reason="torchrl is not installed (pip install 'steer-env[torchrl]')")

import gymnasium as gym
import numpy as np
import torch
from torchrl.data import Unbounded
from torchrl.envs import GymEnv, GymWrapper
from torchrl.envs.gym_like import default_info_dict_reader
from torchrl.envs.utils import check_env_specs

import steer_env  # noqa: F401  (registers the ids)
from steer_env.envs.config import INFO_FLOAT_KEYS

ID = "steer_env/Overtaking-v2"


def _vector_env(num_envs: int = 4) -> gym.vector.VectorEnv:
    # TorchRL refuses Gymnasium's default NEXT_STEP autoreset: same_step (or DISABLED)
    return gym.make_vec(ID, num_envs=num_envs, vectorization_mode="vector_entry_point",
                        autoreset_mode="same_step")


def test_gymenv_on_a_registered_id():
    # GymEnv passes frameskip and needs Python's "got an unexpected keyword argument" TypeError
    # to drop it
    env = GymEnv(ID, freeplay_rad=0.05)
    check_env_specs(env)
    rollout = env.rollout(max_steps=200)  # a TensorDict; stops at the episode's end

    assert env.observation_spec["observation"].shape == (40,)
    assert rollout["next", "done"][-1].item()
    assert torch.isfinite(rollout["next", "reward"]).all()
    assert env._env.unwrapped.get_params()["freeplay_rad"] == 0.05  # the keyword arrived


def test_default_info_dict_reader_reads_the_info():
    """Every key with its own dtype (no keys given); a listed key with its spec; a listed key
    without one reads too (it failed on a Python bool: no ``.dtype``), though TorchRL's
    float32 default spec then differs from the bool it reads."""
    env = GymEnv(ID)
    env.set_info_dict_reader(default_info_dict_reader())
    check_env_specs(env)
    r = env.rollout(30)
    assert {k: r["next", k].dtype for k in ("jw", "failure_code", "is_success")} == {
        "jw": torch.float64, "failure_code": torch.int64, "is_success": torch.bool}
    assert all(("next", k) in r.keys(True) for k in INFO_FLOAT_KEYS)

    env = GymEnv(ID)
    env.set_info_dict_reader(default_info_dict_reader(
        ["is_success"], spec=[Unbounded((), dtype=torch.bool)]))
    check_env_specs(env)
    assert env.rollout(30)["next", "is_success"].dtype == torch.bool

    env = GymEnv(ID)
    env.set_info_dict_reader(default_info_dict_reader(["is_success"]))
    r = env.rollout(30)  # stops at the episode's end
    assert r["next", "is_success"].shape == r["next", "done"].shape[:1]


def test_gymenv_with_num_envs():
    """``GymEnv(num_envs=4)`` runs Gymnasium's AsyncVectorEnv (4 processes: the ``steer_env:``
    prefix imports the package in each) and stacks their infos: numeric only, so no
    ``replace_none`` IndexError."""
    env = GymEnv("steer_env:" + ID, num_envs=4)
    try:
        check_env_specs(env)
        r = env.rollout(60, break_when_any_done=False)
    finally:
        env.close()
    assert r.shape == (4, 60) and r["next", "done"].any()
    assert np.isfinite(r["next", "reward"].numpy()).all()


def test_native_vector_env_check_env_specs_and_rollout():
    """The vector info is numeric only, so TorchRL's reader stacks it; rollouts run through
    same-step autoresets."""
    venv = GymWrapper(_vector_env())
    check_env_specs(venv)
    venv.set_seed(0)
    rollout = venv.rollout(40, break_when_any_done=False)
    assert rollout.shape == (4, 40)
    assert rollout["next", "done"].sum().item() > 0
    assert rollout["next", "failure_code"].dtype == torch.int64
    assert np.isfinite(rollout["next", "reward"].numpy()).all()
