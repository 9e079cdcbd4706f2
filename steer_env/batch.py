"""``KernelBatch``: state, parameters and track arrays of a batch of runs, stepped by the kernel.

This is the one place where Python meets the numba kernel; ``simulate``, the envs and the
optimiser are thin layers over it. Every row has its own steering, vehicle, speed and track.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from steer_env import compile_notice, threads
from steer_env.lazy import lazy_module
from steer_env.params import (
    DT_RANGE_S,
    CriterionParams,
    SteeringParams,
    VehicleParams,
    check_dt,
    check_range,
    check_speed_kmh,
)
from steer_env.physics import layout
from steer_env.tracks import Track

kernel = lazy_module("steer_env.physics.kernel")  # numba: imported when a batch first runs
lanes = lazy_module("steer_env.physics.lanes")

# Runs end at the latest after this many nominal manoeuvre times (failure "time_limit").
TIME_LIMIT_FACTOR = 2.0
PARALLEL_MIN_ROWS = threads.PARALLEL_MIN_ROWS


def threaded(rows: int, num_threads: threads.NumThreads = None) -> bool:
    """Whether a batch of ``rows`` rows runs the threaded kernel with ``num_threads``
    (None: the process default, ``steer_env.threads``: serial unless
    ``$STEER_ENV_NUM_THREADS`` asks for more): at least ``PARALLEL_MIN_ROWS`` rows and more
    than one thread."""
    return rows >= PARALLEL_MIN_ROWS and threads.threaded(rows, threads.resolve(num_threads))


EXCITATIONS = ("angle", "torque")


def check_type(name: str, value: object, cls: type) -> None:
    """A TypeError naming the argument and the expected type unless ``value`` is a ``cls``."""
    if not isinstance(value, cls):
        raise TypeError(f"{name} must be a {cls.__name__}, got {type(value).__name__}")


@dataclass(frozen=True)
class RunSpec:
    """Everything that defines one row of a batch except its input signal.

    ``psi_max_rad``: the steering lock, an inelastic end stop of the steering wheel in torque
    excitation (in angle excitation psi is prescribed by the signal).
    """

    steering: SteeringParams = field(default_factory=SteeringParams)
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    track: Track | None = None
    speed_kmh: float = 40.0
    criterion: CriterionParams = field(default_factory=CriterionParams)
    excitation: str = "angle"
    stop_on_violation: bool = False
    duration_s: float | None = None
    psi_max_rad: float = math.inf

    def __post_init__(self) -> None:
        check_type("steering", self.steering, SteeringParams)
        check_type("vehicle", self.vehicle, VehicleParams)
        check_type("criterion", self.criterion, CriterionParams)
        if self.track is not None:
            check_type("track", self.track, Track)
        object.__setattr__(self, "speed_kmh", check_speed_kmh(self.speed_kmh))
        if self.excitation not in EXCITATIONS:
            raise ValueError(
                f"excitation = {self.excitation!r} is not allowed: use one of {EXCITATIONS}"
            )
        if self.track is None:
            if self.duration_s is None:
                raise ValueError("duration_s is required when track is None (open ground)")
        if not self.psi_max_rad > 0:
            raise ValueError(f"psi_max_rad = {self.psi_max_rad!r} is out of range: allowed "
                             "(0, inf]")
        if self.duration_s is not None:
            object.__setattr__(
                self, "duration_s", check_range("simulate", "duration_s", self.duration_s,
                                                DT_RANGE_S[0], 3600.0)
            )

    @property
    def speed_mps(self) -> float:
        return self.speed_kmh / 3.6

    @property
    def nominal_time_s(self) -> float:
        """T of eq. (16); on open ground the run's duration."""
        if self.track is None:
            assert self.duration_s is not None
            return self.duration_s
        return self.track.nominal_time_s(self.speed_kmh)

    @property
    def weights(self) -> tuple[float, float, float]:
        c = self.criterion
        return c.w1, c.w2, c.comfort_weight(self.speed_kmh)

    @property
    def time_limit_s(self) -> float:
        if self.duration_s is not None:
            return self.duration_s
        return TIME_LIMIT_FACTOR * self.nominal_time_s


