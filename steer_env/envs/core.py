"""The core under the three env front ends: ``B`` lane-change episodes over one kernel batch,
with their resets, actions, rewards, infos and observations.

The single env (:mod:`steer_env.envs.lane_change`), the native Gymnasium vector env
(:mod:`steer_env.envs.vector`) and the stable-baselines3 adapter
(:mod:`steer_env.adapters.sb3`) are thin front ends over :class:`LaneChangeCore` (``B = 1`` for
the single env), so they agree bitwise for the same seeds and actions. The configuration lives
in :mod:`steer_env.envs.config`, the compiled step functions in :mod:`steer_env.envs.step`, the
episode parameters of each row in :mod:`steer_env.envs.resets`, the reward's bounds and shaping
in :mod:`steer_env.envs.reward`, the gate curriculum in :mod:`steer_env.envs.curriculum`.

Per control step (``1 / control_hz`` s, ``n_sub`` kernel substeps of ``dt``): below
``lanes.MIN_LANES`` rows (the single env) one compiled call, ``step.env_step_rows`` (the row
kernel); from there three, serial unless the core was given more than one thread
(``num_threads``, ``steer_env.threads``) and has ``PARALLEL_MIN_ROWS`` rows or more:

1. ``step.actions_to_inputs`` turns the actions in [-1, 1] into the kernel's input (the
   steering-wheel angle at the end of the step, or the driver torque), applying the lock;
2. ``lanes.run_lanes_serial`` / ``run_lanes_parallel`` integrates the rows (a row that is done
   is frozen by the kernel; the serial one is ``KernelBatch``'s, so the envs and the open-loop
   API share its compile: one call of all three, compiled as one, took three times as long);
3. ``step.post_step`` (``post_step_parallel`` for a large batch) computes the reward
   (criterion increments, penalty on a violation), the terminated / truncated flags, the Jw
   terms and the observation.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from steer_env import threads
from steer_env.batch import KernelBatch, RunSpec
from steer_env.envs.config import CAPPED_REWARD_MODES, FAILURE_NAMES, EnvConfig, failure_name
from steer_env.envs.curriculum import GateWidening
from steer_env.envs.episode import EpisodeParams
from steer_env.envs.resets import EpisodeRows
from steer_env.envs.reward import Shaping, reward_bound, speed_extremes, success_bound
from steer_env.envs.step import (
    C_AYCAP,
    C_CONTROL_DT,
    C_KCAP2,
    C_LOG,
    C_MODE,
    C_NFEAT,
    C_PEN_BASE,
    C_PEN_BOUND,
    C_PEN_EXTRA,
    C_PRIVILEGED,
    C_PSI_MAX,
    C_RESIDUAL,
    INFO_STATE_KEYS,
    N_OUT,
    NC,
    O_FAIL,
    O_INFO,
    O_REWARD,
    O_TERMINATED,
    O_TRUNCATED,
    actions_to_inputs,
    env_step_rows,
    observe_reset,
    post_step,
    post_step_parallel,
)
from steer_env.params import CriterionParams
from steer_env.physics import kernel, lanes, layout
from steer_env.quantities import PARAM_NAMES
from steer_env.signals import two_pulse_samples

# the failure codes as the info's NumPy scalars
_CODES = tuple(np.int64(c) for c in range(max(FAILURE_NAMES) + 1))


# --- what every front end exposes of its core ---------------------------------------------------
class CoreAccessors:
    """The curriculum hook and the reward bounds of a front end over ``self.core`` (a
    :class:`LaneChangeCore`); shared by the single and the vector env."""

    core: LaneChangeCore

    def set_curriculum(self, *, gate_widen_m: float) -> None:
        """Curriculum hook: widen every gate edge by ``gate_widen_m`` [m] (0 = the standard
        track), in every sub-env from its next reset on (``steer-env train`` narrows it as
        success grows: ``curriculum`` in the hyperparameter YAML)."""
        self.core.set_gate_widen(gate_widen_m)

    @property
    def gate_widen_m(self) -> float:
        """The curriculum's current gate widening [m]."""
        return self.core.gate_widen_m

    @property
    def reward_bound(self) -> float:
        """|reward| <= this on every step (bounded reward mode; inf in the paper mode)."""
        return self.core.reward_bound

    @property
    def success_bound(self) -> float:
        """Every successful episode returns at least ``-success_bound`` and every violating
        one less than that (bounded reward mode)."""
        return self.core.success_bound


