"""The native Gymnasium vector env: ``num_envs`` lane changes in one kernel batch."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import logger
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from steer_env.envs.config import EnvConfig
from steer_env.envs.core import FAILURE_NAMES, CoreAccessors, LaneChangeCore
from steer_env.envs.episode import check_options
from steer_env.envs.ids import warn_legacy_kwargs
from steer_env.quantities import PARAM_NAMES


class LaneChangeVectorEnv(CoreAccessors, VectorEnv):
    """``num_envs`` independent :class:`~steer_env.envs.lane_change.LaneChangeEnv` episodes,
    stepped together by the numba kernel (one compiled call per step; serial unless
    ``num_threads`` asks for the threaded kernel).

    Same keywords, observation, action, reward and info as the single env (one shared
    implementation, ``steer_env.envs.core``); every sub-env draws its own freeplay, friction
    (and speed) per episode from its own generator. ``reset(seed=s)`` seeds sub-env i with
    ``s + i`` exactly as ``LaneChangeEnv.reset(seed=s + i)`` does, so sub-env i reproduces the
    single env bitwise (and ``gymnasium.make_vec(..., vectorization_mode="sync")``).

    Autoreset: ``autoreset_mode="next_step"`` (default, ``AutoresetMode.NEXT_STEP``, as
    Gymnasium's own vector envs): the step after a sub-env ended resets it (its action is
    ignored, reward 0, terminated = truncated = False, info of the new episode).
    ``"same_step"`` (``AutoresetMode.SAME_STEP``): the ending step already returns the new
    episode's first observation; the last one is in ``info["final_obs"]`` and its info in
    ``info["final_info"]`` (masked by ``"_final_obs"`` / ``"_final_info"``).
    ``metadata["autoreset_mode"]`` declares the mode.

    Info: a dict of numeric arrays (num_envs,) with the single env's keys (float64, int64
    ``failure_code``, bool ``is_success``), and Gymnasium's ``"_key"`` masks (all True): the
    keys ``gymnasium.make_vec(..., vectorization_mode="sync")`` gives. ``failure_code`` names
    the cause (``FAILURE_NAMES``, ``steer_env.envs.core.failure_name``): 0 none, 1 boundary, 2
    lateral_acceleration, 3 heading, 4 time_limit, 5 diverged; numeric only, so TorchRL's
    TensorDict readers can stack the info.

    Gymnasium's ``make_vec`` with this env (the ids' default ``vectorization_mode``,
    ``"vector_entry_point"``): ``render_mode="rgb_array"`` works (``render()`` returns one frame
    per sub-env, as ``SyncVectorEnv`` does, so ``gymnasium.wrappers.vector.RecordVideo`` tiles
    them); the spec's ``max_episode_steps`` arrives as a keyword and truncates episodes as the
    ``TimeLimit`` of each sub-env of a ``SyncVectorEnv`` would. ``vector_kwargs=`` and
    ``wrappers=`` (per-sub-env wrappers) Gymnasium itself refuses for a vector entry point:
    use ``vectorization_mode="sync"`` (or ``"async"``) for them, one Python env per sub-env
    with the same episodes (bitwise).

    ``reset(options=...)``: the single env's keys (``freeplay_rad``, ``friction_nm``,
    ``friction_static_nm``, ``speed_kmh``), each a scalar for every sub-env or a sequence of
    ``num_envs`` values (None entries: draw as usual), applied to the episodes this reset
    starts (not to later autoresets); plus ``reset_mask`` (bool (num_envs,)) to reset only some
    sub-envs.

    Args:
        num_envs: number of sub-envs.
        autoreset_mode: ``"next_step"`` or ``"same_step"`` (or ``AutoresetMode.NEXT_STEP`` /
            ``SAME_STEP``, or their values ``"NextStep"`` / ``"SameStep"``).
        render_mode: None or ``"rgb_array"`` (``render()``: a tuple of one (H, W, 3) uint8
            frame per sub-env; for a window, ``gymnasium.wrappers.vector.HumanRendering``).
        num_threads: the threaded kernel's threads (None: the process default, serial
            unless ``$STEER_ENV_NUM_THREADS`` says otherwise; ``steer_env.threads``).
        max_episode_steps: truncate each sub-env's episode after this many steps (what
            ``make_vec`` passes from the spec); None: the env's own time limit only.
        **kwargs: the single env's keywords (``EnvConfig``).
    """

    FAILURE_NAMES = FAILURE_NAMES
    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP,  # noqa: RUF012
                                "render_modes": ["rgb_array"]}

    def __init__(
        self,
        num_envs: int = 1,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        num_threads: int | str | None = None,
        max_episode_steps: int | None = None,
        **kwargs: Any,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode = {render_mode!r} is not allowed: use None or "
                             "'rgb_array' (for a window: gymnasium.wrappers.vector."
                             "HumanRendering over 'rgb_array')")
        modes = {"nextstep": AutoresetMode.NEXT_STEP, "samestep": AutoresetMode.SAME_STEP}
        key = (autoreset_mode.value if isinstance(autoreset_mode, AutoresetMode)
               else str(autoreset_mode)).lower().replace("_", "")
        if key not in modes:
            raise ValueError(f"autoreset_mode = {autoreset_mode!r} is not supported: use "
                             "'next_step' or 'same_step' (or the AutoresetMode)")
        mode = modes[key]
        self.config = EnvConfig.from_kwargs(kwargs)
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode,
                         "render_fps": round(self.config.control_hz)}
        self.render_mode = render_mode
        self.core = LaneChangeCore(self.config, num_envs, num_threads=num_threads,
                                   max_episode_steps=max_episode_steps)
        self.num_envs = self.core.num_envs
        self.num_threads = self.core.num_threads
        self.max_episode_steps = self.config.max_episode_steps
        if max_episode_steps is not None and max_episode_steps < self.max_episode_steps:
            logger.warn(f"max_episode_steps = {max_episode_steps} is shorter than this "
                        f"configuration's episodes (up to {self.max_episode_steps} steps, twice "
                        "the nominal manoeuvre time at its slowest speed): they are truncated "
                        "early (pass max_episode_steps=None, or make_vec(..., "
                        f"max_episode_steps={self.max_episode_steps}))")
        self._renderers: list[Any] = [None] * self.num_envs
        self.track = self.core.track
        self.single_observation_space = self.config.observation_space
        self.single_action_space = self.config.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_names = self.config.observation_names
        self.observation_scale = self.core.observation_scale
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)
        self._needs_reset = True

    # --- seeding ---------------------------------------------------------------------------------
    def _seed_rows(self, seed: int | Sequence[int | None] | None, mask: NDArray[np.bool_]) -> None:
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed has {len(seeds)} entries; expected num_envs = {n}")
        core = self.core
        for i in np.flatnonzero(mask):
            if seeds[i] is not None or core.rows.rngs[i] is None:
                core.rows.rngs[i], _ = seeding.np_random(seeds[i])
        if isinstance(seed, (int, np.integer)):
            self._np_random, self._np_random_seed = seeding.np_random(int(seed))

    def _row_options(self, options: Mapping[str, Any]) -> list[dict[str, Any]]:
        """Per-sub-env parameters from ``options``: a value for all, or num_envs values (one
        each); None stays None (reset: drawn as usual; ``set_params``: unpinned)."""
        n = self.num_envs
        rows: list[dict[str, Any]] = [{} for _ in range(n)]
        for key, v in options.items():
            if key == "reset_mask":
                continue
            if np.ndim(v) == 0:
                vals = [v] * n
            else:
                vals = list(v)
                if len(vals) != n:
                    raise ValueError(f"parameter {key!r} has {len(vals)} values; expected 1 or "
                                     f"num_envs = {n}")
            for i in range(n):
                rows[i][key] = vals[i]
        return rows

    # --- Gymnasium vector API --------------------------------------------------------------------
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset all sub-envs (or those in ``options["reset_mask"]``)."""
        opts = check_options(options, extra=("reset_mask",))
        mask = np.ones(self.num_envs, dtype=np.bool_)
        if opts.get("reset_mask") is not None:
            m = np.asarray(opts["reset_mask"])
            if m.shape != (self.num_envs,) or m.dtype != np.bool_:
                raise ValueError(f"reset_mask must be a bool array of shape ({self.num_envs},), "
                                 f"got {m.dtype} {m.shape}")
            mask = m.copy()
        self._seed_rows(seed, mask)
        self.core.reset_rows(mask, self._row_options(opts))
        self._autoreset[mask] = False
        self._needs_reset = False
        return self.core.obs.copy(), self._infos()

    def step(
        self, actions: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_],
               dict[str, Any]]:
        """Step every sub-env; returns batched (obs, rewards, terminations, truncations, infos)."""
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        core = self.core
        core.set_actions(actions)
        core.step()
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            if self._autoreset.any():
                core.reset_rows(self._autoreset)
            infos = self._infos()
            np.logical_or(core.terminated, core.truncated, out=self._autoreset)
        else:
            done = core.terminated | core.truncated
            infos = {}
            if done.any():
                final_obs = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(done):
                    final_obs[i] = core.obs[i].copy()
                final_info = self._infos(mask=done)
                term = core.terminated.copy()
                trunc = core.truncated.copy()
                rew = core.reward.copy()
                core.reset_rows(done)
                infos = self._infos()
                infos.update(final_obs=final_obs, _final_obs=done.copy(), final_info=final_info,
                             _final_info=done.copy())
                return core.obs.copy(), rew, term, trunc, infos
            infos = self._infos()
        return (core.obs.copy(), core.reward.copy(), core.terminated.copy(),
                core.truncated.copy(), infos)

    def _infos(self, mask: NDArray[np.bool_] | None = None) -> dict[str, Any]:
        arrays = self.core.info_arrays()
        m = np.ones(self.num_envs, dtype=np.bool_) if mask is None else mask
        out: dict[str, Any] = {}
        for k, v in arrays.items():
            if mask is not None:
                v = v.copy()
                v[~mask] = 0
            out[k] = v
            out["_" + k] = m.copy()
        return out

    def render(self) -> tuple[NDArray[np.uint8], ...] | None:
        """One top-down frame per sub-env ((H, W, 3) uint8 each, as ``SyncVectorEnv`` renders;
        ``gymnasium.wrappers.vector.RecordVideo`` tiles them); None without a render mode."""
        if self.render_mode is None:
            logger.warn("render() called without a render_mode; pass render_mode='rgb_array' "
                        "to the constructor (gymnasium.make_vec(..., render_mode='rgb_array'))")
            return None
        from steer_env.render.frames import frame_from_core
        from steer_env.render.topdown import LaneChangeRenderer

        frames = []
        for i in range(self.num_envs):
            if self._renderers[i] is None:
                self._renderers[i] = LaneChangeRenderer(self.track, self.config.vehicle,
                                                        "rgb_array",
                                                        fps=self.metadata["render_fps"])
            frames.append(self._renderers[i].render(frame_from_core(self.core, i)))
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        """Close the renderers, if any (no subprocesses)."""
        for r in getattr(self, "_renderers", ()):  # () when __init__ refused its arguments
            if r is not None:
                r.close()
        self._renderers = [None] * getattr(self, "num_envs", 0)

    # --- extras ----------------------------------------------------------------------------------
    def get_params(self) -> dict[str, NDArray[np.float64]]:
        """Every sub-env's current episode parameters: {name: (num_envs,) array}, the same
        entries as the info's (``EPISODE_PARAMS`` names)."""
        if self._needs_reset:
            raise RuntimeError("call reset() before get_params()")
        return {k: v for k, v in self.core.info_arrays().items() if k in PARAM_NAMES}

    def set_params(self, **params: Any) -> None:
        """Pin episode parameters for every later episode of every sub-env, from its next
        reset on: a value (all sub-envs) or num_envs values (one each); None unpins. All are
        checked before any is applied."""
        self.core.set_params(dict(enumerate(self._row_options(params))),
                              owner="LaneChangeVectorEnv.set_params")


def legacy_paper_vector_env(**kwargs: Any) -> LaneChangeVectorEnv:
    """The vector entry point of the legacy ``steer_env/<Track>-v0`` aliases of the paper-exact
    ids: a ``FutureWarning`` naming the new id, then the same ``LaneChangeVectorEnv``."""
    warn_legacy_kwargs(kwargs, stacklevel=4)
    return LaneChangeVectorEnv(**kwargs)
