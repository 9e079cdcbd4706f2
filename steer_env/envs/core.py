"""The batch under the three env front ends: ``B`` lane-change episodes over one kernel batch,
with their parameters, resets, actions, rewards, infos and observations.

The single env (:mod:`steer_env.envs.lane_change`), the native Gymnasium vector env
(:mod:`steer_env.envs.vector`) and the stable-baselines3 adapter (:mod:`steer_env.envs.sb3`) are
thin front ends over :class:`LaneChangeBatch` (``B = 1`` for the single env), so they agree
bitwise for the same seeds and actions. The configuration lives in
:mod:`steer_env.envs.config`, the compiled step functions in :mod:`steer_env.envs.step`.

Per control step (``1 / control_hz`` s, ``n_sub`` kernel substeps of ``dt``; one compiled call,
``step.env_step_serial`` (``env_step_rows`` below ``kernel_lanes.MIN_LANES`` rows), unless
``batch.threaded`` (``PARALLEL_MIN_ROWS`` rows or more and more than one numba thread): then
three, with the threaded kernel):

1. ``step.actions_to_inputs`` turns the actions in [-1, 1] into the kernel's input (the
   steering-wheel angle at the end of the step, or the driver torque), applying the lock;
2. ``kernel_lanes.run_lanes_serial`` / ``run_lanes_parallel`` integrates the rows (a row
   that is done is frozen by the kernel);
3. ``step.post_step`` (``post_step_parallel`` for a large batch) computes the reward
   (criterion increments, penalty on a violation), the terminated / truncated flags, the Jw
   terms and the observation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from steer_env import kernel as K
from steer_env import kernel_lanes as KL
from steer_env import kernel_layout as KY
from steer_env.batch import KernelBatch, RunSpec, pack_params, threaded
from steer_env.envs.config import (
    TORQUE_PSI_DOT_BOUND_RAD_S,
    EnvConfig,
)
from steer_env.envs.episode import (
    FAST_COLUMNS,
    PARAM_NAMES,
    EpisodeParams,
    check_params,
    draw_episodes,
    draw_values,
)
from steer_env.envs.observation import N_SENSOR
from steer_env.envs.step import (
    C_AYCAP,
    C_CONTROL_DT,
    C_KCAP2,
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
    env_step_serial,
    observe_reset,
    post_step_parallel,
)
from steer_env.params import CriterionParams, check_range, table1_w3
from steer_env.signals import two_pulse_samples

_FAILURE_NAMES = KY.FAILURE_NAMES
_SPEED = PARAM_NAMES.index("speed_kmh")
# up to this many rows (the single env, the few sub-envs an SB3 step resets) a loop over the
# rows is faster than numpy's per-call cost of the vectorised paths
FEW_ROWS = 4

# --- what every front end exposes of its batch --------------------------------------------------
class BatchAccessors:
    """The curriculum hook and the reward bounds of a front end over ``self._core`` (a
    :class:`LaneChangeBatch`); shared by the single and the vector env."""

    _core: LaneChangeBatch

    def set_curriculum(self, *, gate_widen_m: float) -> None:
        """Curriculum hook: widen every gate edge by ``gate_widen_m`` [m] (0 = the standard
        track), in every sub-env from its next reset on (``steer-env train`` narrows it as
        success grows: ``curriculum`` in the hyperparameter YAML)."""
        self._core.set_gate_widen(gate_widen_m)

    @property
    def gate_widen_m(self) -> float:
        """The curriculum's current gate widening [m]."""
        return self._core.gate_widen_m

    @property
    def reward_bound(self) -> float:
        """|reward| <= this on every step (bounded reward mode; inf in the paper mode)."""
        return self._core.reward_bound

    @property
    def success_bound(self) -> float:
        """Every successful episode returns at least ``-success_bound`` and every violating
        one less than that (bounded reward mode)."""
        return self._core.success_bound


