"""A classical closed-loop driver: discrete-time optimal preview control (preview LQR) of the
linear single-track model, after Sharp & Valtetsiotis (2005) and Peng & Tomizuka (1993).

The driver model
----------------
Sharp, R. S. & Valtetsiotis, V. (2005), "Optimal preview car steering control", *Vehicle
System Dynamics* 43 (supplement); Sharp, Casanova & Symonds (2000), "A mathematical model for
driver steering control, with design, tuning and performance results", *Vehicle System
Dynamics* 33; Peng & Tomizuka (1993), "Preview control for vehicle lateral guidance in highway
automation", *J. Dyn. Syst. Meas. Control* 115. The car is a
linear plant sampled at the control interval h; the road ahead is a shift register of the
reference path's lateral positions at the points the car will reach in 0, 1, ..., N steps; a
discrete LQR on the joint (car + shift register) state gives a steering law that is linear in
the car's state (feedback gains) and in the previewed path (preview gains, which decay to zero
with distance). The gains are computed once, on the nominal model (no freeplay, no friction),
for the run's speed, and then frozen: the driver knows neither the freeplay nor the friction.

Plant (the design model, SI units, small angles): states ``Y`` [m] (lateral position of the CG in
the track frame), ``theta`` [rad] (heading), ``v_y`` [m/s], ``r`` [rad/s], and the
steering-wheel angle at the start of the step ``psi_prev`` [rad]; input ``u`` = the
steering-wheel angle at the end of the step [rad] (the env's ``"angle"`` action mode ramps psi
linearly from psi_prev to u within the step, discretised exactly here). Linear axle forces
(the Magic Formula's slope at zero slip) and the quasi-static compliance of the steering gear
under the aligning moment (``p K (psi - p phi) = trail F_yf``, which lowers the front axle's
effective cornering stiffness by about 10 % for the default car); the steering system's own
dynamics (about 15 Hz) are left out.

Stage cost per step: ``q_y (Y - Y_ref)^2 + q_ay a_y^2 + q_rate ((u - psi_prev) / h)^2 h``:
tracking error, comfort and steering effort, the three parts of the paper's Jw.

What the driver sees: only the env's observation (entries looked up by name in
``env.unwrapped.observation_names``, converted to SI units with ``observation_scale`` when the
env scales them) plus prior knowledge of the course (the track geometry, to turn ``progress``
into X, and the reference path) and of the nominal car (to design the gains). The lateral
velocity v_y is not observed: a kinematic complementary observer integrates
``v_y' = a_y - V r`` from the measured a_y and yaw rate and corrects it with the measured
lateral position (``Y' = V sin(theta) + v_y cos(theta)``). The episode's freeplay and friction
in the reset ``info`` are ignored.

Reference path: by default the path the nominal car drives under the track's stored feasible
two-pulse signal (``steer_env.signals.DEFAULT_SIGNALS``, optimised with a 0.1 m/s^2 a_y margin)
at the track's default speed, Y_ref(X) interpolated along X (held flat beyond its ends).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from steer_env.params import (
    SteeringParams,
    VehicleParams,
    check_range,
    ranged_field,
    validate_ranges,
)
from steer_env.tracks import Track, get_track


# --- linear algebra helpers (no scipy dependency) -------------------------------------------------
def expm(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Matrix exponential by scaling and squaring with a Taylor series (small dense matrices)."""
    a = np.asarray(a, dtype=np.float64)
    norm = float(np.max(np.sum(np.abs(a), axis=1))) if a.size else 0.0
    s = max(0, math.ceil(math.log2(norm)) + 1) if norm > 0.5 else 0
    x = a / (2.0**s)
    out = np.eye(a.shape[0])
    term = np.eye(a.shape[0])
    for k in range(1, 30):
        term = term @ x / k
        out = out + term
        if float(np.max(np.abs(term))) < 1e-18 * max(1.0, float(np.max(np.abs(out)))):
            break
    for _ in range(s):
        out = out @ out
    return out