# --- the core ------------------------------------------------------------------------------------
class LaneChangeCore:
    """``B`` lane-change episodes over one :class:`~steer_env.batch.KernelBatch`
    (``kb``).

    Arrays (all preallocated, updated in place): ``obs`` (B, obs_dim) float32, ``reward`` (B,)
    float64, ``terminated`` / ``truncated`` (B,) bool, ``terms`` (B, 3) the steering, precision
    and comfort parts of the rewarded criterion so far. ``rows`` holds each row's episode
    parameters and random generator (the front ends seed ``rows.rngs``).

    ``num_threads``: the threaded kernel's threads (None: the process default, serial unless
    ``$STEER_ENV_NUM_THREADS`` says otherwise; ``steer_env.threads``). ``max_episode_steps``:
    truncate an episode after this many steps, as Gymnasium's ``TimeLimit`` does (truncated
    even on a terminating step; the info unchanged); None: only the env's own time limit
    (``cfg.max_episode_steps``, the same at the registered ids' defaults).
    """

    def __init__(self, cfg: EnvConfig, num_envs: int, num_threads: threads.NumThreads = None,
                 max_episode_steps: int | None = None) -> None:
        if not (isinstance(num_envs, (int, np.integer)) and num_envs >= 1):
            raise ValueError(f"num_envs = {num_envs!r} is out of range: allowed integers >= 1")
        if max_episode_steps is not None and not (
                isinstance(max_episode_steps, (int, np.integer)) and max_episode_steps >= 1):
            raise ValueError(f"max_episode_steps = {max_episode_steps!r} is out of range: "
                             "allowed integers >= 1 or None")
        self.cfg = cfg
        self.num_envs = b = int(num_envs)
        self.num_threads = threads.resolve(num_threads)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.elapsed = np.zeros(b, dtype=np.int64)
        self.track = cfg.make_track()
        self.base_spec = RunSpec(
            steering=cfg.steering,
            vehicle=cfg.vehicle,
            track=self.track,
            speed_kmh=cfg.base_speed_kmh,
            criterion=CriterionParams(a_y_limit_mps2=cfg.a_y_limit_mps2),
            excitation="torque" if cfg.action_mode == "torque" else "angle",
            stop_on_violation=cfg.terminate_on_violation,
            psi_max_rad=cfg.psi_max_rad,
        )
        self.kb = KernelBatch([self.base_spec] * b, dt=cfg.dt)
        self.rows = EpisodeRows(cfg, self.kb, self.base_spec)
        self.n_sub = cfg.n_sub
        self.control_dt = cfg.control_dt
        self._residual_psi = self._residual_signal()
        bound = success_bound(cfg, float(self.kb.W[0, 0]), float(self.kb.W[0, 1]),
                              float(np.abs(self._residual_psi).max()))
        # the log mode rewards log(1 + J): its successful episodes return at least -log(1 + bound)
        self.success_bound = math.log1p(bound) if cfg.reward_mode == "log" else bound
        self.reward_bound = reward_bound(cfg, self.success_bound)
        bounded = cfg.reward_mode in CAPPED_REWARD_MODES
        self._C = np.zeros(NC)
        self._C[C_MODE] = cfg.mode_code
        self._C[C_PSI_MAX] = cfg.psi_max_rad
        self._C[C_CONTROL_DT] = cfg.control_dt
        # without termination a violation is a cost, not a penalty
        keep = 1.0 if cfg.terminate_on_violation else 0.0
        self._C[C_PEN_BASE] = cfg.penalty_base * keep
        self._C[C_PEN_EXTRA] = cfg.penalty_progress * keep
        self._C[C_PRIVILEGED] = 1.0 if cfg.privileged else 0.0
        self._C[C_KCAP2] = 1.0 / cfg.d_floor_m**2 if bounded else np.inf
        self._C[C_AYCAP] = cfg.a_y_limit_mps2 if bounded else np.inf
        self._C[C_PEN_BOUND] = self.success_bound * keep if bounded else 0.0
        # penalize_violation=True without termination: the same penalty, once, on the first
        # violating step (added here after the compiled step; rows whose failure is new)
        self._late_penalty = (not cfg.terminate_on_violation) and bool(cfg.penalize_violation)
        self._pen_bound = self.success_bound if bounded else 0.0
        self._fail_before = np.zeros(b)
        self._C[C_RESIDUAL] = 1.0 if cfg.residual_signal is not None else 0.0
        self._C[C_NFEAT] = cfg.n_preview_features
        self._C[C_LOG] = 1.0 if cfg.reward_mode == "log" else 0.0
        self._preview = np.array(cfg.preview_m, dtype=np.float64)
        self._bounds = np.stack(cfg.observation_bounds)
        self.observation_scale = cfg.observation_scale
        self._inv_scale = 1.0 / self.observation_scale
        self.gates = GateWidening(self.kb.SEG[0], cfg.gate_widen_m)
        self._y0 = float(self.kb.P[0, layout.P_Y0])
        self.U = np.zeros((b, 1))
        self._rec = np.zeros((b, 1, layout.NREC))
        self.actions = np.zeros(b)
        self.active = np.ones(b, dtype=np.bool_)
        self.shaping = Shaping(cfg, b, self.observation_scale)
        self.obs = np.zeros((b, cfg.obs_dim), dtype=np.float32)
        self.out = np.zeros((b, N_OUT))
        self.terms = np.zeros((b, 3))
        self._pen = np.zeros(b)
        self._context = cfg.context_slice

    def _residual_signal(self) -> NDArray[np.float64]:
        """The residual mode's open-loop psi [rad] at the end of every control step k (index
        k, up to the time limit at the slowest configured speed); a single 0 otherwise."""
        cfg = self.cfg
        if cfg.residual_signal is None:
            return np.zeros(1)
        t_max = 2.0 * self.track.nominal_time_s(speed_extremes(cfg)[0])
        k = np.arange(int(np.ceil(t_max / cfg.control_dt)) + 2)
        return two_pulse_samples(np.array(cfg.residual_signal), (k + 1) * cfg.control_dt)[0]

    # --- curriculum ------------------------------------------------------------------------------
    @property
    def gate_widen_m(self) -> float:
        """The curriculum's gate widening [m] (``curriculum.GateWidening``)."""
        return self.gates.gate_widen_m

    def set_gate_widen(self, gate_widen_m: float) -> None:
        """Move every gate edge outwards by ``gate_widen_m`` [m] (0 = the standard track), from
        each row's next reset on."""
        self.gates.set(gate_widen_m)

    # --- resets ----------------------------------------------------------------------------------
    def reset_rows(
        self, mask: NDArray[np.bool_], options: Sequence[Mapping[str, Any] | None] | None = None
    ) -> None:
        """Start new episodes in the rows where ``mask`` is True: draw their parameters from
        their generators (with ``options[i]`` applied), reinitialise the kernel rows, zero the
        Jw bookkeeping and write their observations."""
        idx = np.flatnonzero(mask)
        rows = idx.tolist()
        cfg = self.cfg
        self.rows.apply(idx, self.rows.draw(rows, options))
        kb = self.kb
        self.elapsed[idx] = 0
        self._fail_before[idx] = 0.0
        kb.SEG[idx] = self.gates.segments
        if cfg.start_offset_range_m > 0.0:
            u = np.array([self.rows.rngs[i].random() for i in rows])
            kb.P[idx, layout.P_Y0] = self._y0 + cfg.start_offset_range_m * (2.0 * u - 1.0)
        kernel.init_serial(kb.S, kb.P, kb.SEG, kb.NSEG, mask)
        observe_reset(kb.S, kb.P, kb.SEG, kb.NSEG, kb.W, kb.T_nominal, mask, self._preview,
                      self._C, self._bounds, self._inv_scale, self.terms, self._pen, self.obs,
                      self.out)
        if cfg.observe_context:
            lo, hi = self._bounds[:, self._context]
            inv = self._inv_scale[self._context]
            self.obs[idx, self._context] = np.clip(self.rows.values[idx], lo, hi) * inv
        if self.shaping.on:
            self.shaping.reset(mask, self.obs, self.kb.done)

    def set_params(self, rows: Mapping[int, Mapping[str, Any]], owner: str) -> None:
        """Pin episode parameters per row (``EpisodeRows.pin``)."""
        self.rows.pin(rows, owner)

    def get_params(self, i: int) -> dict[str, float]:
        """Row i's current episode parameters ({name: value}; they replay the episode as
        reset options)."""
        return dict(self.rows.info[i])

    def episode_params(self, i: int) -> EpisodeParams:
        """Row i's current episode parameters."""
        return self.rows.episode_params(i)

    # --- stepping --------------------------------------------------------------------------------
    def set_actions(self, actions: Any) -> None:
        """Check and store actions: shape (B,) or (B, 1) (or () / (1,) / (1, 1) when B == 1).
        Non-finite values are caught by ``step``."""
        b = self.num_envs
        if type(actions) is np.ndarray and actions.dtype.kind == "f":  # the fast paths
            if b == 1 and actions.shape == (1,):  # the single env's action
                self.actions[0] = actions.item()
                return
            if actions.size == b and actions.shape in ((b,), (b, 1)):
                self.actions[:] = actions.reshape(b)
                return
        a = np.asarray(actions)
        if a.shape not in ((b,), (b, 1)) and not (b == 1 and a.shape in ((), (1,), (1, 1))):
            expected = "(1,)" if b == 1 else f"({b}, 1) or ({b},)"
            raise ValueError(f"action has shape {a.shape}; expected {expected}")
        if a.dtype.kind not in "biuf":
            raise ValueError(f"action must be real numbers, got dtype {a.dtype}")
        self.actions[:] = a.reshape(b)

    def step(self) -> None:
        """Advance every row by one control step with the stored actions."""
        kb = self.kb
        S = kb.S
        scale = self.rows.scale
        if self.num_envs < lanes.MIN_LANES:  # the single env: one compiled call
            bad = env_step_rows(S, kb.P, kb.SEG, kb.NSEG, self.actions, self._C, scale,
                                self._residual_psi, self.active, self.U, self.n_sub, kb.dt,
                                self._rec, kb.W, kb.T_nominal, self.terms, self._pen,
                                self._preview, self._bounds, self._inv_scale, self.obs,
                                self.out)
        else:
            bad = actions_to_inputs(S, self.actions, self._C, scale, self._residual_psi,
                                    self.active, self.U)
            if bad < 0:
                threaded = threads.threaded(self.num_envs, self.num_threads)
                with threads.using(self.num_threads) if threaded else contextlib.nullcontext():
                    run = lanes.run_lanes_parallel if threaded else lanes.run_lanes_serial
                    post = post_step_parallel if threaded else post_step
                    run(S, kb.P, kb.SEG, kb.NSEG, self.U, self.n_sub, kb.dt, self._rec, False)
                    post(S, kb.P, kb.SEG, kb.NSEG, kb.W, kb.T_nominal, self.active, self.terms,
                         self._pen, self._preview, self._C, self._bounds, self._inv_scale,
                         self.obs, self.out)
        if bad >= 0:
            where = "" if self.num_envs == 1 else f" for sub-env {bad}"
            raise ValueError(f"action{where} is {self.actions[bad]!r}: actions must be finite "
                             "numbers in [-1, 1]")
        if self._late_penalty:
            self._penalize_new_violations()
        if self.max_episode_steps is not None:  # Gymnasium's TimeLimit, in the batch
            self.elapsed += self.active
            self.out[self.elapsed >= self.max_episode_steps, O_TRUNCATED] = 1.0
        if self.shaping.on:
            self.shaping.add(self.out[:, O_REWARD], self.active, self.obs, self.kb.done)

    def _penalize_new_violations(self) -> None:
        """``penalize_violation=True``: the termination penalty (``success_bound`` in the capped
        modes + ``penalty_base + penalty_progress * (1 - progress)``) on the step where a row's
        first violation happened (``S_FAIL`` set during it: boundary, a_y, heading)."""
        S = self.kb.S
        fail = S[:, layout.S_FAIL]
        new = self.active & (self._fail_before == layout.FAIL_NONE) & \
            (fail != layout.FAIL_NONE) & (fail != layout.FAIL_TIME_LIMIT)
        if new.any():
            cfg = self.cfg
            progress = S[new, layout.S_PROGRESS]
            self.out[new, O_REWARD] -= (self._pen_bound + cfg.penalty_base
                                        + cfg.penalty_progress * (1.0 - progress))
        self._fail_before[:] = fail

    @property
    def reward(self) -> NDArray[np.float64]:
        """(B,) rewards of the last step (a view)."""
        return self.out[:, O_REWARD]

    @property
    def terminated(self) -> NDArray[np.bool_]:
        """(B,) terminated flags of the last step (a new array)."""
        return self.out[:, O_TERMINATED] != 0.0

    @property
    def truncated(self) -> NDArray[np.bool_]:
        """(B,) truncated flags of the last step (a new array)."""
        return self.out[:, O_TRUNCATED] != 0.0

    # --- info ------------------------------------------------------------------------------------
    def info_arrays(self) -> dict[str, NDArray[Any]]:
        """Per-row info as numeric arrays (B,): the INFO_FLOAT_KEYS (float64), ``failure_code``
        (int64: ``FAILURE_NAMES`` names them) and ``is_success`` (bool); no object arrays, so
        TensorDict-based readers (TorchRL) can stack them. The keys of ``info_row``."""
        out = self.out
        arrays: dict[str, NDArray[Any]] = {
            k: out[:, O_INFO + j].copy() for j, k in enumerate(INFO_STATE_KEYS)
        }
        for j, k in enumerate(PARAM_NAMES):
            arrays[k] = self.rows.values[:, j].copy()
        codes = out[:, O_FAIL].astype(np.int64)
        arrays["failure_code"] = codes
        arrays["is_success"] = (out[:, O_TERMINATED] != 0.0) & (codes == layout.FAIL_NONE)
        return arrays

    def info_row(self, i: int) -> dict[str, Any]:
        """Row i's info (the single env's and the SB3 adapter's): the keys of ``info_arrays``,
        as NumPy scalars (np.float64, np.int64 ``failure_code``, np.bool_ ``is_success``), so
        that readers which take a value's dtype (TorchRL's ``default_info_dict_reader``) and
        Gymnasium's vector envs, which batch them, see the native vector env's types."""
        row = self.out[i]
        v = row.tolist()  # Python floats for the logic (numpy scalar arithmetic is slower)
        info = dict(zip(INFO_STATE_KEYS, row[O_INFO:O_FAIL], strict=False))  # np.float64s
        info.update(zip(PARAM_NAMES, self.rows.values[i], strict=False))
        code = int(v[O_FAIL])
        info["failure_code"] = _CODES[code]  # NumPy scalars made once (this runs every step)
        info["is_success"] = np.True_ if v[O_TERMINATED] != 0.0 and code == layout.FAIL_NONE \
            else np.False_
        return info

    def info_rows(self, idx: Sequence[int] | NDArray[np.int64]) -> list[dict[str, Any]]:
        """``info_row(i)`` for every i in ``idx``."""
        return [self.info_row(i) for i in np.asarray(idx, dtype=np.int64).tolist()]

    def render_frame_args(self, i: int) -> dict[str, Any]:
        """Row i's state as the keyword arguments of ``steer_env.render.frames.RenderFrame``."""
        ep = self.episode_params(i)
        return {
            **self.kb.frame_state(i),
            "speed_kmh": ep.speed_kmh,
            "freeplay_rad": ep.freeplay_rad,
            "friction_nm": ep.friction_nm,
            "jw_so_far": float(self.terms[i, 0] + self.terms[i, 1] + self.terms[i, 2]),
            "failure": layout.FAILURE_NAMES[int(self.kb.failure_code[i])],
        }


__all__ = ["FAILURE_NAMES", "CoreAccessors", "LaneChangeCore", "failure_name"]