# --- the batch -----------------------------------------------------------------------------------
class LaneChangeBatch:
    """``B`` lane-change episodes over one :class:`~steer_env.batch.KernelBatch`.

    Arrays (all preallocated, updated in place): ``obs`` (B, obs_dim) float32, ``reward`` (B,)
    float64, ``terminated`` / ``truncated`` (B,) bool, ``terms`` (B, 3) the steering, precision
    and comfort parts of Jw so far. ``episode[i]`` holds row i's :class:`EpisodeParams`;
    ``rngs[i]`` its random generator (the front ends seed them).
    """

    def __init__(self, cfg: EnvConfig, num_envs: int) -> None:
        if not (isinstance(num_envs, (int, np.integer)) and num_envs >= 1):
            raise ValueError(f"num_envs = {num_envs!r} is out of range: allowed integers >= 1")
        self.cfg = cfg
        self.num_envs = b = int(num_envs)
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
        self._template_p = self.kb.P[0].copy()
        self._template_w = self.kb.W[0].copy()
        self._template_tn = float(self.kb.T_nominal[0])
        self.n_sub = cfg.n_sub
        self.control_dt = cfg.control_dt
        self._scale_cache: dict[float, float] = {}
        self._base_scale = self._scale_for(cfg.base_speed_kmh)
        self.scale = np.full(b, self._base_scale)
        self._base = self._residual_base()
        self.success_bound = self._success_bound()
        bounded = cfg.reward_mode == "bounded"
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
        self._C[C_RESIDUAL] = 1.0 if cfg.residual_signal is not None else 0.0
        self._C[C_NFEAT] = cfg.n_preview_features
        self._preview = np.array(cfg.preview_m, dtype=np.float64)
        self._bounds = np.stack(cfg.observation_bounds())
        self.observation_scale = cfg.observation_scale()
        self._inv_scale = 1.0 / self.observation_scale
        # curriculum: the gates widened by ``gate_widen_m`` (applied to a row at its reset)
        self._seg_template = self.kb.SEG[0].copy()
        self.gate_widen_m = 0.0
        self.set_gate_widen(cfg.gate_widen_m)
        self._y0 = float(self.kb.P[0, KY.P_Y0])
        self.U = np.zeros((b, 1))
        self._rec = np.zeros((b, 1, KY.NREC))
        # below the lanes kernel's smallest block the row kernel alone (a lighter first compile)
        self._step_serial = env_step_rows if b < KL.MIN_LANES else env_step_serial
        self.actions = np.zeros(b)
        self.active = np.ones(b, dtype=np.bool_)
        # potential-based shaping (off when the weight is 0): the observation columns of the
        # right / left edges at the shaping distance, and each row's current potential
        j = N_SENSOR + cfg.n_preview_features * cfg.preview_m.index(cfg.shaping_preview_m)
        # aim at the next gate's centre where the observation has it, else the bounds' centre
        self._shaping_cols = (j + 2, j + 3) if cfg.n_preview_features == 4 else (j, j + 1)
        self._potential = np.zeros(b)
        self.obs = np.zeros((b, cfg.obs_dim), dtype=np.float32)
        self.out = np.zeros((b, N_OUT))
        self.terms = np.zeros((b, 3))
        self._pen = np.zeros(b)
        self.rngs: list[np.random.Generator | None] = [None] * b
        base = EpisodeParams(cfg.steering.freeplay_rad, cfg.steering.friction_kinetic_nm,
                             float(cfg.steering.friction_static_nm), cfg.base_speed_kmh)
        # each row's episode parameters as arrays (B, len(EPISODE_PARAMS)), and as its info
        # entries
        self._episode_arr = np.tile(base.as_tuple(), (b, 1))
        self._episode_info = [base.as_dict()] * b
        # set_params: values pinned per row for every later episode (reset options win)
        self.pinned: list[dict[str, float]] = [{} for _ in range(b)]
        self._context = cfg.context_slice

    # --- action scale, reward bound, curriculum ---------------------------------------------------
    def _scale_for(self, speed_kmh: float) -> float:
        v = self._scale_cache.get(speed_kmh)
        if v is None:
            v = self._scale_cache[speed_kmh] = self.cfg.action_scale(speed_kmh)
        return v

    def _speed_extremes(self) -> tuple[float, float]:
        cfg = self.cfg
        if cfg.speed_range_kmh is not None:
            return cfg.speed_range_kmh
        return cfg.base_speed_kmh, cfg.base_speed_kmh

    def _residual_base(self) -> NDArray[np.float64]:
        """The residual mode's open-loop psi [rad] at the end of every control step k (index
        k, up to the time limit at the slowest configured speed); a single 0 otherwise."""
        cfg = self.cfg
        if cfg.residual_signal is None:
            return np.zeros(1)
        t_max = 2.0 * self.track.nominal_time_s(self._speed_extremes()[0])
        k = np.arange(int(np.ceil(t_max / cfg.control_dt)) + 2)
        return two_pulse_samples(np.array(cfg.residual_signal), (k + 1) * cfg.control_dt)[0]

    def _success_bound(self) -> float:
        """An upper bound of the rewarded criterion (capped kappa and a_ymax) over any episode
        at the configured speeds, hence of -return of every successful one:
        ``steering + w2 / d_floor^2 + max(w3) a_lim^2``. Steering: the episode lasts at most
        the time limit 2T, so ``w1/T * integral(psi_dot^2) <= 2 w1 max(psi_dot)^2`` with
        max psi_dot = 2 u_max / h in angle mode (a ramp between two commands within +-u_max;
        h the control step), the rate scale in rate mode, and
        ``TORQUE_PSI_DOT_BOUND_RAD_S`` assumed in torque mode (no kinematic bound there)."""
        cfg = self.cfg
        lo, hi = self._speed_extremes()
        w1, w2 = float(self.kb.W[0, 0]), float(self.kb.W[0, 1])
        # the action scale falls with speed (psi_ay = p a (L / V^2 + K_us)): largest at lo
        scale = cfg.action_scale(lo)
        if cfg.action_mode == "angle":
            u_max = min(cfg.psi_max_rad, float(np.abs(self._base).max()) + scale)
            psi_dot_max = 2.0 * u_max / cfg.control_dt
        elif cfg.action_mode == "rate":
            psi_dot_max = scale
        else:
            psi_dot_max = TORQUE_PSI_DOT_BOUND_RAD_S
        speeds = np.append(np.arange(lo, hi, 1.0), hi)
        w3 = max(table1_w3(float(v)) for v in speeds)
        return (2.0 * w1 * psi_dot_max**2 + w2 / cfg.d_floor_m**2
                + w3 * cfg.a_y_limit_mps2**2)

    @property
    def reward_bound(self) -> float:
        """|reward| of any step is at most this in the bounded mode (inf in the paper mode);
        shaping adds at most ``2 * shaping_weight * 25`` (the clipped preview range)."""
        cfg = self.cfg
        if cfg.reward_mode != "bounded":
            return float("inf")
        return (self.success_bound + cfg.penalty_base + cfg.penalty_progress
                + 2.0 * cfg.shaping_weight * 25.0)

    def set_gate_widen(self, gate_widen_m: float) -> None:
        """Curriculum: move every gate edge outwards by ``gate_widen_m`` [m] (0 = the standard
        track), from each row's next reset on."""
        w = check_range("LaneChangeEnv", "gate_widen_m", gate_widen_m, 0.0, 5.0)
        seg = self._seg_template.copy()
        gates = seg[:, 4] > 0.5
        seg[gates, 2] -= w
        seg[gates, 3] += w
        self._seg = seg
        self.gate_widen_m = w

    # --- parameters and resets -------------------------------------------------------------------
    def set_rows_params(self, idx: NDArray[np.int64],
                        vals: NDArray[np.float64] | Sequence[Sequence[float]]) -> None:
        """Rows ``idx``'s episodes: ``vals`` (len(idx), ``len(PARAM_NAMES)``) their parameter
        values (an array, or a row of floats per episode); the kernel parameters and action
        scales take effect at the rows' next reset.

        Rows at the base spec's speed: the base parameter row with the freeplay and friction
        columns replaced (the fast path, vectorised over rows; a test checks it equals
        ``pack_params``). Another speed: ``KernelBatch.set_spec`` with a full RunSpec (speed
        changes T, w3, the time limit and V). The fast path leaves ``kb.specs[i]`` at the base
        spec; the episode's full spec is ``spec_for(episode_params(i))``.
        """
        kb = self.kb
        base_speed = self.base_spec.speed_kmh
        if len(idx) <= FEW_ROWS:  # basic indexing is faster
            rows_vals = vals.tolist() if isinstance(vals, np.ndarray) else vals
            for i, v in zip(idx.tolist(), rows_vals, strict=True):
                if v[_SPEED] == base_speed:
                    p = kb.P[i]
                    p[:] = self._template_p
                    for j, col in FAST_COLUMNS:
                        p[col] = v[j]
                    kb.W[i] = self._template_w
                    kb.T_nominal[i] = self._template_tn
                    self.scale[i] = self._base_scale
                else:
                    self._set_row_spec(i, v)
                self._episode_arr[i] = v
                self._episode_info[i] = dict(zip(PARAM_NAMES, v, strict=True))
            return
        vals = np.asarray(vals, dtype=np.float64)
        rows_vals = vals.tolist()
        fast = vals[:, _SPEED] == base_speed
        rows = idx[fast]
        if rows.size:
            kb.P[rows] = self._template_p
            for j, col in FAST_COLUMNS:
                kb.P[rows, col] = vals[fast, j]
            kb.W[rows] = self._template_w
            kb.T_nominal[rows] = self._template_tn
            self.scale[rows] = self._base_scale
        for k in np.flatnonzero(~fast).tolist():
            self._set_row_spec(int(idx[k]), rows_vals[k])
        self._episode_arr[idx] = vals
        for i, v in zip(idx.tolist(), rows_vals, strict=True):
            self._episode_info[i] = dict(zip(PARAM_NAMES, v, strict=True))

    def _set_row_spec(self, i: int, vals: list[float]) -> None:
        """Row i's kernel parameters and action scale from a full RunSpec (the slow path)."""
        ep = EpisodeParams(*vals)
        self.kb.set_spec(i, self.spec_for(ep))
        self.scale[i] = self._scale_for(ep.speed_kmh)

    def episode_params(self, i: int) -> EpisodeParams:
        """Row i's current episode parameters."""
        return EpisodeParams(**self._episode_info[i])

    def spec_for(self, ep: EpisodeParams) -> RunSpec:
        """The full RunSpec of an episode (for ``simulate`` comparisons and the slow path)."""
        steering = self.base_spec.steering.replace(
            freeplay_rad=ep.freeplay_rad,
            friction_kinetic_nm=ep.friction_nm,
            friction_static_nm=ep.friction_static_nm,
        )
        return replace(self.base_spec, steering=steering, speed_kmh=ep.speed_kmh)

    def packed_params(self, i: int) -> NDArray[np.float64]:
        """What ``pack_params`` gives for row i's episode (reference for the fast path)."""
        return pack_params(self.spec_for(self.episode_params(i)))

    def reset_rows(
        self, mask: NDArray[np.bool_], options: Sequence[Mapping[str, Any] | None] | None = None
    ) -> None:
        """Start new episodes in the rows where ``mask`` is True: draw their parameters from
        ``rngs[i]`` (with ``options[i]`` applied), reinitialise the kernel rows, zero the Jw
        bookkeeping and write their observations."""
        idx = np.flatnonzero(mask)
        rows = idx.tolist()
        for i in rows:
            if self.rngs[i] is None:
                raise RuntimeError(f"row {i} has no random generator; seed it first")
        cfg = self.cfg
        # a bad option in any row leaves every generator as it was (no draw is consumed); only
        # options (given or pinned) can be bad, and saving a state costs a microsecond
        checked = options is not None or any(self.pinned[i] for i in rows)
        vals: NDArray[np.float64] | list[list[float]]
        if not checked and len(rows) > FEW_ROWS:  # the vector env's autoreset: vectorised
            vals = draw_episodes([self.rngs[i] for i in rows], cfg)
        else:
            saved = [self.rngs[i].bit_generator.state for i in rows] if checked else []
            vals = []
            try:
                for i in rows:
                    opts = None if options is None else options[i]
                    if self.pinned[i]:
                        opts = {**self.pinned[i], **{k: v for k, v in (opts or {}).items()
                                                     if v is not None}}
                    vals.append(draw_values(self.rngs[i], cfg, opts))
            except (ValueError, TypeError):
                for i, st in zip(rows, saved, strict=checked):
                    self.rngs[i].bit_generator.state = st
                raise
        self.set_rows_params(idx, vals)
        kb = self.kb
        kb.SEG[idx] = self._seg
        if cfg.start_offset_range_m > 0.0:
            u = np.array([self.rngs[i].random() for i in rows])
            kb.P[idx, KY.P_Y0] = self._y0 + cfg.start_offset_range_m * (2.0 * u - 1.0)
        K.init_serial(kb.S, kb.P, kb.SEG, kb.NSEG, mask)
        observe_reset(kb.S, kb.P, kb.SEG, kb.NSEG, kb.W, kb.T_nominal, mask, self._preview,
                      self._C, self._bounds, self._inv_scale, self.terms, self._pen, self.obs,
                      self.out)
        if cfg.observe_context:
            lo, hi = self._bounds[:, self._context]
            inv = self._inv_scale[self._context]
            self.obs[idx, self._context] = np.clip(self._episode_arr[idx], lo, hi) * inv
        if self.cfg.shaping_weight > 0.0:
            self._potential[mask] = self.potential()[mask]

    def set_params(self, rows: Mapping[int, Mapping[str, Any]], owner: str) -> None:
        """Pin episode parameters (``EPISODE_PARAMS`` names; None unpins) per row, ``rows`` =
        {row: parameters}, for every later episode from each row's next reset on; every row's
        values are checked before any is applied (a ValueError names the bad one)."""
        checked = {i: check_params(p, owner) for i, p in rows.items()}
        for i, values in checked.items():
            for k, v in values.items():
                if v is None:
                    self.pinned[i].pop(k, None)
                else:
                    self.pinned[i][k] = v

    def get_params(self, i: int) -> dict[str, float]:
        """Row i's current episode parameters ({name: value}; they replay the episode as
        reset options)."""
        return dict(self._episode_info[i])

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
        if threaded(self.num_envs):
            bad = actions_to_inputs(S, self.actions, self._C, self.scale, self._base,
                                    self.active, self.U)
            if bad < 0:
                KL.run_lanes_parallel(S, kb.P, kb.SEG, kb.NSEG, self.U, self.n_sub, kb.dt,
                                      self._rec, False)
                post_step_parallel(S, kb.P, kb.SEG, kb.NSEG, kb.W, kb.T_nominal, self.active,
                                   self.terms, self._pen, self._preview, self._C, self._bounds,
                                   self._inv_scale, self.obs, self.out)
        else:
            bad = self._step_serial(S, kb.P, kb.SEG, kb.NSEG, self.actions, self._C, self.scale,
                                    self._base, self.active, self.U, self.n_sub, kb.dt,
                                    self._rec, kb.W, kb.T_nominal, self.terms, self._pen,
                                    self._preview, self._bounds, self._inv_scale, self.obs,
                                    self.out)
        if bad >= 0:
            where = "" if self.num_envs == 1 else f" for sub-env {bad}"
            raise ValueError(f"action{where} is {self.actions[bad]!r}: actions must be finite "
                             "numbers in [-1, 1]")
        if self.cfg.shaping_weight > 0.0:
            pot = self.potential()
            self.out[:, O_REWARD] += np.where(self.active, pot - self._potential, 0.0)
            self._potential[:] = pot

    def potential(self) -> NDArray[np.float64]:
        """(B,) shaping potential ``-k |e|`` of the current observations (0 where the episode
        has ended); see ``EnvConfig.shaping_weight``."""
        right, left = self._shaping_cols
        offset = 0.5 * (self.obs[:, right].astype(np.float64) + self.obs[:, left])
        if self.cfg.observation_scaling:
            offset = offset * self.observation_scale[right]
        pot = -self.cfg.shaping_weight * np.abs(offset)
        return np.where(self.kb.done, 0.0, pot)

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
        (int64: ``steer_env.kernel_layout.FAILURE_NAMES`` names them) and ``is_success`` (bool); no
        object arrays, so TensorDict-based readers (TorchRL) can stack them."""
        out = self.out
        arrays: dict[str, NDArray[Any]] = {
            k: out[:, O_INFO + j].copy() for j, k in enumerate(INFO_STATE_KEYS)
        }
        for j, k in enumerate(PARAM_NAMES):
            arrays[k] = self._episode_arr[:, j].copy()
        codes = out[:, O_FAIL].astype(np.int64)
        arrays["failure_code"] = codes
        arrays["is_success"] = (out[:, O_TERMINATED] != 0.0) & (codes == KY.FAIL_NONE)
        return arrays

    def info_row(self, i: int, v: list[float] | None = None) -> dict[str, Any]:
        """Row i's info as a dict of Python scalars (the single env's ``info``), same keys and
        values as ``info_arrays`` (a dict literal: this runs every step of the single env).
        ``v``: ``out[i].tolist()`` if the caller has it already."""
        if v is None:
            v = self.out[i].tolist()
        code = int(v[O_FAIL])
        return {
            "jw_so_far": v[O_INFO],
            "jw_steering": v[O_INFO + 1],
            "jw_precision": v[O_INFO + 2],
            "jw_comfort": v[O_INFO + 3],
            "d_m": v[O_INFO + 4],
            "a_y_mps2": v[O_INFO + 5],
            "progress": v[O_INFO + 6],
            "t_s": v[O_INFO + 7],
            "jw": v[O_INFO + 8],
            "cost": v[O_INFO + 9],
            **self._episode_info[i],
            "failure": _FAILURE_NAMES[code],
            "failure_code": code,
            "is_success": v[O_TERMINATED] != 0.0 and code == KY.FAIL_NONE,
        }

    def info_rows(self, idx: Sequence[int] | NDArray[np.int64]) -> list[dict[str, Any]]:
        """``info_row(i)`` for every i in ``idx``."""
        rows = np.asarray(idx, dtype=np.int64)
        return [self.info_row(i, v)  # the outputs converted in one call
                for i, v in zip(rows.tolist(), self.out[rows].tolist(), strict=True)]

    def render_frame_args(self, i: int) -> dict[str, Any]:
        """Row i's state as the keyword arguments of ``steer_env.frames.RenderFrame``."""
        ep = self.episode_params(i)
        return {
            **self.kb.frame_state(i),
            "speed_kmh": ep.speed_kmh,
            "freeplay_rad": ep.freeplay_rad,
            "friction_nm": ep.friction_nm,
            "jw_so_far": float(self.terms[i, 0] + self.terms[i, 1] + self.terms[i, 2]),
            "failure": KY.FAILURE_NAMES[int(self.kb.failure_code[i])],
        }



__all__ = ["BatchAccessors", "LaneChangeBatch"]
