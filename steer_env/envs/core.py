"""Shared machinery of the lane-change environments: configuration, episode parameters,
actions, observation, reward and info.

The single env (:mod:`steer_env.envs.lane_change`), the native Gymnasium vector env
(:mod:`steer_env.envs.vector`) and the stable-baselines3 adapter (:mod:`steer_env.envs.sb3`) are
thin front ends over :class:`LaneChangeBatch`, a batch of ``B`` rows of the one numba kernel
(``B = 1`` for the single env). Everything that decides what an agent sees or is paid lives
here, once, so the three front ends agree bitwise for the same seeds and actions.

Per control step (``1 / control_hz`` s, ``n_sub`` kernel substeps of ``dt``):

1. :func:`actions_to_inputs` turns the actions in [-1, 1] into the kernel's input (the
   steering-wheel angle at the end of the step, or the driver torque), applying the steering
   lock;
2. ``kernel.run_serial`` / ``kernel.run_parallel`` integrates the rows (a row that is done is
   frozen by the kernel);
3. :func:`post_step` computes the reward (Jw increments, penalty on a violation), the
   terminated / truncated flags, the Jw terms and the observation.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
from gymnasium import spaces
from numba import njit
from numpy.typing import NDArray

from steer_env import kernel as K
from steer_env.batch import PARALLEL_MIN_ROWS, KernelBatch, RunSpec, pack_params
from steer_env.params import (
    SPEED_RANGE_KMH,
    CriterionParams,
    SteeringParams,
    VehicleParams,
    check_dt,
    check_range,
)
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

INFO_FLOAT_KEYS = (
    "jw_so_far",
    "jw_steering",
    "jw_precision",
    "jw_comfort",
    "d_m",
    "a_y_mps2",
    "progress",
    "t_s",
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
        if not isinstance(self.steering, SteeringParams):
            raise TypeError(f"{OWNER}.steering must be a SteeringParams, got "
                            f"{type(self.steering).__name__}")
        if not isinstance(self.vehicle, VehicleParams):
            raise TypeError(f"{OWNER}.vehicle must be a VehicleParams, got "
                            f"{type(self.vehicle).__name__}")

    @classmethod
    def from_kwargs(cls, kwargs: Mapping[str, Any]) -> EnvConfig:
        """Build from constructor keywords; an unknown keyword is a TypeError listing the
        allowed ones."""
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(kwargs) - set(names))
        if unknown:
            raise TypeError(f"{OWNER} got unknown keyword argument(s) {unknown}; allowed: "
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

    def make_track(self) -> Track:
        if self.track == "overtaking" and self.corridor_m is not None:
            return overtaking(corridor_m=self.corridor_m, width_m=self.vehicle.width_m)
        return get_track(self.track, width_m=self.vehicle.width_m)

    @property
    def obs_dim(self) -> int:
        return N_SENSOR + 2 * len(self.preview_m) + (N_PRIVILEGED if self.privileged else 0)

    def observation_names(self) -> list[str]:
        """Name of every observation entry, in order."""
        names = list(SENSOR_NAMES)
        for s in self.preview_m:
            names += [f"preview_{s:g}m_right_m", f"preview_{s:g}m_left_m"]
        if self.privileged:
            names += list(PRIVILEGED_NAMES)
        return names

    def observation_bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(low, high) of the observation Box; observations are clipped into it."""
        if self.action_mode == "torque":
            psi_b, psid_b = self.psi_max_rad, 50.0
        elif self.action_mode == "rate":
            psi_b, psid_b = self.psi_max_rad, self.psi_dot_max_rad_s
        else:
            psi_b, psid_b = self.psi_max_rad, 2.0 * self.psi_max_rad * self.control_hz
        hi = [psi_b, psid_b, 3.0, 20.0, 0.5 * math.pi, 20.0, SPEED_RANGE_KMH[1] / 3.6, 1.0]
        lo = [-psi_b, -psid_b, -3.0, -20.0, -0.5 * math.pi, -20.0, 0.0, 0.0]
        lo += [-25.0] * (2 * len(self.preview_m))
        hi += [25.0] * (2 * len(self.preview_m))
        if self.privileged:
            lo += [-1.0, -20.0, -20.0, -500.0, -5.0, 0.0, 0.0, 0.0, 0.0]
            hi += [1.0, 20.0, 20.0, 500.0, 10.0, FREEPLAY_LIMITS_RAD[1], FRICTION_LIMITS_NM[1],
                   FRICTION_LIMITS_NM[1], 1.0]
        return np.array(lo, dtype=np.float64), np.array(hi, dtype=np.float64)

    def observation_space(self) -> spaces.Box:
        lo, hi = self.observation_bounds()
        return spaces.Box(lo.astype(np.float32), hi.astype(np.float32), dtype=np.float32)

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
        freeplay = check_range("reset options", "freeplay_rad", opts["freeplay_rad"],
                               *FREEPLAY_LIMITS_RAD)
    if opts.get("friction_nm") is not None:
        friction = check_range("reset options", "friction_nm", opts["friction_nm"],
                               *FRICTION_LIMITS_NM)
    if opts.get("speed_kmh") is not None:
        speed = check_range("reset options", "speed_kmh", opts["speed_kmh"], *SPEED_RANGE_KMH)
    if opts.get("friction_static_nm") is not None:
        static = check_range("reset options", "friction_static_nm", opts["friction_static_nm"],
                             friction, FRICTION_LIMITS_NM[1])
    else:
        static = min(friction * cfg.friction_static_ratio, FRICTION_LIMITS_NM[1])
    return EpisodeParams(float(freeplay), float(friction), float(static), float(speed))