def control_segments(specs: Sequence[RunSpec], signal_dt: float) -> int:
    """Control segments of ``signal_dt`` that cover the longest time limit of ``specs``."""
    return max(1, math.ceil(max(s.time_limit_s for s in specs) / signal_dt - 1e-9))


# The integrator's accuracy limits: omega * dt for the steering modes (leapfrog is stable below
# 2) and lambda * dt for the vehicle's lateral modes (Adams-Bashforth 2 is stable below 1).
MAX_OMEGA_DT = 1.0
MAX_LAMBDA_DT = 0.5
# Twin-track roll mode, AB2 + trapezoid (kernel): undamped it grows by 1e-4 per radian of
# phase at omega * dt = 0.1 (measured), so over a manoeuvre's few hundred radians it stays put.
MAX_ROLL_OMEGA_DT = 0.1
# The wheel loads use a_y extrapolated from the two previous evaluations; that iteration
# converges while the load-transfer loop gain |d a_y / d a_y_est| stays below 1/3.
MAX_LOAD_LOOP_GAIN = 1.0 / 3.0


def check_stability(spec: RunSpec, dt: float) -> None:
    """Raise ValueError when ``dt`` is too large for the stiffest mode of ``spec``'s model.

    Steered wheels: omega^2 = (p^2 K + k_sc + trail * C_alpha,f) / I_phi (the aligning moment
    acts as a stiffness); torque excitation adds the steering wheel, K / I_psi. Vehicle: the
    lateral and yaw modes decay at most at (C_f + C_r) / (m V) + (l_f^2 C_f + l_r^2 C_r) / (I_z V)
    (the twin-track's axle stiffnesses are the same sums of its wheels'); the twin-track's roll
    mode: ``check_roll_stability``.
    """
    s, v = spec.steering, spec.vehicle
    k_wheel = (s.wheel_stiffness_nm_per_rad + s.centring_stiffness_nm_per_rad
               + v.trail_m * v.cornering_stiffness_front_n_per_rad)
    omega2 = k_wheel / s.inertia_kgm2
    fields = ("gear_ratio, stiffness_nm_per_rad, centring_stiffness_nm_per_rad, inertia_kgm2, "
              "trail_m, cornering_stiffness_front_n_per_rad")
    if spec.excitation == "torque":
        omega2 += s.stiffness_nm_per_rad / s.steering_wheel_inertia_kgm2
        fields += ", steering_wheel_inertia_kgm2"
    omega = math.sqrt(omega2)
    if omega * dt > MAX_OMEGA_DT:
        raise ValueError(
            f"dt = {dt} s is too large for this steering system: its fastest mode ({fields}) "
            f"has omega = {omega:.4g} rad/s; allowed dt <= {MAX_OMEGA_DT / omega:.3g} s"
        )
    cf, cr = v.cornering_stiffness_front_n_per_rad, v.cornering_stiffness_rear_n_per_rad
    lam = ((cf + cr) / v.mass_kg + (v.l_front_m**2 * cf + v.l_rear_m**2 * cr)
           / v.yaw_inertia_kgm2) / spec.speed_mps
    if lam * dt > MAX_LAMBDA_DT:
        raise ValueError(
            f"dt = {dt} s is too large for this vehicle at {spec.speed_kmh:g} km/h: its lateral "
            "modes (cornering stiffnesses, mass_kg, yaw_inertia_kgm2, speed_kmh) decay at "
            f"{lam:.4g} 1/s; allowed dt <= {MAX_LAMBDA_DT / lam:.3g} s"
        )
    if v.model == "twin_track":
        check_roll_stability(v, dt)


