"""The single Gymnasium environment: one car, one lane change (a batch of one over the kernel)."""

from __future__ import annotations

import sys
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import logger
from gymnasium.wrappers import TimeLimit
from numpy.typing import NDArray

from steer_env.envs.config import EnvConfig
from steer_env.envs.core import FAILURE_NAMES, CoreAccessors, LaneChangeCore
from steer_env.envs.episode import check_options
from steer_env.envs.ids import warn_legacy_kwargs
from steer_env.envs.step import O_REWARD, O_TERMINATED, O_TRUNCATED

RENDER_MODES = ("rgb_array", "human")


class LaneChangeEnv(CoreAccessors, gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """Drive a car through a double lane change with a steering system that has freeplay
    (gear backlash) and dry king-pin friction with stick-slip (Więckowski & Żardecki).

    ## Description

    The car runs at constant forward speed V through the gates of a track (``track``):
    ISO 3888-2 obstacle avoidance (``steer_env/ISO3888-2-v2``, 40 km/h), the ISO 3888-1 double
    lane change (``steer_env/ISO3888-1-v2``, 60 km/h) or an overtaking manoeuvre on a two-lane
    road (``steer_env/Overtaking-v2``, 80 km/h, corridor L = 200 m). The agent steers; the
    steering system between the steering wheel (psi) and the steered wheels (phi) has a dead
    zone (freeplay e0) and Coulomb friction with stiction (M_T0K, M_T0S) that are hidden from
    the agent and, by default, drawn afresh every episode. The goal is the paper's criterion
    ``Jw = w1/T * integral(psi_dot^2) + w2 * kappa_max^2 + w3 * a_ymax^2`` (steering effort,
    precision kappa = 1/d with d the smallest distance of the body to a gate's edges and
    cones, and comfort), under the constraints: no part of the body across the bounds or over
    a cone, |a_y| <= 4 m/s^2.

    Three versions of each id share this class (``steer_env.envs.registry.VERSION_KWARGS`` is
    the difference): ``-v2`` is the learning benchmark (speed-scaled angle actions at 5 Hz,
    O(1) observations that show the next gate, and a reward whose return is ``-log(1 + Jw)``
    on success, so that it ranks episodes as Jw does down to 0.1 mm of clearance); ``-v1`` the
    same with v1's reward (kappa capped at 0.1 m: blind below it); v0, the paper-exact task
    ``steer_env/<Track>-Paper-v0`` (rate actions at 20 Hz, unbounded Jw increments, SI
    observations of the bounds in force; first registered as ``steer_env/<Track>-v0``, now
    an alias). Every choice is a keyword, so any mix stays reachable.

    ## Action space

    ``Box(-1, 1, (1,), float32)``, scaled by ``action_mode`` and ``action_scaling``:

    | mode | action 1.0 means, ``"speed"`` scaling (v1) | ``"fixed"`` scaling (v0) |
    |------|-------------------------------------|--------------------------|
    | ``"angle"`` (v1) | psi = ``action_margin`` (1.25) x psi_ay(V) | psi = 4 rad |
    | ``"rate"`` (v0) | psi_dot = that angle / 0.25 s | psi_dot = 8 rad/s |
    | ``"torque"`` | driver torque ``torque_max_nm`` (15 Nm) | the same |

    Within a step: angle mode ramps psi linearly to the commanded angle, rate mode ramps it at
    the commanded rate (4 rad = ``psi_max_rad``, 8 rad/s = ``psi_dot_max_rad_s``), torque mode
    holds the torque (steering-wheel inertia and damping).
    psi_ay(V) (``EnvConfig.psi_ay_limit_rad``) is the steering-wheel angle at which the linear
    single-track model reaches ``a_y_limit_mps2`` in steady state at the episode's speed
    (p phi plus the gear's twist under the aligning moment): 1.80 rad at 40 km/h, 0.92 at 60,
    0.62 at 80; so action 1 is 2.25, 1.16 and 0.78 rad, never above the lock.
    ``residual_signal`` (angle mode): the commanded psi is a stored open-loop signal at the
    step's end plus ``residual_gain`` x the angle above x action.
    Finite actions outside [-1, 1] saturate; NaN / inf or a wrong shape raise ``ValueError``.
    Steering lock: |psi| <= ``psi_max_rad``; in rate mode a rate that would pass the lock
    stops psi at it (psi_dot = 0 against the stop); in torque mode the kernel's end stop holds
    the steering wheel there (inelastic: its rate drops to 0).

    ## Observation space

    ``Box(float32)`` of ``8 + F * len(preview_m)`` entries (``+ 9`` with ``privileged=True``,
    then ``+ 4`` with ``observe_context=True``),
    F = 4 (``preview_features="bounds+gate"``, v1) or 2 (``"bounds"``, v0); clipped into the
    SI bounds below, then, with ``observation_scaling`` (v1), divided by the scale so that
    entries are O(1) (``env.unwrapped.observation_scale``: SI = obs * scale); names in
    ``env.unwrapped.observation_names``.

    | index | observation | unit | bounds | v1 scale |
    |-------|-------------|------|--------|----------|
    | 0 | steering-wheel angle psi | rad | ±psi_max | 1 |
    | 1 | steering-wheel rate psi_dot | rad/s | see below | 5 |
    | 2 | yaw rate r | rad/s | ±3 | 0.5 |
    | 3 | lateral acceleration a_y | m/s^2 | ±20 | 4 |
    | 4 | heading (yaw to the track's X axis) | rad | ±π/2 | 0.25 |
    | 5 | lateral position Y of the CG (track frame) | m | ±20 | 3.5 |
    | 6 | forward speed V | m/s | [0, 55.6] | 25 |
    | 7 | progress along the track (furthest, 0..1) | - | [0, 1] | 1 |
    | 8 + Fj | preview: y_right - Y of the bounds | m | ±25 | 3.5 |
    | 9 + Fj | preview: y_left - Y of the bounds | m | ±25 | 3.5 |
    | 10 + Fj | preview (F = 4): y_right - Y of the next gate | m | ±25 | 3.5 |
    | 11 + Fj | preview (F = 4): y_left - Y of the next gate | m | ±25 | 3.5 |
    | +0 | privileged: steered-wheel angle phi | rad | ±1 | 0.05 |
    | +1 | privileged: phi_dot | rad/s | ±20 | 1 |
    | +2 | privileged: lateral velocity v_y | m/s | ±20 | 1 |
    | +3 | privileged: aligning moment M_phi | Nm | ±500 | 50 |
    | +4 | privileged: boundary distance d (inf clipped) | m | [-5, 10] | 5 |
    | +5 | privileged: freeplay e0 of the steering gear | steering-wheel rad | [0, 0.5] | 0.1 |
    | +6 | privileged: kinetic king-pin friction M_T0K | Nm | [0, 500] | 10 |
    | +7 | privileged: static king-pin friction M_T0S | Nm | [0, 500] | 10 |
    | +8 | privileged: stuck flag (phi_dot == 0 exactly) | - | [0, 1] | 1 |
    | +0 | context: freeplay e0 of the steering gear | steering-wheel rad | [0, 0.5] | 0.1 |
    | +1 | context: kinetic king-pin friction M_T0K | Nm | [0, 500] | 10 |
    | +2 | context: static king-pin friction M_T0S | Nm | [0, 500] | 10 |
    | +3 | context: forward speed | km/h | [5, 200] | 90 |

    psi_dot bounds: ±psi_dot_max (rate), ±2 psi_max control_hz (angle), ±50 rad/s (torque).
    Y is in the track frame (Y left, 0 = the first gate's centre). The bounds' edges are those
    in force at X + s; between segments those of the next bounded segment, past the last one
    those of the finish gate. The next gate at X + s is the gate in force there, else the next
    gate ahead: on Overtaking both transitions are bounded by the same road edges, but the
    next gate is the left-lane corridor on the way out and the right lane on the way back.
    Default ``preview_m = (0, 5, 10, 15, 20, 30, 45, 60)``: 40 entries in v1, 24 in v0.

    ## Rewards

    The increments of a running criterion ``J(t) = w1/T * S_int(t) + w2 * kappa_max^2(t) +
    w3 * a_ymax^2(t)``, sampled by the kernel after every 1 ms substep and at the start:
    ``r_k = -(J(t_k) - J(t_{k-1}))`` with ``J`` before the first step taken as 0. On the step
    that ends in a violation, its precision increment is replaced by a penalty. A truncated step
    gets no penalty.

    - ``reward_mode="log"`` (v2): J as in the bounded mode below, with kappa capped only below
      ``d_floor_m`` = 0.1 mm, through ``log(1 + J)``: ``r_k = -(log(1 + J_k) - log(1 +
      J_{k-1}))``, so a successful episode returns ``-log(1 + Jw)`` (exactly, when its boundary
      distance stayed above d_floor). ``success_bound`` is ``log(1 + B)``, B the bounded mode's
      bound (18.4 on every v2 id); the penalty ``success_bound + penalty_base +
      penalty_progress * (1 - progress)`` (1 + 10 (1 - progress) on top of it) makes **every
      successful episode return more than every violating one**; |reward| <= ``reward_bound``
      (one increment plus the penalty: 47.8).
    - ``reward_mode="bounded"`` (v1): kappa is capped at ``1 / d_floor_m`` (0.1 m in v1) and a_ymax
      at the a_y limit inside J, and the penalty is ``success_bound + penalty_base +
      penalty_progress * (1 - progress)`` (100 + 1000 (1 - progress) on top of the bound).
      ``env.unwrapped.success_bound`` bounds J over any episode at the configured speeds (the
      steering term by the largest psi_dot the action mode allows over the time limit 2T:
      ``2 w1 (2 u_max control_hz)^2`` in angle mode; precision ``w2 / d_floor^2``; comfort
      ``max w3 * a_lim^2``), so every reward lies in ``[-reward_bound, 0]`` and **every
      successful episode returns more than every violating one** (success >= -success_bound
      > violation). A successful episode whose boundary distance never fell below d_floor
      returns exactly -Jw. Torque mode has no kinematic psi_dot bound: its bound assumes
      |psi_dot| <= 50 rad/s.
    - ``reward_mode="paper"`` (v0): J is the paper's exact criterion, so the return of a feasible
      episode is exactly -Jw; the penalty is ``penalty_base + penalty_progress * (1 -
      progress)`` (100 + 100). Rewards are unbounded (w2/d^2 near a cone).

    ``shaping_weight`` > 0 adds potential-based shaping toward the next gate's centre (the
    bounds' centre with ``preview_features="bounds"``) ``shaping_preview_m`` ahead: the return
    shifts by ``-Phi(s_0)`` only.

    ## Starting state

    Centred in the first gate (offset U(-r, r) with ``start_offset_range_m`` = r > 0, r below
    ``EnvConfig.start_offset_limit_m``: the body starts inside the gate), heading
    0, the rear at the gate's start, at rest in yaw and steering (psi = phi = 0). Freeplay ~
    U(``freeplay_range_rad``) = U(0, 0.10) rad, kinetic friction ~ U(``friction_range_nm``) =
    U(0, 8.10) Nm, static = ``friction_static_ratio`` times kinetic, speed fixed (or ~
    U(``speed_range_kmh``)); fixed values through the constructor or ``reset(options={
    "freeplay_rad", "friction_nm", "friction_static_nm", "speed_kmh"})`` (that episode only).
    Curriculum: ``gate_widen_m`` (or ``env.unwrapped.set_curriculum(gate_widen_m=...)`` between
    episodes) moves every gate edge outwards.

    ## Episode end

    - terminated, success: the whole body is past the end of the last gate
      (``info["is_success"]``);
    - terminated, violation: the body across its bounds or over a cone (``"boundary"``), |a_y|
      above ``a_y_limit_mps2`` (``"lateral_acceleration"``), or |heading| > π/2
      (``"heading"``), with the penalty above; ``info["failure_code"]`` names the cause
      (``FAILURE_NAMES``, ``steer_env.envs.failure_name``);
    - truncated: the kernel's time limit, twice the nominal manoeuvre time (``"time_limit"``;
      55, 75 and 189 steps at v1's and v2's 5 Hz and default speeds; 220, 300, 756 at v0's
      20 Hz). Each id's spec has that as ``max_episode_steps``, so the ``TimeLimit`` that
      ``gymnasium.make`` adds truncates on the same step; ``env.unwrapped.max_episode_steps``
      is this configuration's (at its slowest speed): a slower speed or a faster control rate
      than the id's needs ``gymnasium.make(..., max_episode_steps=that)`` (or -1), and the
      first reset warns when a shorter ``TimeLimit`` wraps the env.

    ## Info

    Numeric values only, as NumPy scalars (np.float64; np.int64 ``failure_code``; np.bool_
    ``is_success``), the same keys in every step, in the native vector env and in Gymnasium's
    ``SyncVectorEnv`` / ``AsyncVectorEnv`` (so TorchRL's readers and Gymnasium's batching take
    them as they are): ``jw`` (the paper's exact Jw at the episode's end: finite on success,
    inf on a violation or the time limit; the running criterion before, finite),
    ``jw_so_far``, ``jw_steering``, ``jw_precision``, ``jw_comfort`` (the exact terms, never
    capped), ``cost`` (the step's increment of the violation measure: integral of boundary
    penetration [m s] plus of the a_y excess [m/s]; the constrained-MDP mode's cost), ``d_m``
    (boundary distance, inf when no bound or cone is within 1 m), ``a_y_mps2``, ``d_min_m``
    (the clearance so far: the smallest distance of the body to a gate's edges or cones over
    every substep, the d of kappa_max; inf while none came within reach), ``a_y_max_mps2``,
    ``progress``, ``t_s``, ``failure_code`` (0 none, 1 boundary, 2 lateral_acceleration, 3
    heading, 4 time_limit, 5 diverged: ``LaneChangeEnv.FAILURE_NAMES``), ``is_success``, and
    the episode's parameters under their reset-option names
    (``steer_env.quantities.PARAM_NAMES``): ``freeplay_rad``, ``friction_nm``,
    ``friction_static_nm``, ``speed_kmh``, so
    ``reset(options={k: info[k] for k in PARAM_NAMES})`` replays an episode (or
    ``reset(options=env.unwrapped.get_params())``).

    ## Constrained RL

    ``terminate_on_violation=False`` is the constrained-MDP mode (Safety-Gymnasium's
    convention): a boundary or a_y violation does not end the episode and is not penalised,
    its size is ``info["cost"]`` (for Lagrangian PPO and the like); ``jw`` stays inf and
    ``is_success`` False at such an episode's end. The reward alone then prefers a run
    straight through the cones (its return beats every successful one's), so the env warns
    unless ``penalize_violation`` says what is meant: False (the CMDP mode, silently) or True
    (the violation penalty paid once, on the first violating step, and the episode goes on:
    for those who only want episodes that do not end early; every success still returns more
    than every violation in the capped reward modes).

    ## Episode parameters (CARL / RRLS style)

    ``get_params()`` gives the current episode's parameters; ``set_params(**p)`` checks them
    at once and pins them for every later episode from the next reset (None unpins; reset
    options still win for one episode); ``observe_context=True`` appends them to the
    observation (the visible context, without the hidden state that ``privileged`` adds).
    ``steer_env.envs.UncertaintySet`` gives a training box (``env_kwargs()``) and its
    evaluation grid with the vertices (``grid(n)``, reset options).

    ## Arguments

    ``gymnasium.make("steer_env/ISO3888-2-v2", render_mode=None, **kwargs)`` with the flat
    keywords of :class:`~steer_env.envs.config.EnvConfig` (each documented there; the table is
    ``steer_env.envs.keywords.keyword_table()``). Unknown keywords raise ``TypeError``, bad
    values ``ValueError`` naming the keyword and what it allows. ``render_mode``: None,
    ``"rgb_array"`` or ``"human"`` (``render_fps`` = ``control_hz``).

    | keyword | default | v1 | v2 | allowed |
    |---|---|---|---|---|
    | `track` | 'iso3888-2' |  |  | a track name (set by the id) |
    | `corridor_m` | None |  |  | [10, 2000] or None |
    | `action_mode` | 'rate' | 'angle' | 'angle' | 'rate', 'angle', 'torque' |
    | `privileged` | False |  |  | True, False |
    | `observe_context` | False |  |  | True, False |
    | `control_hz` | 20 | 5 | 5 | [0.5, 1000] |
    | `dt` | 0.001 |  |  | [1e-05, 0.002] |
    | `speed_kmh` | None |  |  | [5, 200] or None |
    | `speed_range_kmh` | None |  |  | (low, high) within [5, 200] or None |
    | `freeplay_rad` | None |  |  | [0, 0.5] or None |
    | `freeplay_range_rad` | (0, 0.1) |  |  | (low, high) within [0, 0.5] |
    | `friction_nm` | None |  |  | [0, 500] or None |
    | `friction_range_nm` | (0, 8.1) |  |  | (low, high) within [0, 500] |
    | `friction_static_ratio` | 1 |  |  | [1, 10] |
    | `psi_max_rad` | 4 |  |  | [0.1, 12.5664] |
    | `psi_dot_max_rad_s` | 8 |  |  | [0.1, 100] |
    | `torque_max_nm` | 15 |  |  | [0.1, 200] |
    | `a_y_limit_mps2` | 4 |  |  | [0.1, 50] |
    | `penalty_base` | 100 |  | 1 | [0, 1e+09] |
    | `penalty_progress` | 100 | 1000 | 10 | [0, 1e+09] |
    | `preview_m` | (0, 5, 10, 15, 20, 30, 45, 60) |  |  | strictly increasing distances >= 0 [m] |
    | `shaping_weight` | 0 |  |  | [0, 1000] |
    | `shaping_preview_m` | 20 |  |  | one of `preview_m` |
    | `reward_mode` | 'paper' | 'bounded' | 'log' | 'paper', 'bounded', 'log' |
    | `d_floor_m` | 0.05 | 0.1 | 0.0001 | [1e-06, 1] |
    | `action_scaling` | 'fixed' | 'speed' | 'speed' | 'fixed', 'speed' |
    | `action_margin` | 1.25 |  |  | [0.1, 10] |
    | `observation_scaling` | False | True | True | True, False |
    | `preview_features` | 'bounds' | 'bounds+gate' | 'bounds+gate' | 'bounds', 'bounds+gate' |
    | `residual_signal` | None |  |  | None, `'default'` or (t1, A1, f1, t2, A2, f2) |
    | `residual_gain` | 0.3 |  |  | [0, 10] |
    | `gate_widen_m` | 0 |  |  | [0, 5] |
    | `terminate_on_violation` | True |  |  | True, False |
    | `penalize_violation` | None |  |  | None, True, False |
    | `start_offset_range_m` | 0 |  |  | [0, 1] |
    | `steering` | `SteeringParams()` |  |  | a `SteeringParams` |
    | `vehicle` | `VehicleParams()` |  |  | a `VehicleParams` |

    ## Version history

    - issue 24 (every version, the same numbers): the paper-exact ids are
      ``steer_env/<Track>-Paper-v0`` (the ``-v0`` ids alias them, with a ``FutureWarning``);
      specs have ``max_episode_steps``; the info holds NumPy scalars and no ``failure``
      string (``failure_code`` names the cause); ``penalize_violation``.
    - v2 (issue 22): the log reward (``reward_mode="log"``, ``d_floor_m`` 1e-4, penalty 1 + 10
      (1 - progress) above ``log(1 + B)``); everything else as v1. ``reward_bound`` of every
      capped mode counts one criterion increment beside the penalty (it had counted the
      penalty only).
    - v1: learnable defaults (issue 13): angle actions scaled by speed, 5 Hz, bounded reward
      (kappa capped at 1/0.1 m, penalty above the success bound, progress-weighted), O(1)
      observations with the next gate's edges, ``info["jw"]``.
    - v0: initial release (paper-exact reward, rate actions at 20 Hz, SI observations).
    - both (issue 11): the boundary check is the body rectangle's against the edges and the
      cones, so a side over a cone is a violation (it was missed); the info's kinetic
      friction is ``friction_nm``, the reset option's name (was ``friction_kinetic_nm``).
    """

    metadata: dict[str, Any] = {"render_modes": list(RENDER_MODES), "render_fps": 20}  # noqa: RUF012
    FAILURE_NAMES = FAILURE_NAMES

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        self.config = EnvConfig.from_kwargs(kwargs)
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode = {render_mode!r} is not allowed: use None or one of "
                             f"{RENDER_MODES}")
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": round(self.config.control_hz)}
        self.core = LaneChangeCore(self.config, 1)
        self.track = self.core.track
        self.observation_space = self.config.observation_space
        self.action_space = self.config.action_space
        self.observation_names = self.config.observation_names
        self.observation_scale = self.core.observation_scale
        self.max_episode_steps = self.config.max_episode_steps
        self._limit_checked = False
        self._all = np.ones(1, dtype=np.bool_)
        self._ended = True
        self._needs_reset = True
        self._renderer: Any = None

    # --- Gymnasium API ---------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start an episode; ``options`` may fix ``freeplay_rad``, ``friction_nm``,
        ``friction_static_nm``, ``speed_kmh`` for it. Returns (observation, info)."""
        super().reset(seed=seed)
        if not self._limit_checked:
            self._check_time_limit()
        opts = check_options(options)
        core = self.core
        core.rows.rngs[0] = self.np_random
        core.reset_rows(self._all, [opts])
        self._ended = False
        self._needs_reset = False
        if self.render_mode == "human":
            self.render()
        return core.obs[0].copy(), core.info_row(0)

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], SupportsFloat, bool, bool, dict[str, Any]]:
        """One control step (``n_sub`` physics substeps). Returns (obs, reward, terminated,
        truncated, info)."""
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        core = self.core
        if self._ended:
            logger.warn("step() called after the episode ended (terminated or truncated); the "
                        "car stays frozen and rewards are 0 until reset()")
        core.set_actions(action)
        core.step()
        v = core.out[0].tolist()
        terminated = v[O_TERMINATED] != 0.0
        truncated = v[O_TRUNCATED] != 0.0
        self._ended = terminated or truncated
        if self.render_mode == "human":
            self.render()
        return core.obs[0].copy(), v[O_REWARD], terminated, truncated, core.info_row(0)

    def _check_time_limit(self) -> None:
        """Once, at the first reset: warn when a Gymnasium ``TimeLimit`` wrapping this env
        (``gymnasium.make`` adds one from the spec's ``max_episode_steps``) would truncate
        episodes before this configuration's own time limit (a slower speed or a faster
        control rate than the id's). The wrapper is found among the reset's callers."""
        self._limit_checked = True
        frame = sys._getframe(1) if hasattr(sys, "_getframe") else None
        for _ in range(16):
            if frame is None:
                return
            owner = frame.f_locals.get("self")
            if isinstance(owner, TimeLimit):
                limit = owner._max_episode_steps
                break
            frame = frame.f_back
        else:
            return
        if limit < self.max_episode_steps:
            name = self.spec.id if self.spec is not None else "this env"
            logger.warn(
                f"{name}: the TimeLimit wrapper truncates episodes at {limit} steps (the spec's "
                f"max_episode_steps), but this configuration's last up to "
                f"{self.max_episode_steps} (twice the nominal manoeuvre time at its slowest "
                f"speed): pass max_episode_steps={self.max_episode_steps} (or -1) to "
                "gymnasium.make")

    def render(self) -> NDArray[np.uint8] | None:
        """A top-down frame (``"rgb_array"``: (H, W, 3) uint8) or a window update
        (``"human"``); None without a render mode."""
        if self.render_mode is None:
            logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or "
                        "'human' to the constructor (gymnasium.make(..., render_mode=...))")
            return None
        from steer_env.render.frames import frame_from_core
        from steer_env.render.topdown import LaneChangeRenderer

        if self._renderer is None:
            self._renderer = LaneChangeRenderer(self.track, self.config.vehicle, self.render_mode,
                                                fps=self.metadata["render_fps"])
        return self._renderer.render(frame_from_core(self.core, 0))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()

    # --- extras ----------------------------------------------------------------------------
    def get_params(self) -> dict[str, float]:
        """The current episode's parameters (``EPISODE_PARAMS`` names: the info keys and
        reset options that replay it)."""
        if self._needs_reset:
            raise RuntimeError("call reset() before get_params()")
        return self.core.get_params(0)

    def set_params(self, **params: float | None) -> None:
        """Pin episode parameters (``freeplay_rad``, ``friction_nm``, ``friction_static_nm``,
        ``speed_kmh``; None unpins) for every episode from the next reset on. Checked here:
        an unknown name or a value out of its limits is a ValueError."""
        self.core.set_params({0: params}, owner="LaneChangeEnv.set_params")

    def __getstate__(self) -> dict[str, Any]:
        """Pickle / deepcopy without the renderer's pygame objects (rebuilt on the next
        render)."""
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state


def legacy_paper_env(**kwargs: Any) -> LaneChangeEnv:
    """The entry point of the legacy ``steer_env/<Track>-v0`` aliases of the paper-exact ids:
    a ``FutureWarning`` naming the new id, then the same ``LaneChangeEnv``."""
    warn_legacy_kwargs(kwargs, stacklevel=4)
    return LaneChangeEnv(**kwargs)