_FAILURE_NAMES = K.FAILURE_NAMES


# --- numba: actions, reward, observation ---------------------------------------------------------
_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}


# Scalar settings of the numba functions, packed into one float64 array ``C`` (fewer arguments
# make the per-step dispatch cheaper).
C_MODE, C_SCALE, C_PSI_MAX, C_CONTROL_DT, C_PEN_BASE, C_PEN_EXTRA, C_PRIVILEGED = range(7)
NC = 7
# Columns of the per-row step output ``OUT`` (B, NO) float64: reward, flags (1.0 / 0.0), then
# the state part of ``info`` (O_INFO.. in the order of INFO_STATE_KEYS) and the failure code.
O_REWARD, O_TERMINATED, O_TRUNCATED = 0, 1, 2
O_INFO = 3
INFO_STATE_KEYS = INFO_FLOAT_KEYS[:8]  # jw_so_far .. t_s
O_FAIL = O_INFO + len(INFO_STATE_KEYS)
NO = O_FAIL + 1


@njit(**_JIT)
def actions_to_inputs(S, a, C, ACTIVE, U):
    """Actions ``a`` (B,) in [-1, 1] -> kernel inputs ``U`` (B, 1); ``ACTIVE`` (B,) <- the
    rows not done yet.

    Finite actions outside [-1, 1] saturate. rate: psi at the step end = psi + a*scale*h,
    held within the lock +-psi_max; angle: a*psi_max; torque: a*scale [Nm]. Returns the index
    of the first non-finite action, or -1.
    """
    mode = int(C[C_MODE])
    scale = C[C_SCALE]
    psi_max = C[C_PSI_MAX]
    h = C[C_CONTROL_DT]
    for b in range(a.shape[0]):
        x = a[b]
        if not math.isfinite(x):
            return b
        ACTIVE[b] = S[b, K.S_DONE] == 0.0
        x = min(max(x, -1.0), 1.0)
        if mode == MODE_RATE:
            u = S[b, K.S_PSI] + x * scale * h
            U[b, 0] = min(max(u, -psi_max), psi_max)
        elif mode == MODE_ANGLE:
            U[b, 0] = x * psi_max
        else:
            U[b, 0] = x * scale
    return -1


@njit(**_JIT)
def _clip(v, lo, hi):
    if v < lo:
        return lo
    if v > hi:
        return hi
    return v