def check_roll_stability(v: VehicleParams, dt: float) -> None:
    """The twin-track's roll mode and its load-transfer loop, for ``dt`` [s].

    Roll: omega_roll * dt <= ``MAX_ROLL_OMEGA_DT`` and the damping rate
    (C_phi_f + C_phi_r) / I_eff * dt <= ``MAX_LAMBDA_DT``. Loop: a load transfer dF moves an
    axle's two lateral forces by about 2 mu dF at most (peak D = mu F_z), and dF = P_LT a_y
    per axle, so the gain is about 2 mu (P_LT_f + P_LT_r) / m <= ``MAX_LOAD_LOOP_GAIN``.
    """
    omega = v.roll_natural_frequency_rad_s
    rate = (v.roll_damping_front_nms_per_rad + v.roll_damping_rear_nms_per_rad
            ) / v.roll_inertia_effective_kgm2
    if omega * dt > MAX_ROLL_OMEGA_DT or rate * dt > MAX_LAMBDA_DT:
        lim = min(MAX_ROLL_OMEGA_DT / omega, MAX_LAMBDA_DT / rate if rate > 0 else math.inf)
        raise ValueError(
            f"dt = {dt} s is too large for this car's roll mode (roll stiffnesses, dampings, "
            f"roll_inertia_kgm2, heights): omega = {omega:.4g} rad/s, damping rate "
            f"{rate:.4g} 1/s; allowed dt <= {lim:.3g} s"
        )
    gain = 2.0 * v.friction_coefficient * sum(v.direct_load_transfer_kg()) / v.mass_kg
    if gain > MAX_LOAD_LOOP_GAIN:
        raise ValueError(
            f"VehicleParams: the load-transfer loop gain 2 mu (geometric + unsprung transfer) "
            f"/ m = {gain:.3g} is out of range: allowed <= {MAX_LOAD_LOOP_GAIN:.3g} (lower "
            "the roll centres, the unsprung masses or their height, or friction_coefficient)"
        )


