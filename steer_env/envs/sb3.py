"""A stable-baselines3 ``VecEnv`` over one kernel batch (imports stable-baselines3).

Usage::

    from stable_baselines3 import PPO
    from steer_env.envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env("steer_env/ISO3888-2-v0", n_envs=16, seed=0)
    PPO("MlpPolicy", venv).learn(100_000)
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from numpy.typing import NDArray
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from steer_env.envs import ENV_IDS, env_kwargs
from steer_env.envs.config import check_option_value
from steer_env.envs.core import (
    OPTION_KEYS,
    EnvConfig,
    LaneChangeBatch,
    check_options,
)

# batch attributes readable per sub-env through get_attr (shared by all rows)
_BATCH_ATTRS = ("observation_scale", "gate_widen_m", "reward_bound", "success_bound")


class LaneChangeSB3VecEnv(VecEnv):
    """``num_envs`` lane-change episodes as an SB3 ``VecEnv`` (one shared implementation with
    ``LaneChangeEnv`` / ``LaneChangeVectorEnv``: same observations, rewards and infos).

    SB3 conventions: ``step_wait`` returns (obs, rewards float32, dones, infos list); a sub-env
    that ended is reset at once, its last observation in ``infos[i]["terminal_observation"]``,
    ``infos[i]["TimeLimit.truncated"]`` True when it hit the time limit. ``seed(s)`` seeds sub-env
    i with ``s + i`` at the next ``reset()``, exactly like ``LaneChangeEnv.reset(seed=s + i)``;
    ``set_options`` passes reset options (the single env's keys) to the next ``reset()``.

    Attributes reachable through ``get_attr`` / ``set_attr`` (per sub-env): ``render_mode``
    (None), ``episode_params`` (dict), ``config`` (the EnvConfig), ``np_random``, ``spec`` and
    the reset-option keys ``freeplay_rad``, ``friction_nm``, ``friction_static_nm``,
    ``speed_kmh``: setting one fixes it for that sub-env's later episodes (``None`` draws
    again). ``env_method`` supports ``"get_episode_params"`` and ``"set_params"`` (keywords:
    the option keys).

    Args:
        num_envs: number of sub-envs.
        env_id: registered id (sets the track); or give ``track=`` in ``kwargs``.
        **kwargs: the single env's keywords (``EnvConfig``).
    """

    def __init__(self, num_envs: int = 1, env_id: str | None = None, **kwargs: Any) -> None:
        if "render_mode" in kwargs and kwargs.pop("render_mode") is not None:
            raise ValueError("the SB3 adapter does not render; use a single env for rendering")
        if env_id is not None:
            registered = env_kwargs(env_id)
            if kwargs.setdefault("track", ENV_IDS[env_id]) != ENV_IDS[env_id]:
                raise ValueError(f"track = {kwargs['track']!r} contradicts env_id = {env_id!r}")
            kwargs = {**registered, **kwargs}
        self.config = EnvConfig.from_kwargs(kwargs)
        self._core = LaneChangeBatch(self.config, num_envs)
        self.env_id = env_id
        self.render_mode = None
        self._fixed: list[dict[str, Any]] = [{} for _ in range(num_envs)]
        self._actions: NDArray[np.float64] | None = None
        self._needs_reset = True
        super().__init__(num_envs, self.config.observation_space(), self.config.action_space())
        self.metadata = {"render_modes": [], "render_fps": round(self.config.control_hz)}

    # --- SB3 VecEnv API -------------------------------------------------------------------------
    def reset(self) -> VecEnvObs:
        core = self._core
        for i in range(self.num_envs):
            if self._seeds[i] is not None or core.rngs[i] is None:
                core.rngs[i], _ = seeding.np_random(self._seeds[i])
        opts = []
        for i in range(self.num_envs):
            o = {**self._fixed[i], **check_options(self._options[i] or None)}
            opts.append(o)
        core.reset_rows(np.ones(self.num_envs, dtype=np.bool_), opts)
        self._needs_reset = False
        self.reset_infos = self._infos(range(self.num_envs))
        self._reset_seeds()
        self._reset_options()
        return core.obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        if self._actions is None:
            raise RuntimeError("step_async() must be called before step_wait()")
        core = self._core
        core.set_actions(self._actions)
        self._actions = None
        core.step()
        term, trunc = core.terminated, core.truncated
        dones = term | trunc
        infos = self._infos(range(self.num_envs))
        rewards = core.reward.astype(np.float32)
        if dones.any():
            idx = np.flatnonzero(dones)
            for i in idx:
                infos[i]["terminal_observation"] = core.obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
            mask = dones.copy()
            core.reset_rows(mask, [self._fixed[i] if mask[i] else None
                                   for i in range(self.num_envs)])
            for i, info in zip(idx, self._infos(idx), strict=True):
                self.reset_infos[i] = info
        return core.obs.copy(), rewards, dones, infos

    def _infos(self, idx: Iterable[int]) -> list[dict[str, Any]]:
        out = self._core.info_rows(list(idx))
        for info in out:
            info["TimeLimit.truncated"] = False
        return out

    def close(self) -> None:
        """Nothing to release."""

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs

    # --- attributes and methods ------------------------------------------------------------------
    def _row_attr(self, i: int, name: str) -> Any:
        if name == "render_mode":
            return None
        if name == "config":
            return self.config
        if name == "episode_params":
            return self._core.episode[i].as_info()
        if name == "np_random":
            return self._core.rngs[i]
        if name == "spec":
            return gym.spec(self.env_id) if self.env_id is not None else None
        if name in OPTION_KEYS:
            return self._fixed[i].get(name)
        if name == "metadata":
            return self.metadata
        if name in _BATCH_ATTRS:
            return getattr(self._core, name)
        raise AttributeError(f"sub-envs have no attribute {name!r}; available: render_mode, "
                             f"config, episode_params, np_random, spec, metadata, "
                             f"{', '.join(_BATCH_ATTRS)}, {', '.join(OPTION_KEYS)}")

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [self._row_attr(i, attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        if attr_name not in OPTION_KEYS:
            raise AttributeError(f"only {list(OPTION_KEYS)} can be set on the sub-envs, not "
                                 f"{attr_name!r}")
        check_option_value(attr_name, value, owner="set_attr")
        for i in self._get_indices(indices):
            if value is None:
                self._fixed[i].pop(attr_name, None)
            else:
                self._fixed[i][attr_name] = value

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
        **method_kwargs: Any
    ) -> list[Any]:
        out = []
        for i in self._get_indices(indices):
            if method_name == "get_episode_params":
                out.append(self._core.episode[i].as_info())
            elif method_name == "set_curriculum":
                if method_args:
                    raise TypeError("set_curriculum takes keyword arguments only")
                self._core.set_gate_widen(**method_kwargs)
                out.append(None)
            elif method_name == "set_params":
                if method_args:
                    raise TypeError("set_params takes keyword arguments only")
                check_options(method_kwargs)
                for k, v in method_kwargs.items():
                    check_option_value(k, v, owner="set_params")
                for k, v in method_kwargs.items():
                    self.set_attr(k, v, [i])
                out.append(None)
            else:
                raise AttributeError(f"sub-envs have no method {method_name!r}; available: "
                                     "get_episode_params, set_params, set_curriculum")
        return out

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    @property
    def batch(self) -> LaneChangeBatch:
        return self._core


def make_sb3_vec_env(
    env_id: str = "steer_env/ISO3888-2-v0", n_envs: int = 1, seed: int | None = None,
    **kwargs: Any
) -> LaneChangeSB3VecEnv:
    """An SB3 VecEnv of ``n_envs`` sub-envs of a registered id (seeded with ``seed + i`` at the
    first reset when ``seed`` is given)."""
    venv = LaneChangeSB3VecEnv(n_envs, env_id=env_id, **kwargs)
    if seed is not None:
        venv.seed(seed)
    return venv