@njit(**_JIT)
def observe_row(st, pr, seg, nseg, preview, privileged, bounds, out):
    """The observation of one row (layout: SENSOR_NAMES, preview pairs, PRIVILEGED_NAMES),
    clipped into ``bounds`` (2, obs_dim) = (low, high)."""
    lo = bounds[0]
    hi = bounds[1]
    y = st[K.S_Y]
    out[0] = _clip(st[K.S_PSI], lo[0], hi[0])
    out[1] = _clip(st[K.S_PSI_DOT], lo[1], hi[1])
    out[2] = _clip(st[K.S_R], lo[2], hi[2])
    out[3] = _clip(st[K.S_AY], lo[3], hi[3])
    out[4] = _clip(st[K.S_YAW], lo[4], hi[4])
    out[5] = _clip(y, lo[5], hi[5])
    out[6] = _clip(pr[K.P_V], lo[6], hi[6])
    out[7] = _clip(st[K.S_PROGRESS], lo[7], hi[7])
    x = st[K.S_X]
    n = preview.shape[0]
    for j in range(n):
        xp = x + preview[j]
        k = nseg - 1  # past the last segment: keep the finish gate's edges
        for i in range(nseg):
            if xp <= seg[i, 1]:
                k = i  # in force at xp, or the next bounded segment ahead of it
                break
        o = N_SENSOR + 2 * j
        out[o] = _clip(seg[k, 2] - y, lo[o], hi[o])
        out[o + 1] = _clip(seg[k, 3] - y, lo[o + 1], hi[o + 1])
    if privileged:
        o = N_SENSOR + 2 * n
        vals = (st[K.S_PHI], st[K.S_PHI_DOT], st[K.S_VY], st[K.S_MPHI], st[K.S_D],
                pr[K.P_FREEPLAY], pr[K.P_MK], pr[K.P_MS],
                1.0 if st[K.S_PHI_DOT] == 0.0 else 0.0)
        for i in range(N_PRIVILEGED):
            out[o + i] = _clip(vals[i], lo[o + i], hi[o + i])


@njit(**_JIT)
def _info_row(st, terms, out):
    """The state part of the info (INFO_STATE_KEYS) and the failure code into ``out``."""
    out[O_INFO] = terms[0] + terms[1] + terms[2]
    out[O_INFO + 1] = terms[0]
    out[O_INFO + 2] = terms[1]
    out[O_INFO + 3] = terms[2]
    out[O_INFO + 4] = st[K.S_D]
    out[O_INFO + 5] = st[K.S_AY]
    out[O_INFO + 6] = st[K.S_PROGRESS]
    out[O_INFO + 7] = st[K.S_T]
    out[O_FAIL] = st[K.S_FAIL]


@njit(**_JIT)
def observe_reset(S, P, SEG, NSEG, rows, preview, C, bounds, TERMS, OBS, OUT):
    """After a reset of the rows where ``rows`` is True: TERMS and OUT's reward / flags <- 0,
    OUT's info part and the observations OBS (B, obs_dim) float32."""
    privileged = C[C_PRIVILEGED] != 0.0
    for b in range(S.shape[0]):
        if rows[b]:
            TERMS[b, :] = 0.0
            OUT[b, :] = 0.0
            _info_row(S[b], TERMS[b], OUT[b])
            observe_row(S[b], P[b], SEG[b], NSEG[b], preview, privileged, bounds, OBS[b])