def pack_params(spec: RunSpec) -> NDArray[np.float64]:
    """The kernel's parameter row for one RunSpec (every column written: a column left NaN is
    an error, so a column added to the kernel cannot be forgotten here)."""
    s, v = spec.steering, spec.vehicle
    row = np.full(layout.NP, np.nan)
    row[layout.P_GEAR] = s.gear_ratio
    row[layout.P_STIFFNESS] = s.stiffness_nm_per_rad
    row[layout.P_FREEPLAY] = s.freeplay_rad
    row[layout.P_MK] = s.friction_nm
    row[layout.P_MS] = s.friction_static_nm
    row[layout.P_IPHI] = s.inertia_kgm2
    row[layout.P_MU] = s.damping_nms_per_rad
    row[layout.P_KSC] = s.centring_stiffness_nm_per_rad
    row[layout.P_WSTRIBECK] = s.stribeck_velocity_rad_s
    row[layout.P_IPSI] = s.steering_wheel_inertia_kgm2
    row[layout.P_CPSI] = s.steering_wheel_damping_nms_per_rad
    row[layout.P_MASS] = v.mass_kg
    row[layout.P_IZ] = v.yaw_inertia_kgm2
    row[layout.P_LF] = v.l_front_m
    row[layout.P_LR] = v.l_rear_m
    row[layout.P_HALF_LEN] = 0.5 * v.length_m
    row[layout.P_HALF_W] = 0.5 * v.width_m
    row[layout.P_TRAIL] = v.trail_m
    row[layout.P_LINEAR] = 1.0 if v.tyre == "linear" else 0.0
    row[layout.P_CF] = v.cornering_stiffness_front_n_per_rad
    row[layout.P_CR] = v.cornering_stiffness_rear_n_per_rad
    row[layout.P_BF] = v.stiffness_factor_front
    row[layout.P_BR] = v.stiffness_factor_rear
    row[layout.P_CSHAPE] = v.shape_factor
    row[layout.P_CURVATURE] = v.curvature_factor
    row[layout.P_DF] = v.peak_force_front_n
    row[layout.P_DR] = v.peak_force_rear_n
    row[layout.P_V] = spec.speed_mps
    row[layout.P_AYLIM] = spec.criterion.a_y_limit_mps2
    row[layout.P_TMAX] = spec.time_limit_s
    row[layout.P_TORQUE_MODE] = 1.0 if spec.excitation == "torque" else 0.0
    row[layout.P_STOP_ON_VIOLATION] = 1.0 if spec.stop_on_violation else 0.0
    row[layout.P_PSI_MAX] = spec.psi_max_rad
    lt_f, lt_r = v.direct_load_transfer_kg()
    row[layout.P_MODEL] = 1.0 if v.model == "twin_track" else 0.0
    row[layout.P_TRACK_F] = v.track_front_m
    row[layout.P_TRACK_R] = v.track_rear_m
    row[layout.P_FZ_F] = v.load_front_n
    row[layout.P_FZ_R] = v.load_rear_n
    row[layout.P_ROAD_MU] = v.friction_coefficient
    row[layout.P_KY_A4] = v.load_shape_a4
    row[layout.P_KY_A5] = v.load_scale_a5_per_n
    row[layout.P_LT_F] = lt_f
    row[layout.P_LT_R] = lt_r
    row[layout.P_ROLL_KF] = v.roll_stiffness_front_nm_per_rad
    row[layout.P_ROLL_KR] = v.roll_stiffness_rear_nm_per_rad
    row[layout.P_ROLL_CF] = v.roll_damping_front_nms_per_rad
    row[layout.P_ROLL_CR] = v.roll_damping_rear_nms_per_rad
    row[layout.P_ROLL_MH] = v.sprung_mass_kg * v.roll_arm_m
    row[layout.P_ROLL_I] = v.roll_inertia_effective_kgm2
    if spec.track is None:
        row[layout.P_X_FINISH] = np.inf
        row[layout.P_X0] = 0.0
        row[layout.P_Y0] = 0.0
    else:
        row[layout.P_X_FINISH] = spec.track.x_finish_m
        row[layout.P_X0] = spec.track.x_start_m + 0.5 * v.length_m
        row[layout.P_Y0] = spec.track.start_y_m
    unset = np.flatnonzero(np.isnan(row))
    if unset.size:
        names = [k for k, j in layout.columns().items() if k.startswith("P_") and j in unset]
        raise RuntimeError(f"pack_params left kernel columns {names} unset")
    return row


