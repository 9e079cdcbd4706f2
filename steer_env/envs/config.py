"""The lane-change envs' configuration: every constructor keyword (``EnvConfig``), the
observation layout and scales, the randomised episode parameters and the reset options.

Nothing here steps the physics: :mod:`steer_env.envs.step` holds the compiled step functions,
:mod:`steer_env.envs.core` the batch that runs them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from steer_env.params import (
    SPEED_RANGE_KMH,
    SteeringParams,
    VehicleParams,
    check_dt,
    check_range,
)
from steer_env.signals import DEFAULT_SIGNALS
from steer_env.tracks import DEFAULT_SPEED_KMH, Track, get_track, overtaking

OWNER = "LaneChangeEnv"
ACTION_MODES = ("rate", "angle", "torque")
MODE_RATE, MODE_ANGLE, MODE_TORQUE = 0, 1, 2
TRACK_NAMES = ("iso3888-2", "iso3888-1", "overtaking")
# Hard limits of SteeringParams (freeplay, friction) that the env's ranges must respect.
FREEPLAY_LIMITS_RAD = (0.0, 0.5)
FRICTION_LIMITS_NM = (0.0, 500.0)
OPTION_KEYS = ("freeplay_rad", "friction_nm", "friction_static_nm", "speed_kmh")
DEFAULT_PREVIEW_M = (0.0, 5.0, 10.0, 15.0, 20.0, 30.0, 45.0, 60.0)
REWARD_MODES = ("paper", "bounded")
ACTION_SCALINGS = ("fixed", "speed")
PREVIEW_FEATURES = ("bounds", "bounds+gate")
# speed-scaled rate mode: action 1 moves psi by the angle scale in this time [s]
RATE_TIME_S = 0.25
# torque mode has no kinematic bound on psi_dot: the reward bound assumes |psi_dot| <= this
# (the observation's psi_dot bound in torque mode) [rad/s]
TORQUE_PSI_DOT_BOUND_RAD_S = 50.0

# --- observation layout --------------------------------------------------------------------------
SENSOR_NAMES = (
    "psi_rad",  # steering-wheel angle
    "psi_dot_rad_s",  # steering-wheel rate
    "yaw_rate_rad_s",
    "a_y_mps2",  # lateral acceleration
    "heading_rad",  # yaw relative to the track's X axis
    "y_m",  # lateral position of the CG in the track frame
    "speed_mps",
    "progress",  # 0..1 along the track (furthest reached)
)
PRIVILEGED_NAMES = (
    "phi_rad",  # steered-wheel angle
    "phi_dot_rad_s",
    "v_y_mps",  # lateral velocity of the CG
    "m_phi_nm",  # aligning moment about the king-pins
    "d_m",  # boundary distance (inf -> clipped to the bound)
    "freeplay_rad",
    "friction_kinetic_nm",
    "friction_static_nm",
    "stuck",  # 1.0 when the steered wheels are stuck (phi_dot == 0 exactly)
)
N_SENSOR = len(SENSOR_NAMES)
N_PRIVILEGED = len(PRIVILEGED_NAMES)
# With ``observation_scaling=True`` every entry is divided by its scale (SI units per unit of
# observation), so a policy sees O(1) numbers; ``observation_scale()`` turns them back into SI.
SENSOR_SCALES = (1.0, 5.0, 0.5, 4.0, 0.25, 3.5, 25.0, 1.0)
PREVIEW_SCALE_M = 3.5
PRIVILEGED_SCALES = (0.05, 1.0, 1.0, 50.0, 5.0, 0.1, 10.0, 10.0, 1.0)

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
    "freeplay_rad",
    "friction_kinetic_nm",
    "friction_static_nm",
    "speed_kmh",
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
            (``LaneChangeBatch.success_bound``), so every reward is bounded and every
            successful episode returns more than every violating one.
        d_floor_m: bounded mode: the boundary distance below which kappa = 1/d is capped [m].
        action_scaling: ``"fixed"`` (v0): action 1 = ``psi_max_rad`` (angle) /
            ``psi_dot_max_rad_s`` (rate). ``"speed"`` (v1): action 1 = ``action_margin`` times
            the steering-wheel angle at which the linear single-track model reaches
            ``a_y_limit_mps2`` in steady state at the episode's speed (capped at psi_max; rate
            mode: that angle per ``RATE_TIME_S``); torque mode keeps ``torque_max_nm``.
        action_margin: the factor above (>= 1 leaves room for freeplay and transients).
        observation_scaling: divide each observation entry by its scale (``SENSOR_SCALES``,
            ``PREVIEW_SCALE_M``, ``PRIVILEGED_SCALES``) so it is O(1); v1 default True.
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
            with the penalty. False (constrained RL, Safety-Gymnasium's convention): the
            episode goes on, without a penalty, and ``info["cost"]`` carries the violation;
            at the end ``info["jw"]`` is still inf and ``is_success`` False if any violation
            happened. A heading beyond 90 degrees always ends the episode.
        start_offset_range_m: start-state perturbation: the car starts laterally offset by
            U(-r, r) [m] from the first gate's centre (0 = the paper's start; the draw is
            made only when r > 0, so the random stream is unchanged otherwise).
        steering: base SteeringParams (freeplay and friction are replaced per episode).
        vehicle: VehicleParams of the car.
    """

    track: str = "iso3888-2"
    corridor_m: float | None = None
    action_mode: str = "rate"
    privileged: bool = False
    control_hz: float = 20.0
    dt: float = 1e-3
    speed_kmh: float | None = None
    speed_range_kmh: tuple[float, float] | None = None
    freeplay_rad: float | None = None
    freeplay_range_rad: tuple[float, float] = (0.0, 0.10)
    friction_nm: float | None = None
    friction_range_nm: tuple[float, float] = (0.0, 8.10)
    friction_static_ratio: float = 1.0
    psi_max_rad: float = 4.0
    psi_dot_max_rad_s: float = 8.0
    torque_max_nm: float = 15.0
    a_y_limit_mps2: float = 4.0
    penalty_base: float = 100.0
    penalty_progress: float = 100.0
    preview_m: tuple[float, ...] = DEFAULT_PREVIEW_M
    shaping_weight: float = 0.0
    shaping_preview_m: float = 20.0
    reward_mode: str = "paper"
    d_floor_m: float = 0.05
    action_scaling: str = "fixed"
    action_margin: float = 1.25
    observation_scaling: bool = False
    preview_features: str = "bounds"
    residual_signal: str | tuple[float, ...] | None = None
    residual_gain: float = 0.3
    gate_widen_m: float = 0.0
    terminate_on_violation: bool = True
    start_offset_range_m: float = 0.0
    steering: SteeringParams = field(default_factory=SteeringParams)
    vehicle: VehicleParams = field(default_factory=VehicleParams)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        key = str(self.track).lower().replace("_", "-")
        if key not in TRACK_NAMES:
            raise ValueError(f"{OWNER}.track = {self.track!r} is unknown: allowed {TRACK_NAMES}")
        set_(self, "track", key)
        if self.corridor_m is not None:
            if key != "overtaking":
                raise ValueError(f"{OWNER}.corridor_m applies to track 'overtaking' only, "
                                 f"not {key!r}")
            set_(self, "corridor_m", check_range(OWNER, "corridor_m", self.corridor_m, 10.0,
                                                 2000.0))
        if self.action_mode not in ACTION_MODES:
            raise ValueError(f"{OWNER}.action_mode = {self.action_mode!r} is not allowed: use "
                             f"one of {ACTION_MODES}")
        if not isinstance(self.privileged, (bool, np.bool_)):
            raise ValueError(f"{OWNER}.privileged must be a bool, got {self.privileged!r}")
        set_(self, "privileged", bool(self.privileged))
        set_(self, "dt", check_dt(self.dt))
        set_(self, "control_hz", check_range(OWNER, "control_hz", self.control_hz, 0.5, 1000.0))
        n_sub = 1.0 / (self.control_hz * self.dt)
        if abs(n_sub - round(n_sub)) > 1e-6 * n_sub or round(n_sub) < 1:
            raise ValueError(f"{OWNER}: 1 / (control_hz * dt) = {n_sub:g} must be a whole "
                             f"number >= 1 (control_hz = {self.control_hz}, dt = {self.dt})")
        if self.speed_kmh is not None:
            if self.speed_range_kmh is not None:
                raise ValueError(f"{OWNER}: give speed_kmh (fixed) or speed_range_kmh (random), "
                                 "not both")
            set_(self, "speed_kmh", check_range(OWNER, "speed_kmh", self.speed_kmh,
                                                *SPEED_RANGE_KMH))
        if self.speed_range_kmh is not None:
            set_(self, "speed_range_kmh", _check_pair("speed_range_kmh", self.speed_range_kmh,
                                                      *SPEED_RANGE_KMH))
        if self.freeplay_rad is not None:
            set_(self, "freeplay_rad", check_range(OWNER, "freeplay_rad", self.freeplay_rad,
                                                   *FREEPLAY_LIMITS_RAD))
        set_(self, "freeplay_range_rad", _check_pair("freeplay_range_rad",
                                                     self.freeplay_range_rad,
                                                     *FREEPLAY_LIMITS_RAD))
        ratio = check_range(OWNER, "friction_static_ratio", self.friction_static_ratio, 1.0,
                            10.0)
        set_(self, "friction_static_ratio", ratio)
        fr_hi = FRICTION_LIMITS_NM[1] / ratio
        if self.friction_nm is not None:
            set_(self, "friction_nm", check_range(OWNER, "friction_nm", self.friction_nm, 0.0,
                                                  fr_hi))
        set_(self, "friction_range_nm", _check_pair("friction_range_nm", self.friction_range_nm,
                                                    0.0, fr_hi))
        set_(self, "psi_max_rad", check_range(OWNER, "psi_max_rad", self.psi_max_rad, 0.1,
                                              4 * math.pi))
        set_(self, "psi_dot_max_rad_s", check_range(OWNER, "psi_dot_max_rad_s",
                                                    self.psi_dot_max_rad_s, 0.1, 100.0))
        set_(self, "torque_max_nm", check_range(OWNER, "torque_max_nm", self.torque_max_nm, 0.1,
                                                200.0))
        set_(self, "a_y_limit_mps2", check_range(OWNER, "a_y_limit_mps2", self.a_y_limit_mps2,
                                                 0.1, 50.0))
        set_(self, "penalty_base", check_range(OWNER, "penalty_base", self.penalty_base, 0.0,
                                               1e9))
        set_(self, "penalty_progress", check_range(OWNER, "penalty_progress",
                                                   self.penalty_progress, 0.0, 1e9))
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
        set_(self, "shaping_weight", check_range(OWNER, "shaping_weight", self.shaping_weight,
                                                 0.0, 1e3))
        if float(self.shaping_preview_m) not in prev:
            raise ValueError(f"{OWNER}.shaping_preview_m = {self.shaping_preview_m!r} is not "
                             f"allowed: use one of preview_m = {prev}")
        set_(self, "shaping_preview_m", float(self.shaping_preview_m))
        for name, allowed in (("reward_mode", REWARD_MODES), ("action_scaling", ACTION_SCALINGS),
                              ("preview_features", PREVIEW_FEATURES)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{OWNER}.{name} = {getattr(self, name)!r} is not allowed: use "
                                 f"one of {allowed}")
        set_(self, "d_floor_m", check_range(OWNER, "d_floor_m", self.d_floor_m, 1e-3, 1.0))
        set_(self, "action_margin", check_range(OWNER, "action_margin", self.action_margin,
                                                0.1, 10.0))
        if not isinstance(self.observation_scaling, (bool, np.bool_)):
            raise ValueError(f"{OWNER}.observation_scaling must be a bool, got "
                             f"{self.observation_scaling!r}")
        set_(self, "observation_scaling", bool(self.observation_scaling))
        if not isinstance(self.terminate_on_violation, (bool, np.bool_)):
            raise ValueError(f"{OWNER}.terminate_on_violation must be a bool, got "
                             f"{self.terminate_on_violation!r}")
        set_(self, "terminate_on_violation", bool(self.terminate_on_violation))
        set_(self, "residual_signal", self._check_residual())
        set_(self, "residual_gain", check_range(OWNER, "residual_gain", self.residual_gain,
                                                0.0, 10.0))
        set_(self, "gate_widen_m", check_range(OWNER, "gate_widen_m", self.gate_widen_m, 0.0,
                                               5.0))
        set_(self, "start_offset_range_m", check_range(OWNER, "start_offset_range_m",
                                                       self.start_offset_range_m, 0.0, 1.0))
        if not isinstance(self.steering, SteeringParams):
            raise TypeError(f"{OWNER}.steering must be a SteeringParams, got "
                            f"{type(self.steering).__name__}")
        if not isinstance(self.vehicle, VehicleParams):
            raise TypeError(f"{OWNER}.vehicle must be a VehicleParams, got "
                            f"{type(self.vehicle).__name__}")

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
        for name, v, lo, hi in zip(("t1", "A1", "f1", "t2", "A2", "f2"), vals,
                                   (0, -10, 0.01, 0, -10, 0.01), (600, 10, 20, 600, 10, 20),
                                   strict=True):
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

    def make_track(self) -> Track:
        if self.track == "overtaking" and self.corridor_m is not None:
            return overtaking(corridor_m=self.corridor_m, width_m=self.vehicle.width_m)
        return get_track(self.track, width_m=self.vehicle.width_m)

    @property
    def obs_dim(self) -> int:
        return (N_SENSOR + self.n_preview_features * len(self.preview_m)
                + (N_PRIVILEGED if self.privileged else 0))

    @property
    def n_preview_features(self) -> int:
        """Observation entries per preview distance: 2 (bounds) or 4 (bounds and next gate)."""
        return 2 if self.preview_features == "bounds" else 4

    def observation_names(self) -> list[str]:
        """Name of every observation entry, in order."""
        names = list(SENSOR_NAMES)
        for s in self.preview_m:
            names += [f"preview_{s:g}m_right_m", f"preview_{s:g}m_left_m"]
            if self.n_preview_features == 4:
                names += [f"preview_{s:g}m_gate_right_m", f"preview_{s:g}m_gate_left_m"]
        if self.privileged:
            names += list(PRIVILEGED_NAMES)
        return names

    def observation_bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(low, high) in SI units; observations are clipped into them (then scaled)."""
        if self.action_mode == "torque":
            psi_b, psid_b = self.psi_max_rad, TORQUE_PSI_DOT_BOUND_RAD_S
        elif self.action_mode == "rate":
            psi_b, psid_b = self.psi_max_rad, self.psi_dot_max_rad_s
        else:
            psi_b, psid_b = self.psi_max_rad, 2.0 * self.psi_max_rad * self.control_hz
        if self.action_mode == "rate" and self.action_scaling == "speed":
            psid_b = self.psi_max_rad / RATE_TIME_S
        hi = [psi_b, psid_b, 3.0, 20.0, 0.5 * math.pi, 20.0, SPEED_RANGE_KMH[1] / 3.6, 1.0]
        lo = [-psi_b, -psid_b, -3.0, -20.0, -0.5 * math.pi, -20.0, 0.0, 0.0]
        n_prev = self.n_preview_features * len(self.preview_m)
        lo += [-25.0] * n_prev
        hi += [25.0] * n_prev
        if self.privileged:
            lo += [-1.0, -20.0, -20.0, -500.0, -5.0, 0.0, 0.0, 0.0, 0.0]
            hi += [1.0, 20.0, 20.0, 500.0, 10.0, FREEPLAY_LIMITS_RAD[1], FRICTION_LIMITS_NM[1],
                   FRICTION_LIMITS_NM[1], 1.0]
        return np.array(lo, dtype=np.float64), np.array(hi, dtype=np.float64)

    def observation_scale(self) -> NDArray[np.float64]:
        """(obs_dim,) SI units per unit of observation: ``obs * scale`` is in SI units (all
        ones without ``observation_scaling``)."""
        if not self.observation_scaling:
            return np.ones(self.obs_dim)
        sc = [*SENSOR_SCALES, *[PREVIEW_SCALE_M] * (self.n_preview_features
                                                    * len(self.preview_m))]
        if self.privileged:
            sc += list(PRIVILEGED_SCALES)
        return np.array(sc, dtype=np.float64)

    def observation_space(self) -> spaces.Box:
        lo, hi = self.observation_bounds()
        inv = 1.0 / self.observation_scale()
        return spaces.Box((lo * inv).astype(np.float32), (hi * inv).astype(np.float32),
                          dtype=np.float32)

    @staticmethod
    def action_space() -> spaces.Box:
        return spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)


@dataclass(frozen=True)
class EpisodeParams:
    """The randomised parameters of one episode (SI units)."""

    freeplay_rad: float
    friction_kinetic_nm: float
    friction_static_nm: float
    speed_kmh: float

    def as_info(self) -> dict[str, float]:
        return {"freeplay_rad": self.freeplay_rad,
                "friction_kinetic_nm": self.friction_kinetic_nm,
                "friction_static_nm": self.friction_static_nm, "speed_kmh": self.speed_kmh}


def check_options(options: Mapping[str, Any] | None, extra: Sequence[str] = ()) -> dict[str, Any]:
    """Validate the keys of ``reset(options=...)``; unknown keys are a ValueError."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(f"reset options must be a dict, got {type(options).__name__}")
    allowed = (*OPTION_KEYS, *extra)
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ValueError(f"reset options {unknown} are unknown; allowed: {list(allowed)}")
    return dict(options)