def solve_dare(a: NDArray[np.float64], b: NDArray[np.float64], q: NDArray[np.float64],
               r: NDArray[np.float64], s: NDArray[np.float64] | None = None,
               tol: float = 1e-11, max_iter: int = 100000) -> NDArray[np.float64]:
    """The stabilising solution P of the discrete algebraic Riccati equation with cross term:
    ``P = Q + A'PA - (A'PB + S)(R + B'PB)^-1 (B'PA + S')``, by the Riccati recursion from
    ``P = Q`` (converges for a stabilisable, detectable problem). Raises RuntimeError if not."""
    n, m = b.shape
    s = np.zeros((n, m)) if s is None else s
    p = q.copy()
    for _ in range(max_iter):
        bp = b.T @ p
        k = np.linalg.solve(r + bp @ b, bp @ a + s.T)
        p_new = q + a.T @ p @ a - (a.T @ p @ b + s) @ k
        p_new = 0.5 * (p_new + p_new.T)
        if float(np.max(np.abs(p_new - p))) <= tol * max(1.0, float(np.max(np.abs(p_new)))):
            return p_new
        p = p_new
    raise RuntimeError("the Riccati recursion did not converge")


# --- configuration --------------------------------------------------------------------------------
@dataclass(frozen=True)
class DriverConfig:
    """Tuning of the preview driver. The defaults are frozen: the best of a grid search on the
    nominal model only (no freeplay, no friction; ``baselines.driver_tuning``), one tuning for
    all three tracks.

    Attributes:
        preview_s: preview horizon [s]: the shift register holds ``round(preview_s * control_hz)
            + 1`` path points, from the car's X to V * preview_s ahead.
        q_y: weight of the squared lateral tracking error [1/m^2].
        q_ay: weight of the squared lateral acceleration [s^4/m^2].
        q_rate: weight of the squared steering-wheel rate times h [s/rad^2] (the paper's w1
            is 0.8 over T).
        q_psi: weight of the squared steering-wheel angle [1/rad^2] (small; regularises).
        observer_gain: gain of the lateral-position correction of the v_y observer, per step
            (0 < L <= 1; the estimation error decays as (1 - L)^k).
        control_hz: the control rate of the env the driver asks for (``env_kwargs``) [Hz]; in
            an env at another rate (the 5 Hz of the -v1 / -v2 ids) the same costs are designed
            at that env's rate.
    """

    preview_s: float = ranged_field(2.0, 0.05, 20.0, "preview horizon [s]")
    q_y: float = ranged_field(300.0, 1e-6, 1e9, "lateral tracking weight [1/m^2]")
    q_ay: float = ranged_field(0.2, 0.0, 1e9, "lateral acceleration weight [s^4/m^2]")
    q_rate: float = ranged_field(1.0, 1e-9, 1e9, "steering-wheel rate weight [s/rad^2]")
    q_psi: float = ranged_field(0.0, 0.0, 1e9, "steering-wheel angle weight [1/rad^2]")
    observer_gain: float = ranged_field(0.5, 1e-3, 1.0, "v_y observer gain per step")
    control_hz: float = ranged_field(20.0, 1.0, 1000.0, "control rate [Hz]")

    def __post_init__(self) -> None:
        validate_ranges(self)


# --- the design model -----------------------------------------------------------------------------
@dataclass(frozen=True)
class LinearCar:
    """The linear single-track design model at speed V (see the module docstring).

    ``a`` (4, 4) and ``b`` (4, 1): continuous ``x' = a x + b psi`` for x = (Y, theta, v_y, r) and
    the steering-wheel angle psi [rad]; ``c_ay`` (5,): a_y = c_ay . (Y, theta, v_y, r, psi).
    """

    speed_mps: float
    a: NDArray[np.float64]
    b: NDArray[np.float64]
    c_ay: NDArray[np.float64]

    @classmethod
    def nominal(cls, speed_mps: float, vehicle: VehicleParams | None = None,
                steering: SteeringParams | None = None) -> LinearCar:
        v = vehicle or VehicleParams()
        st = steering or SteeringParams()
        speed = check_range("LinearCar", "speed_mps", speed_mps, 0.5, 100.0)
        p = st.gear_ratio
        # quasi-static gear compliance under the aligning moment: F_f = cf_eff (psi/p - beta_f)
        tau = v.trail_m / (p * p * st.stiffness_nm_per_rad)
        cf = v.cornering_stiffness_front_n_per_rad / (1.0 + tau *
                                                      v.cornering_stiffness_front_n_per_rad)
        cr = v.cornering_stiffness_rear_n_per_rad
        m, iz, lf, lr = v.mass_kg, v.yaw_inertia_kgm2, v.l_front_m, v.l_rear_m
        # forces: F_f = cf (psi/p - (vy + lf r)/V), F_r = -cr (vy - lr r)/V
        ff = np.array([0.0, 0.0, -cf / speed, -cf * lf / speed, cf / p])  # d F_f / d(x, psi)
        fr = np.array([0.0, 0.0, -cr / speed, cr * lr / speed, 0.0])
        c_ay = (ff + fr) / m
        a = np.zeros((4, 4))
        b = np.zeros((4, 1))
        a[0, 1] = speed
        a[0, 2] = 1.0
        a[1, 3] = 1.0
        a[2, :] = c_ay[:4]
        a[2, 3] -= speed
        b[2, 0] = c_ay[4]
        a[3, :] = (lf * ff[:4] - lr * fr[:4]) / iz
        b[3, 0] = (lf * ff[4] - lr * fr[4]) / iz
        return cls(speed, a, b, c_ay)

    def discrete(self, h: float) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                           NDArray[np.float64]]:
        """Exact discretisation over a step h [s] with psi ramping linearly from psi_prev to u:
        ``x+ = phi x + g0 psi_prev + g1 u``. Returns (phi (4, 4), g0 (4,), g1 (4,))."""
        n = 4
        mm = np.zeros((n + 2, n + 2))
        mm[:n, :n] = self.a
        mm[:n, n] = self.b[:, 0]
        mm[n, n + 1] = 1.0 / h
        e = expm(mm * h)
        phi = e[:n, :n]
        e_level = e[:n, n]  # response to psi held at 1
        e_ramp = e[:n, n + 1]  # response to the ramp (u - psi_prev) * s / h
        return phi, e_level - e_ramp, e_ramp


