"""Ray RLlib: nothing is needed but Gymnasium's ``"module:EnvId"`` syntax.

``config.environment("steer_env:steer_env/Overtaking-v2", env_config={...})``: RLlib's env
runners make the env with ``gymnasium.make``, and the ``steer_env:`` prefix makes Gymnasium
import ``steer_env`` (which registers the ids) in each runner's process first, so remote
runners find the ids (a bare ``"steer_env/Overtaking-v2"`` fails there with
``NamespaceNotFound: steer_env``: only the driver imported ``steer_env``). The same prefix
serves CleanRL and every other client that calls ``gymnasium.make`` in a process of its own.
``env_config`` holds the env's flat keywords (``freeplay_rad``, ``speed_range_kmh``, ...;
unknown names raise ``TypeError``). With ``.env_runners(num_envs_per_env_runner=64,
gym_env_vectorize_mode="vector_entry_point")`` each runner makes the native vector env (all
its sub-envs in one numba call) through ``gymnasium.make_vec``. Example (``pip install
"steer-env[dist]"``; README's "Use it from your RL library" runs it)::

    import ray
    from ray.rllib.algorithms.ppo import PPOConfig

    ray.init(num_cpus=2, include_dashboard=False)
    config = (
        PPOConfig()
        .environment("steer_env:steer_env/Overtaking-v2", env_config={"freeplay_rad": 0.05})
        .env_runners(num_env_runners=1, num_envs_per_env_runner=1)
        .training(train_batch_size=200, minibatch_size=64, num_epochs=1)
    )
    algo = config.build_algo()
    print(algo.train()["env_runners"]["num_env_steps_sampled"])

What is left here, for code written against it: ``register_rllib_envs()`` registers an RLlib
env creator (``make_rllib_env``) under each bare id, which the prefix makes unnecessary.
``import steer_env`` never imports Ray: this module is imported only by whoever calls it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from steer_env.envs.registry import ENV_IDS

__all__ = ["make_rllib_env", "register_rllib_envs"]


def make_rllib_env(env_id: str, env_config: Mapping[str, Any] | None = None) -> Any:
    """Make one steer-env env for RLlib (the creator ``register_rllib_envs`` registers).

    Imports ``steer_env`` first, so the Gymnasium ids exist in whichever process (a remote env
    runner) calls it. ``env_config`` (RLlib's ``EnvContext``, a dict) holds the env's keywords;
    a ``num_envs`` entry (what RLlib adds in ``vector_entry_point`` mode) makes the native
    vector env with that many sub-envs instead of a single env.
    """
    import gymnasium as gym

    import steer_env  # noqa: F401  (registers the ids in this process)

    if env_id not in ENV_IDS:
        raise ValueError(f"env_id = {env_id!r} is unknown: allowed {sorted(ENV_IDS)}")
    kwargs = dict(env_config or {})  # an EnvContext's worker_index etc. are attributes
    num_envs = kwargs.pop("num_envs", None)
    if num_envs is None:
        return gym.make(env_id, **kwargs)
    return gym.make_vec(env_id, num_envs=int(num_envs), vectorization_mode="vector_entry_point",
                        **kwargs)


def register_rllib_envs(env_ids: Iterable[str] | None = None) -> list[str]:
    """Register an RLlib env creator under each id (default: every id in ``steer_env.ENV_IDS``).

    Call it on the driver, before or after ``ray.init()`` (idempotent); then pass an id to
    ``AlgorithmConfig.environment(env_id, env_config={...})``. Returns the ids registered.
    Requires ``ray[rllib]`` (``pip install "steer-env[dist]"``).
    """
    from ray.tune.registry import register_env

    ids = list(ENV_IDS) if env_ids is None else list(env_ids)
    unknown = [i for i in ids if i not in ENV_IDS]
    if unknown:
        raise ValueError(f"env_ids {unknown} are unknown: allowed {sorted(ENV_IDS)}")
    for env_id in ids:
        creator: Callable[[Mapping[str, Any] | None], Any] = functools.partial(
            make_rllib_env, env_id)
        register_env(env_id, creator)
    return ids