class KernelBatch:
    """A batch of B runs: kernel arrays plus the per-row weights needed for Jw.

    ``step(u, n_sub)`` advances every row by ``u.shape[1]`` control segments of ``n_sub``
    substeps. Rows that are done stay frozen until ``reset``. ``num_threads``: the threaded
    kernel's threads for a batch of ``PARALLEL_MIN_ROWS`` rows or more (None: the process
    default, serial unless ``$STEER_ENV_NUM_THREADS`` says otherwise; ``steer_env.threads``).
    """

    def __init__(self, specs: Sequence[RunSpec], dt: float = 1e-3,
                 num_threads: threads.NumThreads = None) -> None:
        if len(specs) == 0:
            raise ValueError("a batch needs at least one run")
        compile_notice.install()  # a line on stderr while numba compiles (first use)
        self.dt = check_dt(dt)
        # serial unless asked (``steer_env.threads``): the threaded kernel only pays on idle cores
        self.num_threads = threads.resolve(num_threads)
        self.specs: list[RunSpec] = list(specs)
        b = len(self.specs)
        self.S = np.zeros((b, layout.NS))
        self.P = np.zeros((b, layout.NP))
        nseg = max((len(s.track.segments) if s.track else 0) for s in self.specs)
        self.SEG = np.zeros((b, max(nseg, 1), 5))
        self.NSEG = np.zeros(b, dtype=np.int64)
        self.W = np.zeros((b, 3))
        self.T_nominal = np.zeros(b)
        for i in range(b):
            self.set_spec(i, self.specs[i])
        self.reset()

    @property
    def size(self) -> int:
        return self.S.shape[0]

    def set_spec(self, i: int, spec: RunSpec) -> None:
        """Give row i new parameters (takes effect from its next reset)."""
        check_stability(spec, self.dt)
        self.specs[i] = spec
        self.P[i] = pack_params(spec)
        self.SEG[i] = 0.0
        if spec.track is not None:
            arr = spec.track.segments_array
            if arr.shape[0] > self.SEG.shape[1]:
                raise ValueError("track has more segments than this batch was built for")
            self.SEG[i, : arr.shape[0]] = arr
            self.NSEG[i] = arr.shape[0]
        else:
            self.NSEG[i] = 0
        self.W[i] = spec.weights
        self.T_nominal[i] = spec.nominal_time_s

    def reset(self, mask: NDArray[np.bool_] | None = None,
              psi0_rad: NDArray[np.float64] | None = None) -> None:
        """Put the rows where ``mask`` is True (all by default) back at the start; ``psi0_rad``
        (B,), optional: their initial steering-wheel angle (0 by default)."""
        mask = np.ones(self.size, dtype=np.bool_) if mask is None else np.asarray(mask, bool)
        kernel.init_serial(self.S, self.P, self.SEG, self.NSEG, mask)
        if psi0_rad is not None:
            psi0 = np.asarray(psi0_rad, dtype=np.float64)
            if psi0.shape != (self.size,) or not np.all(np.isfinite(psi0[mask])):
                raise ValueError(f"psi0_rad must be a finite array of shape ({self.size},)")
            self.S[mask, layout.S_PSI] = psi0[mask]

    def step(
        self, u: NDArray[np.float64], n_sub: int, rec: NDArray[np.float64] | None = None
    ) -> None:
        """Advance all rows. ``u``: (B, K) inputs; ``rec``: optional (B, K+1, NREC) output."""
        u = np.ascontiguousarray(u, dtype=np.float64)
        if u.ndim != 2 or u.shape[0] != self.size:
            raise ValueError(f"u must have shape ({self.size}, K), got {u.shape}")
        if not np.all(np.isfinite(u)):
            raise ValueError("u contains NaN or inf")
        if n_sub < 1:
            raise ValueError(f"n_sub = {n_sub} is out of range: allowed [1, inf)")
        record = rec is not None
        if rec is None:
            rec = np.zeros((self.size, 1, layout.NREC))
        args = (self.S, self.P, self.SEG, self.NSEG, u, int(n_sub), self.dt, rec, record)
        if threads.threaded(self.size, self.num_threads):
            with threads.using(self.num_threads):
                lanes.run_lanes_parallel(*args)
        elif self.size < lanes.MIN_LANES:
            # the lanes kernel runs such a batch row by row anyway: the row kernel alone gives
            # the same numbers without compiling the lanes' loops (a first simulate() compiles
            # about half as long)
            kernel.run_serial(*args)
        else:
            lanes.run_lanes_serial(*args)

    # --- criterion ------------------------------------------------------------------------------
    def terms(self) -> NDArray[np.float64]:
        """(B, 3): the steering, precision and comfort parts of Jw accumulated so far."""
        S = self.S
        out = np.empty((self.size, 3))
        out[:, 0] = self.W[:, 0] / self.T_nominal * S[:, layout.S_INT_PSIDOT2]
        out[:, 1] = self.W[:, 1] * S[:, layout.S_KMAX2]
        out[:, 2] = self.W[:, 2] * S[:, layout.S_AYMAX] ** 2
        return out

    def jw_so_far(self) -> NDArray[np.float64]:
        return self.terms().sum(axis=1)

    def failures(self) -> list[str | None]:
        """Each row's failure name; None where there is none. On open ground (no track) the
        run ends at its duration, which is not a failure."""
        return [None if (spec.track is None and c == layout.FAIL_TIME_LIMIT)
                else layout.FAILURE_NAMES[c]
                for c, spec in zip(self.failure_code.tolist(), self.specs, strict=True)]

    @property
    def feasible(self) -> NDArray[np.bool_]:
        """Rows whose run has ended without a failure (the constraints of eq. 16 hold)."""
        return np.array([f is None for f in self.failures()]) & self.done

    def jw(self) -> NDArray[np.float64]:
        """Jw of each row: the sum of its terms if feasible, else inf."""
        return np.where(self.feasible, self.jw_so_far(), np.inf)

    @property
    def done(self) -> NDArray[np.bool_]:
        return self.S[:, layout.S_DONE] != 0.0

    # --- the state by name (the only Python code that indexes ``S_*``) -------------------------
    @property
    def x_m(self) -> NDArray[np.float64]:
        """(B,) CG positions along the track [m] (a view)."""
        return self.S[:, layout.S_X]

    @property
    def y_m(self) -> NDArray[np.float64]:
        """(B,) lateral CG positions [m] (a view)."""
        return self.S[:, layout.S_Y]

    @property
    def penetration_ms(self) -> NDArray[np.float64]:
        """(B,) integral of boundary penetration so far [m s]."""
        return self.S[:, layout.S_PEN_D].copy()

    @property
    def a_y_excess_mps(self) -> NDArray[np.float64]:
        """(B,) integral of the a_y excess over its limit so far [m/s]."""
        return self.S[:, layout.S_PEN_AY].copy()

    @property
    def a_y_max(self) -> NDArray[np.float64]:
        """(B,) max |a_y| so far [m/s^2]."""
        return self.S[:, layout.S_AYMAX].copy()

    @property
    def d_min_m(self) -> NDArray[np.float64]:
        """(B,) the clearance so far [m]: the smallest distance of the body to a gate's edges
        or cones over every substep, the d of kappa_max = 1/d (inf while no cone was within
        reach); road edges bound the car but are not counted, as in Jw."""
        return self.S[:, layout.S_DGATE_MIN].copy()

    @property
    def progress(self) -> NDArray[np.float64]:
        """(B,) how far along the track the CG is, 0..1."""
        return self.S[:, layout.S_PROGRESS].copy()

    @property
    def n_substeps(self) -> NDArray[np.float64]:
        """(B,) substeps each row has run."""
        return self.S[:, layout.S_NSUB].copy()

    @property
    def failure_time_s(self) -> NDArray[np.float64]:
        """(B,) when the first failure happened [s] (nan without one)."""
        S = self.S
        return np.where(S[:, layout.S_FAIL] != layout.FAIL_NONE, S[:, layout.S_FAIL_T], np.nan)

    @property
    def failure_progress(self) -> NDArray[np.float64]:
        """(B,) progress at the first failure (nan without one)."""
        S = self.S
        return np.where(S[:, layout.S_FAIL] != layout.FAIL_NONE, S[:, layout.S_FAIL_PROGRESS],
                        np.nan)

    def frame_state(self, i: int) -> dict[str, float]:
        """Row i's pose and readouts for a picture: x_m, y_m, yaw_rad, psi_rad, phi_rad,
        phi_dot_rad_s, t_s, d_m, a_y_mps2."""
        st = self.S[i]
        return {"x_m": float(st[layout.S_X]), "y_m": float(st[layout.S_Y]),
                "yaw_rad": float(st[layout.S_YAW]), "psi_rad": float(st[layout.S_PSI]),
                "phi_rad": float(st[layout.S_PHI]), "phi_dot_rad_s": float(st[layout.S_PHI_DOT]),
                "t_s": float(st[layout.S_T]), "d_m": float(st[layout.S_D]),
                "a_y_mps2": float(st[layout.S_AY])}

    @property
    def failure_code(self) -> NDArray[np.int64]:
        return self.S[:, layout.S_FAIL].astype(np.int64)