@dataclass(frozen=True)
class PreviewGains:
    """The frozen control law ``u = -k_car . (Y, theta, v_y, r, psi_prev) - k_preview . y_ref``
    with y_ref the reference's Y at the car's X plus 0, 1, ..., N steps of V h."""

    k_car: NDArray[np.float64]
    k_preview: NDArray[np.float64]
    h: float
    speed_mps: float
    closed_loop_radius: float


def design_gains(car: LinearCar, cfg: DriverConfig) -> PreviewGains:
    """The preview LQR of the car + shift-register system (Sharp & Valtetsiotis 2005).

    The register's last point is followed by zeros (a nilpotent shift), so the problem is
    stabilisable and the preview gains beyond the horizon are zero."""
    h = 1.0 / cfg.control_hz
    n_prev = round(cfg.preview_s * cfg.control_hz) + 1
    phi, g0, g1 = car.discrete(h)
    nc = 5
    n = nc + n_prev
    a = np.zeros((n, n))
    b = np.zeros((n, 1))
    a[:4, :4] = phi
    a[:4, 4] = g0
    b[:4, 0] = g1
    b[4, 0] = 1.0  # psi_prev <- u
    for j in range(n_prev - 1):
        a[nc + j, nc + j + 1] = 1.0
    # stage cost as a sum of squared outputs e = c z + d u with weights
    rows: list[tuple[NDArray[np.float64], float, float]] = []
    c_err = np.zeros(n)
    c_err[0] = 1.0
    c_err[nc] = -1.0
    rows.append((c_err, 0.0, cfg.q_y))
    c_ay = np.zeros(n)
    c_ay[:5] = car.c_ay
    rows.append((c_ay, 0.0, cfg.q_ay))
    c_rate = np.zeros(n)
    c_rate[4] = -1.0 / h
    rows.append((c_rate, 1.0 / h, cfg.q_rate * h))
    c_psi = np.zeros(n)
    c_psi[4] = 1.0
    rows.append((c_psi, 0.0, cfg.q_psi))
    q = np.zeros((n, n))
    s = np.zeros((n, 1))
    r = np.zeros((1, 1))
    for c, d, w in rows:
        q += w * np.outer(c, c)
        s[:, 0] += w * c * d
        r[0, 0] += w * d * d
    p = solve_dare(a, b, q, r, s)
    k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a + s.T)[0]
    acl = a - b @ k[None, :]
    radius = float(np.max(np.abs(np.linalg.eigvals(acl[:nc, :nc]))))
    return PreviewGains(k_car=k[:nc].copy(), k_preview=k[nc:].copy(), h=h,
                        speed_mps=car.speed_mps, closed_loop_radius=radius)


@functools.lru_cache(maxsize=64)
def _gains(speed_mps: float, vehicle: VehicleParams, steering: SteeringParams,
           cfg: DriverConfig) -> PreviewGains:
    return design_gains(LinearCar.nominal(speed_mps, vehicle, steering), cfg)