# the hard limits of each reset option's value (static friction must also be >= kinetic)
OPTION_LIMITS = {"freeplay_rad": FREEPLAY_LIMITS_RAD, "friction_nm": FRICTION_LIMITS_NM,
                 "friction_static_nm": FRICTION_LIMITS_NM, "speed_kmh": SPEED_RANGE_KMH}


def check_option_value(key: str, value: Any, owner: str = "reset options") -> float | None:
    """One option value checked against its limits (None = draw as usual); booleans are not
    numbers here."""
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        lo, hi = OPTION_LIMITS[key]
        raise ValueError(f"{owner}.{key} must be a number in [{lo}, {hi}], got {value!r}")
    return check_range(owner, key, value, *OPTION_LIMITS[key])


def draw_episode(
    rng: np.random.Generator, cfg: EnvConfig, options: Mapping[str, Any] | None = None
) -> EpisodeParams:
    """Draw one episode's parameters from ``rng`` (three uniforms, always consumed in the same
    order, so the stream does not depend on which values are fixed), then apply the
    constructor's fixed values and ``options`` (already key-checked) on top."""
    u0, u1, u2 = rng.random(3).tolist()
    opts = options or {}
    lo, hi = cfg.freeplay_range_rad
    freeplay = lo + (hi - lo) * u0 if cfg.freeplay_rad is None else cfg.freeplay_rad
    lo, hi = cfg.friction_range_nm
    friction = lo + (hi - lo) * u1 if cfg.friction_nm is None else cfg.friction_nm
    if cfg.speed_range_kmh is not None:
        lo, hi = cfg.speed_range_kmh
        speed = lo + (hi - lo) * u2
    else:
        speed = cfg.base_speed_kmh
    if not opts:
        static = min(friction * cfg.friction_static_ratio, FRICTION_LIMITS_NM[1])
        return EpisodeParams(freeplay, friction, static, speed)
    if opts.get("freeplay_rad") is not None:
        freeplay = check_option_value("freeplay_rad", opts["freeplay_rad"])
    if opts.get("friction_nm") is not None:
        friction = check_option_value("friction_nm", opts["friction_nm"])
    if opts.get("speed_kmh") is not None:
        speed = check_option_value("speed_kmh", opts["speed_kmh"])
    if opts.get("friction_static_nm") is not None:
        static = check_option_value("friction_static_nm", opts["friction_static_nm"])
        if static < friction:
            raise ValueError(f"reset options.friction_static_nm = {static!r} is below the "
                             f"episode's kinetic friction {friction!r} Nm: static friction "
                             "must be >= kinetic")
    else:
        static = min(friction * cfg.friction_static_ratio, FRICTION_LIMITS_NM[1])
    return EpisodeParams(float(freeplay), float(friction), float(static), float(speed))


