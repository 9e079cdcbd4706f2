"""A stable-baselines3 ``VecEnv`` over one kernel batch (imports stable-baselines3).

Usage::

    from stable_baselines3 import PPO
    from steer_env.adapters.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env("steer_env/ISO3888-2-v2", n_envs=16, seed=0)
    PPO("MlpPolicy", venv).learn(100_000)

Serial by default (``num_threads=None``: one thread unless ``$STEER_ENV_NUM_THREADS`` says
otherwise, ``steer_env.threads``), so that several training processes can share the cores.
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

from steer_env.envs.config import EnvConfig
from steer_env.envs.core import LaneChangeCore
from steer_env.envs.episode import check_options
from steer_env.envs.ids import canonical_id, strip_module
from steer_env.envs.registry import ENV_IDS, env_kwargs
from steer_env.quantities import PARAM_NAMES

# attributes that change as the batch runs (the curriculum): read from it, not the template
_LIVE_ATTRS = ("gate_widen_m", "reward_bound", "success_bound", "observation_scale")


class LaneChangeSB3VecEnv(VecEnv):
    """``num_envs`` lane-change episodes as an SB3 ``VecEnv`` (one shared implementation with
    ``LaneChangeEnv`` / ``LaneChangeVectorEnv``: same observations, rewards and infos).

    SB3 conventions: ``step_wait`` returns (obs, rewards float32, dones, infos list); a sub-env
    that ended is reset at once, its last observation in ``infos[i]["terminal_observation"]``,
    ``infos[i]["TimeLimit.truncated"]`` True when it hit the time limit. ``seed(s)`` seeds sub-env
    i with ``s + i`` at the next ``reset()``, exactly like ``LaneChangeEnv.reset(seed=s + i)``;
    ``set_options`` passes reset options (the single env's keys) to the next ``reset()``.

    ``get_attr`` reaches every public attribute of the single env ``LaneChangeEnv`` (per
    sub-env: ``np_random``, and the episode parameters ``freeplay_rad``, ``friction_nm``,
    ``friction_static_nm``, ``speed_kmh`` as pinned, None when drawn; the rest shared:
    ``config``, ``observation_names``, ``observation_scale``, ``reward_bound``, ...).
    ``set_attr`` sets an episode parameter (pinned for that sub-env's later episodes; None
    draws again), checked at the call. ``env_method`` runs ``get_params``, ``set_params``
    (keywords: the parameter names) and ``set_curriculum``.

    ``render_mode="rgb_array"``: ``render()`` tiles every sub-env's frame (``get_images``), so
    SB3's ``VecVideoRecorder`` records it.

    Infos: the single env's (NumPy scalars, ``failure_code`` with
    ``steer_env.envs.core.FAILURE_NAMES``), plus SB3's keys.

    Args:
        num_envs: number of sub-envs.
        env_id: registered id (sets the track); or give ``track=`` in ``kwargs``.
        render_mode: None or ``"rgb_array"``.
        num_threads: the threaded kernel's threads (None: the process default, serial
            unless ``$STEER_ENV_NUM_THREADS`` says otherwise; ``steer_env.threads``).
        max_episode_steps: truncate episodes after this many steps, as a ``TimeLimit`` does
            (SB3's ``make_vec_env`` over ``gymnasium.make`` applies the spec's); None (default):
            the env's own time limit only, the same step at the registered ids' defaults.
        **kwargs: the single env's keywords (``EnvConfig``).
    """

    def __init__(self, num_envs: int = 1, env_id: str | None = None,
                 render_mode: str | None = None, num_threads: int | str | None = None,
                 max_episode_steps: int | None = None, **kwargs: Any) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode = {render_mode!r} is not allowed: use None or "
                             "'rgb_array'")
        if env_id is not None:
            canonical_id(env_id)  # a legacy alias warns (its keywords are the same)
            env_id = strip_module(env_id)
            registered = env_kwargs(env_id)
            if kwargs.setdefault("track", ENV_IDS[env_id]) != ENV_IDS[env_id]:
                raise ValueError(f"track = {kwargs['track']!r} contradicts env_id = {env_id!r}")
            kwargs = {**registered, **kwargs}
        self.config = EnvConfig.from_kwargs(kwargs)
        self.core = LaneChangeCore(self.config, num_envs, num_threads=num_threads,
                                   max_episode_steps=max_episode_steps)
        self.num_threads = self.core.num_threads
        self.env_id = env_id
        self._kwargs = kwargs
        self._template: Any = None  # a LaneChangeEnv for the shared attributes, made on demand
        self._renderers: list[Any] = [None] * num_envs
        self._actions: NDArray[np.float64] | None = None
        self._needs_reset = True
        self.render_mode = render_mode  # VecEnv.__init__ reads it back through get_attr
        super().__init__(num_envs, self.config.observation_space, self.config.action_space)
        self.metadata = {**self.metadata, "render_fps": round(self.config.control_hz)}

    # --- SB3 VecEnv API -------------------------------------------------------------------------
    def reset(self) -> VecEnvObs:
        core = self.core
        for i in range(self.num_envs):
            if self._seeds[i] is not None or core.rows.rngs[i] is None:
                core.rows.rngs[i], _ = seeding.np_random(self._seeds[i])
        opts = [check_options(self._options[i] or None) for i in range(self.num_envs)]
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
        core = self.core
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
            core.reset_rows(mask)
            for i, info in zip(idx, self._infos(idx), strict=True):
                self.reset_infos[i] = info
        return core.obs.copy(), rewards, dones, infos

    def _infos(self, idx: Iterable[int]) -> list[dict[str, Any]]:
        out = self.core.info_rows(list(idx))
        for info in out:
            info["TimeLimit.truncated"] = False
        return out

    def close(self) -> None:
        """Close the renderers, if any."""
        for r in self._renderers:
            if r is not None:
                r.close()
        self._renderers = [None] * self.num_envs

    def get_images(self) -> Sequence[np.ndarray | None]:
        """Every sub-env's current frame ((H, W, 3) uint8; None without ``render_mode``)."""
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        from steer_env.render.frames import frame_from_core
        from steer_env.render.topdown import LaneChangeRenderer

        frames = []
        for i in range(self.num_envs):
            if self._renderers[i] is None:
                self._renderers[i] = LaneChangeRenderer(self.core.track, self.config.vehicle,
                                                        "rgb_array",
                                                        fps=self.metadata["render_fps"])
            frames.append(self._renderers[i].render(frame_from_core(self.core, i)))
        return frames

    # --- attributes and methods ------------------------------------------------------------------
    def _row_attr(self, i: int, name: str) -> Any:
        if name == "np_random":
            return self.core.rows.rngs[i]
        if name == "render_mode":
            return self.render_mode
        if name in PARAM_NAMES:
            return self.core.rows.pinned[i].get(name)
        if name in _LIVE_ATTRS:
            return getattr(self.core, name)
        if name.startswith("_"):
            raise AttributeError(f"sub-envs have no public attribute {name!r}")
        if self._template is None:
            from steer_env.envs.lane_change import LaneChangeEnv

            self._template = LaneChangeEnv(**self._kwargs)
        if name == "spec":
            return gym.spec(self.env_id) if self.env_id is not None else None
        try:
            return getattr(self._template, name)
        except AttributeError:
            raise AttributeError(f"sub-envs (LaneChangeEnv) have no attribute {name!r}") from None

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [self._row_attr(i, attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        if attr_name not in PARAM_NAMES:
            raise AttributeError(f"only {list(PARAM_NAMES)} can be set on the sub-envs, not "
                                 f"{attr_name!r}")
        self.core.set_params({i: {attr_name: value} for i in self._get_indices(indices)},
                              owner="set_attr")

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
        **method_kwargs: Any
    ) -> list[Any]:
        idx = list(self._get_indices(indices))
        if method_args:
            raise TypeError(f"{method_name} takes keyword arguments only")
        if method_name == "get_params":
            if self._needs_reset:
                raise RuntimeError("call reset() before get_params()")
            return [self.core.get_params(i) for i in idx]
        if method_name == "set_params":
            self.core.set_params({i: method_kwargs for i in idx}, owner="set_params")
            return [None] * len(idx)
        if method_name == "set_curriculum":
            self.core.set_gate_widen(**method_kwargs)
            return [None] * len(idx)
        raise AttributeError(f"sub-envs have no method {method_name!r}; available: "
                             "get_params, set_params, set_curriculum")

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


def make_sb3_vec_env(
    env_id: str = "steer_env/ISO3888-2-v2", n_envs: int = 1, seed: int | None = None,
    **kwargs: Any
) -> LaneChangeSB3VecEnv:
    """An SB3 VecEnv of ``n_envs`` sub-envs of a registered id (default: the benchmark's
    ISO 3888-2 task, v2), seeded with ``seed + i`` at the first reset when ``seed`` is given;
    ``kwargs``: ``LaneChangeSB3VecEnv``'s (``num_threads``, ``render_mode``, ...) and the env
    keywords."""
    venv = LaneChangeSB3VecEnv(n_envs, env_id=env_id, **kwargs)
    if seed is not None:
        venv.seed(seed)
    return venv