# --- reference paths ------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReferencePath:
    """Y_ref(X) [m] by linear interpolation of samples (x_m increasing), flat beyond the ends."""

    x_m: NDArray[np.float64]
    y_m: NDArray[np.float64]
    name: str = ""

    def __post_init__(self) -> None:
        x = np.asarray(self.x_m, dtype=np.float64)
        y = np.asarray(self.y_m, dtype=np.float64)
        if x.ndim != 1 or x.shape != y.shape or x.size < 2 or np.any(np.diff(x) <= 0.0) \
                or not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise ValueError("ReferencePath needs finite samples with strictly increasing x_m")
        object.__setattr__(self, "x_m", x)
        object.__setattr__(self, "y_m", y)

    def __call__(self, x: ArrayLike) -> NDArray[np.float64]:
        return np.interp(np.asarray(x, dtype=np.float64), self.x_m, self.y_m)


def default_signal(track_name: str) -> tuple[float, ...]:
    """The track's stored feasible two-pulse signal (t1, A1, f1, t2, A2, f2)."""
    from steer_env.signals import DEFAULT_SIGNALS

    return tuple(DEFAULT_SIGNALS[track_name])


def signal_path(track: Track, signal: Callable[[Any], Any], speed_kmh: float | None = None,
                vehicle: VehicleParams | None = None, name: str = "") -> ReferencePath:
    """The path Y(X) of the nominal car (no freeplay, no friction) under an open-loop signal."""
    from steer_env.simulate import simulate

    run = simulate(signal, track=track, speed_kmh=speed_kmh, vehicle=vehicle,
                   signal_dt=0.01)
    x, y = np.asarray(run.x), np.asarray(run.y)
    keep = np.concatenate([[True], np.diff(x) > 1e-9])
    return ReferencePath(x[keep], y[keep], name=name)


def nominal_path(track: Track | str, vehicle: VehicleParams | None = None) -> ReferencePath:
    """The default reference: the nominal car's path under the track's stored feasible signal
    at the track's default speed (cached per track and car)."""
    tr = get_track(track) if isinstance(track, str) else track
    return _nominal_path(tr, vehicle or VehicleParams())


@functools.lru_cache(maxsize=32)
def _nominal_path(track: Track, vehicle: VehicleParams) -> ReferencePath:
    from baselines.sinusoid import TwoPulse

    return signal_path(track, TwoPulse(*default_signal(track.name)), track.default_speed_kmh,
                       vehicle, name=f"{track.name} nominal")


def _obs_scale(env: Any, n: int) -> NDArray[np.float64]:
    raw = getattr(env.unwrapped, "observation_scale", None)
    if raw is None:
        return np.ones(n)
    return np.broadcast_to(np.asarray(raw, dtype=np.float64), (n,)).copy()


def angle_action_scale(env: Any, speed_kmh: float) -> float:
    """The steering-wheel angle [rad] that action 1.0 commands in the env's angle mode."""
    cfg = env.unwrapped.config
    if getattr(cfg, "action_mode", "angle") != "angle":
        raise ValueError(f"the env's action_mode is {cfg.action_mode!r}; this controller needs "
                         "action_mode='angle'")
    if getattr(cfg, "residual_signal", None) is not None:
        raise ValueError("the env plays a residual signal; this controller needs the plain "
                         "angle action mode (residual_signal=None)")
    scale_fn = getattr(cfg, "action_scale", None)
    if callable(scale_fn):
        return float(scale_fn(speed_kmh))
    return float(cfg.psi_max_rad)


class ObservationReader:
    """Entries of an env's observation by name, in SI units."""

    def __init__(self, env: Any, names: Sequence[str]) -> None:
        all_names = list(env.unwrapped.observation_names)
        missing = [n for n in names if n not in all_names]
        if missing:
            raise ValueError(f"the env's observation has no entries {missing}; it has "
                             f"{all_names}")
        self.index = np.array([all_names.index(n) for n in names], dtype=np.int64)
        self.scale = _obs_scale(env, len(all_names))[self.index]
        self.names = tuple(names)

    def __call__(self, obs: ArrayLike) -> NDArray[np.float64]:
        o = np.asarray(obs, dtype=np.float64).reshape(-1)
        return o[self.index] * self.scale


_SENSORS = ("psi_rad", "yaw_rate_rad_s", "a_y_mps2", "heading_rad", "y_m", "speed_mps",
            "progress")