@njit(**_JIT)
def post_step(S, P, SEG, NSEG, W, TN, ACTIVE, TERMS, preview, C, bounds, OBS, OUT):
    """After the kernel step: Jw terms, reward, episode-end flags and observation per row.

    ``W`` (B, 3) weights, ``TN`` (B,) nominal times T [s]. ``TERMS`` (B, 3) holds the terms
    after the previous step (0 after a reset) and is updated. ``OUT`` (B, NO) <- reward,
    terminated, truncated (1.0 / 0.0), and the info part (``_info_row``). Reward:
    ``-(J_k - J_{k-1})`` with ``J = sum(TERMS)``; on the step that ends in a violation
    (boundary, a_y, heading) the precision increment is replaced by the penalty
    ``pen_base + pen_extra * (1 - progress)``. Rows not ACTIVE (already done before the step)
    get reward 0.
    """
    pen_base = C[C_PEN_BASE]
    pen_extra = C[C_PEN_EXTRA]
    privileged = C[C_PRIVILEGED] != 0.0
    for b in range(S.shape[0]):
        st = S[b]
        j_prev = TERMS[b, 0] + TERMS[b, 1] + TERMS[b, 2]
        t0 = W[b, 0] / TN[b] * st[K.S_INT_PSIDOT2]
        t1 = W[b, 1] * st[K.S_KMAX2]
        t2 = W[b, 2] * st[K.S_AYMAX] * st[K.S_AYMAX]
        done = st[K.S_DONE] != 0.0
        code = int(st[K.S_FAIL])
        r = 0.0
        if ACTIVE[b]:
            if done and code != K.FAIL_NONE and code != K.FAIL_TIME_LIMIT:
                pen = pen_base + pen_extra * (1.0 - st[K.S_PROGRESS])
                r = -((t0 - TERMS[b, 0]) + (t2 - TERMS[b, 2])) - pen
            else:
                r = -((t0 + t1 + t2) - j_prev)
        OUT[b, O_REWARD] = r
        OUT[b, O_TERMINATED] = 1.0 if done and code != K.FAIL_TIME_LIMIT else 0.0
        OUT[b, O_TRUNCATED] = 1.0 if done and code == K.FAIL_TIME_LIMIT else 0.0
        TERMS[b, 0] = t0
        TERMS[b, 1] = t1
        TERMS[b, 2] = t2
        _info_row(st, TERMS[b], OUT[b])
        observe_row(st, P[b], SEG[b], NSEG[b], preview, privileged, bounds, OBS[b])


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
            stop_on_violation=True,
            psi_max_rad=cfg.psi_max_rad,
        )
        self.kb = KernelBatch([self.base_spec] * b, dt=cfg.dt)
        self._template_p = self.kb.P[0].copy()
        self._template_w = self.kb.W[0].copy()
        self._template_tn = float(self.kb.T_nominal[0])
        self.n_sub = cfg.n_sub
        self.control_dt = cfg.control_dt
        self._C = np.zeros(NC)
        self._C[C_MODE] = cfg.mode_code
        self._C[C_SCALE] = {"rate": cfg.psi_dot_max_rad_s, "angle": cfg.psi_max_rad,
                            "torque": cfg.torque_max_nm}[cfg.action_mode]
        self._C[C_PSI_MAX] = cfg.psi_max_rad
        self._C[C_CONTROL_DT] = cfg.control_dt
        self._C[C_PEN_BASE] = cfg.penalty_base
        self._C[C_PEN_EXTRA] = cfg.penalty_progress
        self._C[C_PRIVILEGED] = 1.0 if cfg.privileged else 0.0
        self._preview = np.array(cfg.preview_m, dtype=np.float64)
        self._bounds = np.stack(cfg.observation_bounds())
        self._run = K.run_parallel if b >= PARALLEL_MIN_ROWS else K.run_serial
        self.U = np.zeros((b, 1))
        self._rec = np.zeros((b, 1, K.NREC))
        self.actions = np.zeros(b)
        self.active = np.ones(b, dtype=np.bool_)
        # potential-based shaping (off when the weight is 0): the observation columns of the
        # right / left edges at the shaping distance, and each row's current potential
        j = cfg.preview_m.index(cfg.shaping_preview_m)
        self._shaping_cols = (N_SENSOR + 2 * j, N_SENSOR + 2 * j + 1)
        self._potential = np.zeros(b)
        self.obs = np.zeros((b, cfg.obs_dim), dtype=np.float32)
        self.out = np.zeros((b, NO))
        self.terms = np.zeros((b, 3))
        self.rngs: list[np.random.Generator | None] = [None] * b
        base = EpisodeParams(cfg.steering.freeplay_rad, cfg.steering.friction_kinetic_nm,
                             float(cfg.steering.friction_static_nm), cfg.base_speed_kmh)
        self.episode: list[EpisodeParams] = [base] * b
        # the same numbers as arrays (B, 4): freeplay, friction kinetic / static, speed
        self._episode_arr = np.tile(list(base.as_info().values()), (b, 1))
        self._failure_names = np.array([K.FAILURE_NAMES[c] for c in sorted(K.FAILURE_NAMES)],
                                       dtype=object)

    # --- parameters and resets -------------------------------------------------------------------
    def set_rows_params(self, idx: NDArray[np.int64], eps: Sequence[EpisodeParams]) -> None:
        """Rows ``idx``'s kernel parameters for the episodes ``eps`` (effective at their next
        reset).

        Rows at the base spec's speed: the base parameter row with the freeplay and friction
        columns replaced (the fast path, vectorised over rows; a test checks it equals
        ``pack_params``). Another speed: ``KernelBatch.set_spec`` with a full RunSpec (speed
        changes T, w3, the time limit and V). The fast path leaves ``kb.specs[i]`` at the base
        spec; the episode's full spec is ``spec_for(episode[i])``.
        """
        kb = self.kb
        base_speed = self.base_spec.speed_kmh
        if len(eps) <= 4:  # few rows (the single env): basic indexing is faster
            for i, ep in zip(idx.tolist(), eps, strict=True):
                if ep.speed_kmh == base_speed:
                    p = kb.P[i]
                    p[:] = self._template_p
                    p[K.P_FREEPLAY] = ep.freeplay_rad
                    p[K.P_MK] = ep.friction_kinetic_nm
                    p[K.P_MS] = ep.friction_static_nm
                    kb.W[i] = self._template_w
                    kb.T_nominal[i] = self._template_tn
                else:
                    kb.set_spec(i, self.spec_for(ep))
                self._episode_arr[i] = (ep.freeplay_rad, ep.friction_kinetic_nm,
                                        ep.friction_static_nm, ep.speed_kmh)
                self.episode[i] = ep
            return
        vals = np.array([(e.freeplay_rad, e.friction_kinetic_nm, e.friction_static_nm,
                          e.speed_kmh) for e in eps], dtype=np.float64).reshape(-1, 4)
        fast = vals[:, 3] == base_speed
        rows = idx[fast]
        if rows.size:
            kb.P[rows] = self._template_p
            kb.P[rows, K.P_FREEPLAY] = vals[fast, 0]
            kb.P[rows, K.P_MK] = vals[fast, 1]
            kb.P[rows, K.P_MS] = vals[fast, 2]
            kb.W[rows] = self._template_w
            kb.T_nominal[rows] = self._template_tn
        for j in np.flatnonzero(~fast).tolist():
            kb.set_spec(int(idx[j]), self.spec_for(eps[j]))
        self._episode_arr[idx] = vals
        for i, ep in zip(idx.tolist(), eps, strict=True):
            self.episode[i] = ep

    def spec_for(self, ep: EpisodeParams) -> RunSpec:
        """The full RunSpec of an episode (for ``simulate`` comparisons and the slow path)."""
        steering = self.base_spec.steering.replace(
            freeplay_rad=ep.freeplay_rad,
            friction_kinetic_nm=ep.friction_kinetic_nm,
            friction_static_nm=ep.friction_static_nm,
        )
        return replace(self.base_spec, steering=steering, speed_kmh=ep.speed_kmh)

    def packed_params(self, i: int) -> NDArray[np.float64]:
        """What ``pack_params`` gives for row i's episode (reference for the fast path)."""
        return pack_params(self.spec_for(self.episode[i]))

    def reset_rows(
        self, mask: NDArray[np.bool_], options: Sequence[Mapping[str, Any] | None] | None = None
    ) -> None:
        """Start new episodes in the rows where ``mask`` is True: draw their parameters from
        ``rngs[i]`` (with ``options[i]`` applied), reinitialise the kernel rows, zero the Jw
        bookkeeping and write their observations."""
        idx = np.flatnonzero(mask)
        eps = []
        for i in idx.tolist():
            rng = self.rngs[i]
            if rng is None:
                raise RuntimeError(f"row {i} has no random generator; seed it first")
            eps.append(draw_episode(rng, self.cfg, None if options is None else options[i]))
        self.set_rows_params(idx, eps)
        kb = self.kb
        K.init_serial(kb.S, kb.P, kb.SEG, kb.NSEG, mask)
        observe_reset(kb.S, kb.P, kb.SEG, kb.NSEG, mask, self._preview, self._C, self._bounds,
                      self.terms, self.obs, self.out)
        if self.cfg.shaping_weight > 0.0:
            self._potential[mask] = self.potential()[mask]

    # --- stepping --------------------------------------------------------------------------------
    def set_actions(self, actions: Any) -> None:
        """Check and store actions: shape (B,) or (B, 1) (or () / (1,) / (1, 1) when B == 1).
        Non-finite values are caught by ``step``."""
        b = self.num_envs
        if type(actions) is np.ndarray and actions.dtype.kind == "f" and actions.size == b \
                and actions.shape in ((b,), (b, 1)):
            self.actions[:] = actions.reshape(b)  # the fast path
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
        bad = actions_to_inputs(S, self.actions, self._C, self.active, self.U)
        if bad >= 0:
            where = "" if self.num_envs == 1 else f" for sub-env {bad}"
            raise ValueError(f"action{where} is {self.actions[bad]!r}: actions must be finite "
                             "numbers in [-1, 1]")
        self._run(S, kb.P, kb.SEG, kb.NSEG, self.U, self.n_sub, kb.dt, self._rec, False)
        post_step(S, kb.P, kb.SEG, kb.NSEG, kb.W, kb.T_nominal, self.active, self.terms,
                  self._preview, self._C, self._bounds, self.obs, self.out)
        if self.cfg.shaping_weight > 0.0:
            pot = self.potential()
            self.out[:, O_REWARD] += np.where(self.active, pot - self._potential, 0.0)
            self._potential[:] = pot

    def potential(self) -> NDArray[np.float64]:
        """(B,) shaping potential ``-k |e|`` of the current observations (0 where the episode
        has ended); see ``EnvConfig.shaping_weight``."""
        right, left = self._shaping_cols
        offset = 0.5 * (self.obs[:, right].astype(np.float64) + self.obs[:, left])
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
        """Per-row info as arrays (B,): the INFO_FLOAT_KEYS (float64), ``failure`` (object: None
        or the failure's name), ``failure_code`` (int64), ``is_success`` (bool)."""
        out = self.out
        arrays: dict[str, NDArray[Any]] = {
            k: out[:, O_INFO + j].copy() for j, k in enumerate(INFO_STATE_KEYS)
        }
        for j, k in enumerate(EpisodeParams.__dataclass_fields__):
            arrays[k] = self._episode_arr[:, j].copy()
        codes = out[:, O_FAIL].astype(np.int64)
        arrays["failure"] = self._failure_names[codes]
        arrays["failure_code"] = codes
        arrays["is_success"] = (out[:, O_TERMINATED] != 0.0) & (codes == K.FAIL_NONE)
        return arrays

    def info_row(self, i: int, v: list[float] | None = None) -> dict[str, Any]:
        """Row i's info as a dict of Python scalars (the single env's ``info``), same keys and
        values as ``info_arrays`` (a dict literal: this runs every step of the single env).
        ``v``: ``out[i].tolist()`` if the caller has it already."""
        if v is None:
            v = self.out[i].tolist()
        ep = self.episode[i]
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
            "freeplay_rad": ep.freeplay_rad,
            "friction_kinetic_nm": ep.friction_kinetic_nm,
            "friction_static_nm": ep.friction_static_nm,
            "speed_kmh": ep.speed_kmh,
            "failure": _FAILURE_NAMES[code],
            "failure_code": code,
            "is_success": v[O_TERMINATED] != 0.0 and code == K.FAIL_NONE,
        }

    def info_rows(self, idx: Sequence[int] | NDArray[np.int64]) -> list[dict[str, Any]]:
        """``info_row(i)`` for every i in ``idx``."""
        return [self.info_row(int(i)) for i in idx]

    def render_frame_args(self, i: int) -> dict[str, Any]:
        """Row i's state as the keyword arguments of ``steer_env.rendering.RenderFrame``."""
        st = self.kb.S[i]
        code = int(st[K.S_FAIL])
        return {
            "x_m": float(st[K.S_X]),
            "y_m": float(st[K.S_Y]),
            "yaw_rad": float(st[K.S_YAW]),
            "phi_rad": float(st[K.S_PHI]),
            "psi_rad": float(st[K.S_PSI]),
            "t_s": float(st[K.S_T]),
            "speed_kmh": self.episode[i].speed_kmh,
            "jw_so_far": float(self.terms[i, 0] + self.terms[i, 1] + self.terms[i, 2]),
            "d_m": float(st[K.S_D]),
            "a_y_mps2": float(st[K.S_AY]),
            "failure": K.FAILURE_NAMES[code],
        }

