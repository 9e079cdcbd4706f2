"""The lane-change envs' configuration: every constructor keyword (``EnvConfig``), the
observation layout and scales, the randomised episode parameters and the reset options.

Nothing here steps the physics: :mod:`steer_env.envs.step` holds the compiled step functions,
:mod:`steer_env.envs.core` the batch that runs them.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from steer_env.batch import TIME_LIMIT_FACTOR
from steer_env.envs.curriculum import GATE_WIDEN_LIMITS_M
from steer_env.envs.episode import DrawPlan
from steer_env.envs.observation import (
    CONTEXT_SPEC,
    N_CONTEXT,
    N_PRIVILEGED,
    N_SENSOR,
    PREVIEW_SPEC,
    PRIVILEGED_SPEC,
    SENSOR_SPEC,
    ObsEntry,
)
from steer_env.params import (
    DT_RANGE_S,
    SteeringParams,
    VehicleParams,
    check_range,
    ranged_field,
    validate_ranges,
)
from steer_env.physics import layout
from steer_env.quantities import (
    FREEPLAY,
    FRICTION,
    PARAM_NAMES,
    SPEED,
    STATIC_RATIO_LIMITS,
)
from steer_env.signals import DEFAULT_SIGNALS, TWO_PULSE_LIMITS
from steer_env.tracks import DEFAULT_SPEED_KMH, Track, get_track, overtaking, track_key

OWNER = "LaneChangeEnv"
ACTION_MODES = ("rate", "angle", "torque")
# the action modes' codes in the compiled step (``steer_env.envs.step``)
MODE_RATE, MODE_ANGLE, MODE_TORQUE = (ACTION_MODES.index(m) for m in ACTION_MODES)
DEFAULT_PREVIEW_M = (0.0, 5.0, 10.0, 15.0, 20.0, 30.0, 45.0, 60.0)
REWARD_MODES = ("paper", "bounded", "log")
# the reward modes that cap kappa at 1 / d_floor_m and a_ymax at the limit (bounded rewards)
CAPPED_REWARD_MODES = ("bounded", "log")
ACTION_SCALINGS = ("fixed", "speed")
PREVIEW_FEATURES = ("bounds", "bounds+gate")
# speed-scaled rate mode: action 1 moves psi by the angle scale in this time [s]
RATE_TIME_S = 0.25
# torque mode has no kinematic bound on psi_dot: the reward bound assumes |psi_dot| <= this
# (the observation's psi_dot bound in torque mode) [rad/s]
TORQUE_PSI_DOT_BOUND_RAD_S = 50.0

# the info's failure_code -> the cause's name (None: no failure); the info holds the code only
# (numeric values only: TorchRL and Gymnasium's vector envs batch them)
FAILURE_NAMES: dict[int, str | None] = dict(layout.FAILURE_NAMES)


def failure_name(code: Any) -> str | None:
    """The cause an info's ``failure_code`` names: None (no failure), ``"boundary"``,
    ``"lateral_acceleration"``, ``"heading"``, ``"time_limit"`` or ``"diverged"``."""
    return FAILURE_NAMES[int(code)]


INFO_FLOAT_KEYS = (
    "jw_so_far",
    "jw_steering",
    "jw_precision",
    "jw_comfort",
    "d_m",
    "a_y_mps2",
    "progress",
    "t_s",
    "jw",
    "cost",
    "d_min_m",
    "a_y_max_mps2",
    *PARAM_NAMES,
)


def _check_pair(name: str, value: Any, lo: float, hi: float) -> tuple[float, float]:
    try:
        a, b = value
    except (TypeError, ValueError):
        raise ValueError(f"{OWNER}.{name} must be a pair (low, high), got {value!r}") from None
    a = check_range(OWNER, f"{name}[0]", a, lo, hi)
    b = check_range(OWNER, f"{name}[1]", b, lo, hi)
    if b < a:
        raise ValueError(f"{OWNER}.{name} = {value!r}: low must not exceed high")
    return a, b


def _choice(default: str, allowed: tuple[str, ...]) -> Any:
    """A string field that must be one of ``allowed``."""
    return field(default=default, metadata={"choices": allowed})


def _flag(default: bool) -> Any:
    """A field that must be a bool."""
    return field(default=default, metadata={"flag": True})


def _pair(default: tuple[float, float] | None, limits: tuple[float, float]) -> Any:
    """A (low, high) field within ``limits`` (None allowed when the default is None)."""
    return field(default=default, metadata={"pair": limits})


def _validate_declared(cfg: Any) -> None:
    """Check every field declared with ``ranged_field``, ``_choice``, ``_flag`` or ``_pair``
    (naming the field and what is allowed), coercing numbers to float and flags to bool."""
    validate_ranges(cfg, owner=OWNER)
    for f in fields(cfg):
        value = getattr(cfg, f.name)
        meta = f.metadata
        if "choices" in meta and value not in meta["choices"]:
            raise ValueError(f"{OWNER}.{f.name} = {value!r} is not allowed: use one of "
                             f"{meta['choices']}")
        if "flag" in meta:
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"{OWNER}.{f.name} must be a bool, got {value!r}")
            object.__setattr__(cfg, f.name, bool(value))
        if "pair" in meta and not (value is None and f.default is None):
            object.__setattr__(cfg, f.name, _check_pair(f.name, value, *meta["pair"]))


@dataclass(frozen=True)
class EnvConfig:
    """Every constructor keyword of the lane-change envs (flat, so rl-zoo3 ``--env-kwargs`` and
    Ray ``env_config`` can set them). SI units; ranges are checked, unknown names are a
    ``TypeError``.

    Attributes:
        track: ``"iso3888-2"``, ``"iso3888-1"`` or ``"overtaking"`` (set by the registered id).
        corridor_m: overtaking only: length L of the left-lane corridor [m] (default 200).
        action_mode: ``"rate"`` (steering-wheel rate, default), ``"angle"`` (steering-wheel
            angle at the end of the step, linear ramp within it) or ``"torque"`` (driver
            torque on the steering wheel, torque excitation).
        privileged: append the hidden state and parameters to the observation.
        observe_context: append the episode's parameters alone (CARL's visible context: every
            entry of ``steer_env.envs.episode.EPISODE_PARAMS``, constant over the episode),
            after the privileged block if both are on.
        control_hz: control frequency [Hz]; ``1 / (control_hz * dt)`` must be a whole number.
        dt: physics substep [s].
        speed_kmh: fixed forward speed [km/h]; None: the track's default, or random when
            ``speed_range_kmh`` is given.
        speed_range_kmh: (low, high) [km/h] to draw the speed per episode (uniform), or None.
        freeplay_rad: fixed freeplay e0 [steering-wheel rad]; None: drawn per episode.
        freeplay_range_rad: (low, high) of the uniform freeplay draw [rad].
        friction_nm: fixed kinetic king-pin friction M_T0K [Nm]; None: drawn per episode.
        friction_range_nm: (low, high) of the uniform friction draw [Nm].
        friction_static_ratio: M_T0S / M_T0K (>= 1; 1 = the paper's grid).
        psi_max_rad: steering lock: |psi| <= psi_max [rad]; also the angle-mode scale.
        psi_dot_max_rad_s: rate-mode scale: action 1 = this steering-wheel rate [rad/s].
        torque_max_nm: torque-mode scale: action 1 = this driver torque [Nm].
        a_y_limit_mps2: the comfort constraint: |a_y| above it is a violation [m/s^2].
        penalty_base, penalty_progress: the violation penalty is
            ``penalty_base + penalty_progress * (1 - progress)``.
        preview_m: look-ahead distances from the CG [m] at which the gate / road edges are
            observed (non-negative, increasing).
        shaping_weight: weight k of an optional potential-based shaping term (Ng, Harada &
            Russell 1999), 0 (default) = off: the reward gets ``Phi(s') - Phi(s)`` with
            ``Phi = -k |e|``, e the lateral offset of the car from the centre of the bounds
            observed ``shaping_preview_m`` ahead, and ``Phi = 0`` at an episode's end. The
            return then is ``-Jw - Phi(s_0)``: optimal policies are unchanged, exploration
            gets a dense signal towards the next gate.
        shaping_preview_m: which preview distance the shaping looks at (one of preview_m).
        reward_mode: ``"paper"`` (v0): the increments of the paper's Jw, unbounded, penalty
            ``penalty_base + penalty_progress * (1 - progress)``. ``"bounded"`` (v1): kappa is
            capped at ``1 / d_floor_m`` and a_ymax at ``a_y_limit_mps2`` in the reward, and the
            penalty is ``success_bound + penalty_base + penalty_progress * (1 - progress)``
            (``LaneChangeCore.success_bound``), so every reward is bounded and every
            successful episode returns more than every violating one. ``"log"`` (v2): the same
            capped criterion J through ``log(1 + J)``: ``r_k = -(log(1 + J_k) - log(1 +
            J_{k-1}))``, so a successful episode returns ``-log(1 + Jw)`` (a monotone function
            of Jw: the ranking of -Jw at every clearance above ``d_floor_m``) and the penalty is
            ``log(1 + success bound) + penalty_base + penalty_progress * (1 - progress)``.
        d_floor_m: bounded and log modes: the boundary distance below which kappa = 1/d is
            capped in the reward [m].
        action_scaling: ``"fixed"`` (v0): action 1 = ``psi_max_rad`` (angle) /
            ``psi_dot_max_rad_s`` (rate). ``"speed"`` (v1): action 1 = ``action_margin`` times
            the steering-wheel angle at which the linear single-track model reaches
            ``a_y_limit_mps2`` in steady state at the episode's speed (capped at psi_max; rate
            mode: that angle per ``RATE_TIME_S``); torque mode keeps ``torque_max_nm``.
        action_margin: the factor above (>= 1 leaves room for freeplay and transients).
        observation_scaling: divide each observation entry by its scale (``SENSOR_SPEC``,
            ``PREVIEW_SPEC``, ``PRIVILEGED_SPEC``, ``CONTEXT_SPEC``) so it is O(1); v1 default True.
        preview_features: ``"bounds"`` (v0): per preview distance the right / left edges of
            the bounds in force. ``"bounds+gate"`` (v1): also the right / left edges of the
            next gate (the gate in force there, else the next one ahead), which tells the
            overtaking transitions apart; shaping then aims at that gate's centre.
        residual_signal: None (off), ``"default"`` (the track's stored feasible two-pulse
            signal, ``steer_env.signals.DEFAULT_SIGNALS``) or a two-pulse tuple (t1 [s], A1
            [rad], f1 [Hz], t2 [s], A2 [rad], f2 [Hz]): angle mode only; the commanded psi is
            the signal at the step's end plus ``residual_gain`` times the action's angle.
        residual_gain: residual mode: the correction's share of the angle scale.
        gate_widen_m: curriculum: every gate edge moved outwards by this much [m] (0 = the
            standard track); changeable between episodes with ``set_curriculum``.
        terminate_on_violation: True (default): a boundary or a_y violation ends the episode
            with the penalty. False: the episode goes on; at the end ``info["jw"]`` is still
            inf and ``is_success`` False if any violation happened. A heading beyond 90
            degrees always ends the episode. What a violation then costs is
            ``penalize_violation``'s choice.
        penalize_violation: with ``terminate_on_violation=False`` only. False: the
            constrained-MDP mode (Safety-Gymnasium's convention, for CMDP methods such as
            Lagrangian PPO): no penalty in the reward, the violation's size is in
            ``info["cost"]``; the reward alone then prefers driving through the cones (a
            straight run through them returns more than every successful episode). True:
            the termination penalty is paid once, on the first violating step, and the
            episode goes on: every successful episode still returns more than every violating
            one in the capped reward modes (for those who only want episodes that do not end
            early). None (default): False, with a warning that says so.
        start_offset_range_m: start-state perturbation: the car starts laterally offset by
            U(-r, r) [m] from the first gate's centre (0 = the paper's start; the draw is
            made only when r > 0, so the random stream is unchanged otherwise). r must stay
            below ``start_offset_limit_m`` (half the first gate's width less half the car's:
            0.215 m on the ISO tracks and 0.85 m on overtaking for the default car), so every
            episode starts with the body inside the gate.
        steering: base SteeringParams (freeplay and friction are replaced per episode).
        vehicle: VehicleParams of the car.
    """

    track: str = "iso3888-2"
    corridor_m: float | None = ranged_field(None, 10.0, 2000.0, "overtaking corridor L [m]")
    action_mode: str = _choice("rate", ACTION_MODES)
    privileged: bool = _flag(False)
    observe_context: bool = _flag(False)
    control_hz: float = ranged_field(20.0, 0.5, 1000.0, "control frequency [Hz]")
    dt: float = ranged_field(1e-3, *DT_RANGE_S, "physics substep [s]")
    speed_kmh: float | None = ranged_field(None, *SPEED.limits, "fixed speed [km/h]")
    speed_range_kmh: tuple[float, float] | None = _pair(None, SPEED.limits)
    freeplay_rad: float | None = ranged_field(None, *FREEPLAY.limits, "fixed freeplay [rad]")
    freeplay_range_rad: tuple[float, float] = _pair(FREEPLAY.default_range, FREEPLAY.limits)
    friction_nm: float | None = ranged_field(None, *FRICTION.limits, "fixed M_T0K [Nm]")
    friction_range_nm: tuple[float, float] = _pair(FRICTION.default_range, FRICTION.limits)
    friction_static_ratio: float = ranged_field(1.0, *STATIC_RATIO_LIMITS, "M_T0S / M_T0K")
    psi_max_rad: float = ranged_field(4.0, 0.1, 4 * math.pi, "steering lock [rad]")
    psi_dot_max_rad_s: float = ranged_field(8.0, 0.1, 100.0, "rate-mode scale [rad/s]")
    torque_max_nm: float = ranged_field(15.0, 0.1, 200.0, "torque-mode scale [Nm]")
    a_y_limit_mps2: float = ranged_field(4.0, 0.1, 50.0, "comfort constraint [m/s^2]")
    penalty_base: float = ranged_field(100.0, 0.0, 1e9, "violation penalty, constant part")
    penalty_progress: float = ranged_field(100.0, 0.0, 1e9, "violation penalty per progress")
    preview_m: tuple[float, ...] = DEFAULT_PREVIEW_M
    shaping_weight: float = ranged_field(0.0, 0.0, 1e3, "shaping weight k")
    shaping_preview_m: float = 20.0
    reward_mode: str = _choice("paper", REWARD_MODES)
    d_floor_m: float = ranged_field(0.05, 1e-6, 1.0, "capped modes: kappa cap distance [m]")
    action_scaling: str = _choice("fixed", ACTION_SCALINGS)
    action_margin: float = ranged_field(1.25, 0.1, 10.0, "speed scaling: margin factor")
    observation_scaling: bool = _flag(False)
    preview_features: str = _choice("bounds", PREVIEW_FEATURES)
    residual_signal: str | tuple[float, ...] | None = None
    residual_gain: float = ranged_field(0.3, 0.0, 10.0, "residual share of the angle scale")
    gate_widen_m: float = ranged_field(0.0, *GATE_WIDEN_LIMITS_M, "curriculum gate widening [m]")
    terminate_on_violation: bool = _flag(True)
    penalize_violation: bool | None = None
    start_offset_range_m: float = ranged_field(0.0, 0.0, 1.0, "start offset range [m]")
    steering: SteeringParams = field(default_factory=SteeringParams)
    vehicle: VehicleParams = field(default_factory=VehicleParams)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        key = track_key(self.track, owner=f"{OWNER}.track")
        set_(self, "track", key)
        _validate_declared(self)
        # what a field's own range cannot say: checks across fields
        if self.corridor_m is not None and key != "overtaking":
            raise ValueError(f"{OWNER}.corridor_m applies to track 'overtaking' only, not "
                             f"{key!r}")
        n_sub = 1.0 / (self.control_hz * self.dt)
        if abs(n_sub - round(n_sub)) > 1e-6 * n_sub or round(n_sub) < 1:
            raise ValueError(f"{OWNER}: 1 / (control_hz * dt) = {n_sub:g} must be a whole "
                             f"number >= 1 (control_hz = {self.control_hz}, dt = {self.dt})")
        if self.speed_kmh is not None and self.speed_range_kmh is not None:
            raise ValueError(f"{OWNER}: give speed_kmh (fixed) or speed_range_kmh (random), "
                             "not both")
        fr_hi = FRICTION.limits[1] / self.friction_static_ratio
        if self.friction_nm is not None:
            check_range(OWNER, "friction_nm", self.friction_nm, 0.0, fr_hi)
        _check_pair("friction_range_nm", self.friction_range_nm, 0.0, fr_hi)
        try:
            prev = tuple(float(s) for s in self.preview_m)
        except (TypeError, ValueError):
            raise ValueError(f"{OWNER}.preview_m must be a sequence of distances [m], got "
                             f"{self.preview_m!r}") from None
        for i, s in enumerate(prev):
            check_range(OWNER, f"preview_m[{i}]", s, 0.0, 1000.0)
        if len(prev) < 1 or any(b <= a for a, b in itertools.pairwise(prev)):
            raise ValueError(f"{OWNER}.preview_m = {self.preview_m!r} must be non-empty and "
                             "strictly increasing")
        set_(self, "preview_m", prev)
        if float(self.shaping_preview_m) not in prev:
            raise ValueError(f"{OWNER}.shaping_preview_m = {self.shaping_preview_m!r} is not "
                             f"allowed: use one of preview_m = {prev}")
        set_(self, "shaping_preview_m", float(self.shaping_preview_m))
        set_(self, "residual_signal", self._check_residual())
        if not isinstance(self.steering, SteeringParams):
            raise TypeError(f"{OWNER}.steering must be a SteeringParams, got "
                            f"{type(self.steering).__name__}")
        if not isinstance(self.vehicle, VehicleParams):
            raise TypeError(f"{OWNER}.vehicle must be a VehicleParams, got "
                            f"{type(self.vehicle).__name__}")
        # after the vehicle check: the limit needs the car's width
        self._check_start_offset()
        self._check_penalize_violation()

    def _check_penalize_violation(self) -> None:
        value = self.penalize_violation
        if value is not None and not isinstance(value, (bool, np.bool_)):
            raise ValueError(f"{OWNER}.penalize_violation = {value!r} is not allowed: use None, "
                             "True or False")
        if value is not None:
            object.__setattr__(self, "penalize_violation", bool(value))
        if value is None and not self.terminate_on_violation:
            warnings.warn(
                "terminate_on_violation=False is the constrained-MDP mode: a violation is not "
                "penalised in the reward (its size is info['cost']), so driving through the "
                "cones can return more than every successful episode. Pass "
                "penalize_violation=False to say that this is meant (CMDP methods), or "
                "penalize_violation=True to pay the violation penalty once, at the first "
                "violation, and go on.", UserWarning, stacklevel=4)
    @property
    def start_offset_limit_m(self) -> float:
        """The largest start offset [m] that keeps the body inside the first gate: half the
        gate's width less half the car's (the car starts heading 0, its rear at the gate's
        start, so its clearance at reset is this less ``|offset|``)."""
        g = self.make_track().segments[0]
        return 0.5 * ((g.y_left_m - g.y_right_m) - self.vehicle.width_m)

    def _check_start_offset(self) -> None:
        """An offset drawn beyond the first gate's clearance would start the body over an edge:
        the episode would end at its first step as a violation before any action counted (reward
        0, the best return). Refused here, so every allowed draw starts feasible."""
        r = self.start_offset_range_m
        if r == 0.0:  # the paper's start: no track built
            return
        r_max = self.start_offset_limit_m
        if not r < r_max:
            raise ValueError(
                f"{OWNER}.start_offset_range_m = {r!r} is out of range: allowed [0, {r_max:.6g}) "
                f"on track {self.track!r} with a {self.vehicle.width_m:g} m wide car (half "
                "the first gate's width less half the car's: a larger offset starts the body "
                "over the gate's edge)")

    def _check_residual(self) -> tuple[float, ...] | None:
        r = self.residual_signal
        if r is None:
            return None
        if self.action_mode != "angle":
            raise ValueError(f"{OWNER}.residual_signal needs action_mode 'angle', not "
                             f"{self.action_mode!r}")
        if isinstance(r, str):
            if r != "default":
                raise ValueError(f"{OWNER}.residual_signal = {r!r} is not allowed: use None, "
                                 "'default' or a two-pulse tuple (t1, A1, f1, t2, A2, f2)")
            return DEFAULT_SIGNALS[self.track]
        try:
            vals = tuple(float(v) for v in r)
        except (TypeError, ValueError):
            raise ValueError(f"{OWNER}.residual_signal must be None, 'default' or six numbers "
                             f"(t1, A1, f1, t2, A2, f2), got {r!r}") from None
        if len(vals) != 6:
            raise ValueError(f"{OWNER}.residual_signal needs six numbers (t1, A1, f1, t2, A2, "
                             f"f2), got {len(vals)}")
        for (name, lo, hi), v in zip(TWO_PULSE_LIMITS, vals, strict=True):
            check_range(OWNER, f"residual_signal.{name}", v, lo, hi)
        return vals

    @classmethod
    def from_kwargs(cls, kwargs: Mapping[str, Any]) -> EnvConfig:
        """Build from constructor keywords; an unknown keyword is a TypeError listing the
        allowed ones."""
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(kwargs) - set(names))
        if unknown:
            # Python's own wording, which wrappers such as TorchRL's GymEnv look for
            raise TypeError(f"{OWNER}.__init__() got an unexpected keyword argument "
                            f"{unknown[0]!r} (unknown: {unknown}); allowed: "
                            f"{[*names, 'render_mode']}")
        return cls(**kwargs)

    # --- derived ---------------------------------------------------------------------------------
    @property
    def n_sub(self) -> int:
        """Kernel substeps per control step."""
        return round(1.0 / (self.control_hz * self.dt))

    @property
    def control_dt(self) -> float:
        """Duration of one control step [s]."""
        return self.n_sub * self.dt

    @property
    def mode_code(self) -> int:
        return ACTION_MODES.index(self.action_mode)

    @property
    def base_speed_kmh(self) -> float:
        """The speed of episodes without speed randomisation [km/h]."""
        return DEFAULT_SPEED_KMH[self.track] if self.speed_kmh is None else self.speed_kmh

    @property
    def draw_plan(self) -> DrawPlan:
        """How each episode's parameters are set (``DRAWN_PARAMS`` order: freeplay, kinetic
        friction, speed): fixed by a keyword, else drawn from its range, else the base speed."""
        return DrawPlan(fixed=(self.freeplay_rad, self.friction_nm, self.speed_kmh),
                        ranges=(self.freeplay_range_rad, self.friction_range_nm,
                                self.speed_range_kmh),
                        defaults=(None, None, self.base_speed_kmh),
                        static_ratio=self.friction_static_ratio)

    def psi_ay_limit_rad(self, speed_kmh: float) -> float:
        """Steering-wheel angle [rad] at which the linear single-track model reaches
        ``a_y_limit_mps2`` in steady state at ``speed_kmh`` (no freeplay or friction):
        ``p phi`` for the steered-wheel angle phi of that a_y, plus the gear's twist under the
        aligning moment, ``trail F_yf / (p K)`` with ``F_yf = m a_y l_r / L``."""
        veh, st = self.vehicle, self.steering
        v = speed_kmh / 3.6
        a = self.a_y_limit_mps2
        phi = a / (v * veh.yaw_rate_gain(v))  # yaw_rate_gain: yaw rate per wheel angle [1/s]
        f_yf = veh.mass_kg * a * veh.l_rear_m / veh.wheelbase_m
        twist = veh.trail_m * f_yf / (st.gear_ratio * st.stiffness_nm_per_rad)
        return st.gear_ratio * phi + twist

    def action_scale(self, speed_kmh: float) -> float:
        """What action 1.0 means at ``speed_kmh``: rad (angle), rad/s (rate) or Nm (torque);
        in residual mode, the correction's scale [rad]."""
        if self.action_mode == "torque":
            return self.torque_max_nm
        if self.action_scaling == "fixed":
            angle = self.psi_max_rad
            rate = self.psi_dot_max_rad_s
        else:
            angle = min(self.psi_max_rad, self.action_margin * self.psi_ay_limit_rad(speed_kmh))
            rate = angle / RATE_TIME_S
        if self.action_mode == "rate":
            return rate
        return angle * self.residual_gain if self.residual_signal is not None else angle

    @property
    def max_episode_steps(self) -> int:
        """The most control steps an episode lasts: the kernel's time limit (twice the nominal
        manoeuvre time T, ``steer_env.batch.TIME_LIMIT_FACTOR``) at the slowest configured
        speed, in control steps (a run ends at the first substep with t >= the limit)."""
        v_min = self.speed_range_kmh[0] if self.speed_range_kmh is not None else \
            self.base_speed_kmh
        limit = TIME_LIMIT_FACTOR * self.make_track().nominal_time_s(v_min)
        return math.ceil((limit - 1e-9) / self.control_dt)

    def make_track(self) -> Track:
        if self.track == "overtaking" and self.corridor_m is not None:
            return overtaking(corridor_m=self.corridor_m, width_m=self.vehicle.width_m)
        return get_track(self.track, width_m=self.vehicle.width_m)

    @property
    def obs_dim(self) -> int:
        return (N_SENSOR + self.n_preview_features * len(self.preview_m)
                + (N_PRIVILEGED if self.privileged else 0)
                + (N_CONTEXT if self.observe_context else 0))

    @property
    def context_slice(self) -> slice:
        """Where the context block (``EPISODE_PARAMS``, constant over an episode) sits in the
        observation (empty without ``observe_context``)."""
        end = self.obs_dim
        return slice(end - N_CONTEXT, end) if self.observe_context else slice(end, end)

    @property
    def n_preview_features(self) -> int:
        """Observation entries per preview distance: 2 (bounds) or 4 (bounds and next gate)."""
        return 2 if self.preview_features == "bounds" else 4

    def _entries(self) -> list[tuple[str, ObsEntry]]:
        """Every observation entry in order, with its name."""
        out = [(e.name, e) for e in SENSOR_SPEC]
        for s in self.preview_m:
            out += [(e.name.format(s=f"{s:g}"), e)
                    for e in PREVIEW_SPEC[:self.n_preview_features]]
        if self.privileged:
            out += [(e.name, e) for e in PRIVILEGED_SPEC]
        if self.observe_context:
            out += [(e.name, e) for e in CONTEXT_SPEC]
        return out

    @property
    def observation_names(self) -> list[str]:
        """Name of every observation entry, in order."""
        return [name for name, _ in self._entries()]

    @property
    def observation_bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(low, high) in SI units; observations are clipped into them (then scaled). The
        configuration sets two: ``psi`` (±psi_max_rad) and ``psi_dot`` (±psi_dot_max_rad_s in
        rate mode, psi_max / RATE_TIME_S with speed scaling; ±2 psi_max control_hz in angle
        mode; ±TORQUE_PSI_DOT_BOUND_RAD_S in torque mode)."""
        if self.action_mode == "torque":
            psid_b = TORQUE_PSI_DOT_BOUND_RAD_S
        elif self.action_mode == "rate":
            psid_b = (self.psi_max_rad / RATE_TIME_S if self.action_scaling == "speed"
                      else self.psi_dot_max_rad_s)
        else:
            psid_b = 2.0 * self.psi_max_rad * self.control_hz
        named = {"psi": (-self.psi_max_rad, self.psi_max_rad), "psi_dot": (-psid_b, psid_b)}
        bounds = [named[e.bounds] if isinstance(e.bounds, str) else e.bounds
                  for _, e in self._entries()]
        lo, hi = zip(*bounds, strict=True)
        return np.array(lo, dtype=np.float64), np.array(hi, dtype=np.float64)

    @property
    def observation_scale(self) -> NDArray[np.float64]:
        """(obs_dim,) SI units per unit of observation: ``obs * scale`` is in SI units (all
        ones without ``observation_scaling``)."""
        if not self.observation_scaling:
            return np.ones(self.obs_dim)
        return np.array([e.scale for _, e in self._entries()], dtype=np.float64)

    @property
    def observation_space(self) -> spaces.Box:
        """The observation space (the scaled bounds, float32)."""
        lo, hi = self.observation_bounds
        inv = 1.0 / self.observation_scale
        return spaces.Box((lo * inv).astype(np.float32), (hi * inv).astype(np.float32),
                          dtype=np.float32)

    @property
    def action_space(self) -> spaces.Box:
        """The action space: one entry in [-1, 1] (scaled by ``action_scale``)."""
        return spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