@dataclass
class PreviewDriver:
    """The preview LQR driver as a Controller (``baselines.controller``): ``reset(env, info)``
    then ``act(obs)`` -> action (1,) in [-1, 1] for the env's ``"angle"`` action mode.

    ``config``: the frozen tuning; ``reference``: Y_ref(X), or None for the track's default
    (``nominal_path``); ``vehicle`` / ``steering``: the nominal car the gains are designed on
    (None: the env's own base parameters with freeplay and friction zeroed).
    """

    config: DriverConfig = field(default_factory=DriverConfig)
    reference: Callable[[Any], Any] | None = None
    name: str = "driver"
    deterministic: bool = True

    def __post_init__(self) -> None:
        self._env_key: Any = None

    @property
    def env_kwargs(self) -> Mapping[str, Any]:
        """Keywords the env must be built with."""
        return {"action_mode": "angle", "control_hz": self.config.control_hz}

    @property
    def meta(self) -> dict[str, Any]:
        """What the grid records about this controller."""
        ref = self.reference
        return {"kind": "preview LQR (Sharp & Valtetsiotis 2005)",
                "config": asdict(self.config),
                "reference": getattr(ref, "name", None) or (
                    "default: the nominal car's path under the track's stored signal"
                    if ref is None else type(ref).__name__)}

    def gains(self, speed_mps: float, vehicle: VehicleParams | None = None,
              steering: SteeringParams | None = None,
              control_hz: float | None = None) -> PreviewGains:
        """The frozen gains at a speed [m/s] and control rate [Hz] (None: the config's),
        designed on the nominal car (freeplay and friction zeroed)."""
        st = (steering or SteeringParams()).replace(freeplay_rad=0.0, friction_nm=0.0,
                                                     friction_static_nm=0.0)
        cfg = self.config if control_hz is None or control_hz == self.config.control_hz \
            else replace(self.config, control_hz=float(control_hz))
        return _gains(round(float(speed_mps), 6), vehicle or VehicleParams(), st, cfg)

    def reset(self, env: Any, info: Mapping[str, Any] | None = None) -> None:
        u = env.unwrapped
        cfg = u.config
        if self._env_key is not u:
            self._env_key = u
            self._read = ObservationReader(env, _SENSORS)
            track: Track = u.track
            half = 0.5 * cfg.vehicle.length_m
            self._x0 = track.x_start_m + half
            self._span = track.x_finish_m + half - self._x0
            self._vehicle = cfg.vehicle
            self._steering = cfg.steering
            self._ref = self.reference if self.reference is not None \
                else nominal_path(track, cfg.vehicle)
        speed_kmh = float(info["speed_kmh"]) if info and "speed_kmh" in info \
            else float(cfg.base_speed_kmh)
        self._scale = angle_action_scale(env, speed_kmh)
        self._g = self.gains(speed_kmh / 3.6, self._vehicle, self._steering, cfg.control_hz)
        n_prev = self._g.k_preview.size
        self._offsets = np.arange(n_prev) * self._g.speed_mps * self._g.h
        self._vy = 0.0
        self._last: NDArray[np.float64] | None = None

    def _x(self, progress: float) -> float:
        """X of the CG [m] from the observed progress: the kernel's progress is
        ``(X - X0) / (x_finish + L/2 - X0)``, X0 = the first gate's start + L/2 (L the body
        length), clipped to [0, 1]."""
        return self._x0 + progress * self._span

    def act(self, obs: ArrayLike) -> NDArray[np.float32]:
        psi, r, ay, theta, y, v, prog = self._read(obs)
        g = self._g
        h = g.h
        if self._last is not None:
            r0, ay0, th0, y0, vy0 = self._last
            vy_pred = vy0 + h * 0.5 * ((ay0 - v * r0) + (ay - v * r))
            y_pred = y0 + h * 0.5 * (v * math.sin(th0) + vy0 * math.cos(th0)
                                     + v * math.sin(theta) + vy_pred * math.cos(theta))
            self._vy = vy_pred + self.config.observer_gain * (y - y_pred) / h
        self._last = np.array([r, ay, theta, y, self._vy])
        x = self._x(prog)
        ref = np.asarray(self._ref(x + self._offsets), dtype=np.float64)
        state = np.array([y, theta, self._vy, r, psi])
        u = -float(g.k_car @ state) - float(g.k_preview @ ref)
        return np.array([np.clip(u / self._scale, -1.0, 1.0)], dtype=np.float32)
