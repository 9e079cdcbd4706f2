"""Open-loop simulation API: ``simulate``, ``simulate_batch``, ``simulate_steering``.

All three run the one batched kernel (``steer_env.physics.kernel``). A signal is the steering-wheel
angle psi(t) [rad] (kinematic excitation, the paper's case) or the driver torque M_d(t) [Nm]
(``excitation="torque"``), given as a callable of time [s] or as samples every ``signal_dt``.
Between samples psi is linear (so psi' is piecewise constant and the steering term of Jw is
exact for the sampled signal); a torque is held.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from steer_env.batch import (
    KernelBatch,
    RunSpec,
    check_stability,
    check_type,
    control_segments,
    pack_params,
)
from steer_env.lazy import lazy_module
from steer_env.params import CriterionParams, SteeringParams, VehicleParams, check_dt, check_range
from steer_env.physics import layout
from steer_env.tracks import Track, get_track

kernel = lazy_module("steer_env.physics.kernel")  # numba: imported when a batch first runs

Signal = Union[Callable[[float], float], ArrayLike]  # noqa: UP007 (a runtime alias)
TERM_NAMES = ("steering", "precision", "comfort")
# simulate_batch(record=True) refuses trajectories larger than this
MAX_RECORD_BYTES = 2 * 2**30


@dataclass(frozen=True)
class SimResult:
    """One run. Arrays are sampled every ``signal_dt`` from t = 0 to the end of the run.

    Attributes (SI units): t [s], psi, psi_dot [rad, rad/s] (steering wheel), phi, phi_dot
    [rad, rad/s] (steered wheels), x, y [m] (CG), yaw [rad], v_y [m/s], yaw_rate [rad/s],
    a_y [m/s^2], d [m] (signed distance of the body to the bounds and cones, <= 0 across;
    inf where none is within ``contact.CONE_RANGE_M``), m_phi [Nm]
    (aligning moment), m_d [Nm] (driver torque). ``failure_time_s`` / ``failure_progress``:
    when and how far along the track (0..1) the first failure happened (nan if none). ``jw``
    is inf when infeasible; ``terms`` holds the steering, precision and comfort parts whatever
    the feasibility; ``failure`` is None or one of "boundary", "lateral_acceleration",
    "heading", "time_limit" (and "diverged", which the stability check on the parameters
    keeps from happening);
    ``violation`` the integral of boundary penetration [m s] plus that of the a_y excess
    [m/s], a continuous measure of how far an infeasible run misses. ``d_min`` [m]: the
    clearance, the smallest distance of the body to a gate's edges or cones over every substep
    (the d of kappa_max = 1/d; road edges not counted; inf if no cone came within reach),
    ``a_y_max`` [m/s^2] the largest |a_y|.
    Twin-track car only (None for the single-track): ``roll`` [rad] (> 0 leaning right) and
    ``wheel_loads_n`` (N, 4) [N]: front left, front right, rear left, rear right.
    """

    t: NDArray[np.float64]
    psi: NDArray[np.float64]
    psi_dot: NDArray[np.float64]
    phi: NDArray[np.float64]
    phi_dot: NDArray[np.float64]
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    yaw: NDArray[np.float64]
    v_y: NDArray[np.float64]
    yaw_rate: NDArray[np.float64]
    a_y: NDArray[np.float64]
    d: NDArray[np.float64]
    m_phi: NDArray[np.float64]
    m_d: NDArray[np.float64]
    jw: float
    terms: dict[str, float]
    feasible: bool
    failure: str | None
    failure_time_s: float
    failure_progress: float
    violation: float
    penetration_ms: float
    a_y_excess_mps: float
    a_y_max: float
    d_min: float
    progress: float
    nominal_time_s: float
    spec: RunSpec
    roll: NDArray[np.float64] | None = None
    wheel_loads_n: NDArray[np.float64] | None = None

    @property
    def jw_raw(self) -> float:
        """The sum of the three terms, finite even when the run is infeasible."""
        return float(sum(self.terms.values()))


@dataclass(frozen=True)
class BatchResult:
    """Many runs. Per-run scalars are arrays of shape (B,); ``rec`` is (B, N, NREC) or None."""

    jw: NDArray[np.float64]
    terms: dict[str, NDArray[np.float64]]
    feasible: NDArray[np.bool_]
    failure: list[str | None]
    violation: NDArray[np.float64]
    penetration_ms: NDArray[np.float64]
    a_y_excess_mps: NDArray[np.float64]
    a_y_max: NDArray[np.float64]
    progress: NDArray[np.float64]
    rec: NDArray[np.float64] | None
    specs: list[RunSpec]
    failure_time_s: NDArray[np.float64]
    failure_progress: NDArray[np.float64]
    d_min: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.specs)

    def run(self, i: int) -> SimResult:
        """Row i as a SimResult (needs ``record=True``)."""
        if self.rec is None:
            raise ValueError("this batch was simulated with record=False")
        return _row_result(self, i)


def _summarise(batch: KernelBatch, rec: NDArray[np.float64] | None) -> BatchResult:
    terms = batch.terms()
    failure = batch.failures()
    feasible = batch.feasible
    jw = batch.jw()
    pen_d = batch.penetration_ms
    pen_ay = batch.a_y_excess_mps
    return BatchResult(
        jw=jw,
        terms={n: terms[:, i].copy() for i, n in enumerate(TERM_NAMES)},
        feasible=feasible,
        failure=failure,
        violation=pen_d + pen_ay,
        penetration_ms=pen_d,
        a_y_excess_mps=pen_ay,
        a_y_max=batch.a_y_max,
        progress=batch.progress,
        rec=rec,
        specs=list(batch.specs),
        failure_time_s=batch.failure_time_s,
        failure_progress=batch.failure_progress,
        d_min=batch.d_min_m,
    )


def _row_result(br: BatchResult, i: int) -> SimResult:
    assert br.rec is not None
    r = br.rec[i]
    t = r[:, layout.R_T]
    # after the run ended the record repeats the final state: cut it there
    n = int(np.searchsorted(t, t[-1], side="left")) + 1
    r = r[:n]
    spec = br.specs[i]
    twin = spec.vehicle.model == "twin_track"
    return SimResult(
        t=r[:, layout.R_T].copy(),
        psi=r[:, layout.R_PSI].copy(),
        psi_dot=r[:, layout.R_PSI_DOT].copy(),
        phi=r[:, layout.R_PHI].copy(),
        phi_dot=r[:, layout.R_PHI_DOT].copy(),
        x=r[:, layout.R_X].copy(),
        y=r[:, layout.R_Y].copy(),
        yaw=r[:, layout.R_YAW].copy(),
        v_y=r[:, layout.R_VY].copy(),
        yaw_rate=r[:, layout.R_R].copy(),
        a_y=r[:, layout.R_AY].copy(),
        d=r[:, layout.R_D].copy(),
        m_phi=r[:, layout.R_MPHI].copy(),
        m_d=r[:, layout.R_MD].copy(),
        jw=float(br.jw[i]),
        terms={k: float(v[i]) for k, v in br.terms.items()},
        feasible=bool(br.feasible[i]),
        failure=br.failure[i],
        failure_time_s=float("nan") if br.failure[i] is None else float(br.failure_time_s[i]),
        failure_progress=float("nan") if br.failure[i] is None
        else float(br.failure_progress[i]),
        violation=float(br.violation[i]),
        penetration_ms=float(br.penetration_ms[i]),
        a_y_excess_mps=float(br.a_y_excess_mps[i]),
        a_y_max=float(br.a_y_max[i]),
        d_min=float(br.d_min[i]),
        progress=float(br.progress[i]),
        nominal_time_s=spec.nominal_time_s,
        spec=spec,
        roll=r[:, layout.R_ROLL].copy() if twin else None,
        wheel_loads_n=r[:, layout.R_FZ_FL:layout.R_FZ_RR + 1].copy() if twin else None,
    )


def _sample_signal(signal: Signal, n_knots: int, h: float, name: str) -> NDArray[np.float64]:
    """Signal values at t = k*h, k = 0..n_knots-1; a short array holds its last value."""
    if callable(signal):
        t = np.arange(n_knots) * h
        try:
            vals = np.asarray(signal(t), dtype=np.float64)
            if vals.shape != t.shape:
                raise ValueError
        except Exception:
            vals = np.array([float(signal(float(tk))) for tk in t])
    else:
        arr = np.asarray(signal, dtype=np.float64)
        if arr.ndim != 1 or arr.size < 1:
            raise ValueError(f"{name} must be a callable or a 1-D array of samples")
        vals = np.empty(n_knots)
        m = min(n_knots, arr.size)
        vals[:m] = arr[:m]
        vals[m:] = arr[-1]
    if not np.all(np.isfinite(vals)):
        raise ValueError(f"{name} has NaN or inf values")
    return vals


@functools.lru_cache(maxsize=64)
def _cached_track_by_name(name: str, width_m: float) -> Track:
    return get_track(name, width_m=width_m)


def _cached_track(track: str | Track, width_m: float) -> Track:
    """Tracks by name are built once per (name, width), not once per run of a batch."""
    return track if isinstance(track, Track) else _cached_track_by_name(str(track), width_m)


def make_run_spec(
    track: str | Track | None = "iso3888-2",
    speed_kmh: float | None = None,
    steering: SteeringParams | None = None,
    vehicle: VehicleParams | None = None,
    criterion: CriterionParams | None = None,
    excitation: str = "angle",
    stop_on_violation: bool = False,
    duration_s: float | None = None,
) -> RunSpec:
    """A RunSpec with the defaults of ``simulate``: the track by name built for the vehicle's
    width, ``speed_kmh=None`` the track's default speed, default parameter objects (None)."""
    vehicle = VehicleParams() if vehicle is None else vehicle
    check_type("vehicle", vehicle, VehicleParams)  # before its width builds the track
    trk = None if track is None else _cached_track(track, vehicle.width_m)
    if speed_kmh is None:
        if trk is None:
            raise ValueError("speed_kmh is required on open ground (track=None)")
        speed_kmh = trk.default_speed_kmh
    return RunSpec(
        steering=SteeringParams() if steering is None else steering,
        vehicle=vehicle,
        track=trk,
        speed_kmh=speed_kmh,
        criterion=CriterionParams() if criterion is None else criterion,
        excitation=excitation,
        stop_on_violation=stop_on_violation,
        duration_s=duration_s,
    )


def simulate_batch(
    signals: Sequence[Signal] | NDArray[np.float64],
    specs: Sequence[RunSpec],
    *,
    dt: float = 1e-3,
    signal_dt: float | None = None,
    record: bool = True,
    num_threads: int | str | None = None,
) -> BatchResult:
    """Simulate many runs in one kernel call: ``signals[i]`` on ``specs[i]``.

    ``signals``: one per run, a sequence of callables or 1-D sample arrays, or a 2-D array
    (B, N) of samples every ``signal_dt``. ``specs``: one RunSpec per run (``make_run_spec``
    builds one with ``simulate``'s defaults: track by name, the track's speed, default
    parameters). ``signal_dt`` must be a whole multiple of ``dt`` (default: ``dt``).
    ``num_threads``: the threaded kernel's threads (None: serial unless
    ``$STEER_ENV_NUM_THREADS`` says otherwise; ``steer_env.threads``).
    """
    dt = check_dt(dt)
    h = dt if signal_dt is None else check_range("simulate", "signal_dt", signal_dt, dt, 1.0)
    n_sub = round(h / dt)
    if abs(n_sub * dt - h) > 1e-9 * h:
        raise ValueError(f"signal_dt = {signal_dt} must be a whole multiple of dt = {dt}")
    if not isinstance(specs, Sequence):
        raise TypeError("specs must be a sequence of RunSpec (one per signal; make_run_spec "
                        f"builds one), got {type(specs).__name__}")
    if not specs:
        raise ValueError("specs is empty: give one RunSpec per run")
    for i, spec in enumerate(specs):
        check_type(f"specs[{i}]", spec, RunSpec)
    if isinstance(signals, np.ndarray) and signals.ndim != 2:
        raise ValueError(f"signals as an array must be 2-D (runs, samples), got shape "
                         f"{signals.shape}")
    if callable(signals):
        raise TypeError("signals must be a sequence (one per spec), got a callable: wrap it "
                        "in a list")
    sig_list: list[Signal] = list(signals)
    b = len(specs)
    if len(sig_list) != b:
        raise ValueError(f"signals has {len(sig_list)} entries; expected one per spec ({b})")
    n_seg = control_segments(specs, h)
    rec_bytes = b * (n_seg + 1) * layout.NREC * 8
    if record and rec_bytes > MAX_RECORD_BYTES:
        raise ValueError(
            f"record=True would need {rec_bytes / 2**30:.1f} GiB for {b} runs of {n_seg + 1} "
            f"samples (allowed up to {MAX_RECORD_BYTES / 2**30:.0f} GiB): pass record=False "
            "(scalars only) or a coarser signal_dt"
        )
    u = np.empty((b, n_seg))
    psi0 = np.zeros(b)
    for i, (sig, spec) in enumerate(zip(sig_list, specs, strict=True)):
        vals = _sample_signal(sig, n_seg + 1, h, "signal")
        if spec.excitation == "angle":
            psi0[i] = vals[0]
            u[i] = vals[1:]
        else:
            u[i] = vals[:-1]
    batch = KernelBatch(specs, dt=dt, num_threads=num_threads)
    batch.reset(psi0_rad=psi0)
    rec = np.zeros((b, n_seg + 1, layout.NREC)) if record else None
    batch.step(u, n_sub, rec)
    return _summarise(batch, rec)


def simulate(
    signal: Signal,
    track: str | Track | None = "iso3888-2",
    speed_kmh: float | None = None,
    steering: SteeringParams | None = None,
    vehicle: VehicleParams | None = None,
    dt: float = 1e-3,
    *,
    signal_dt: float | None = None,
    excitation: str = "angle",
    criterion: CriterionParams | None = None,
    duration_s: float | None = None,
    stop_on_violation: bool = False,
) -> SimResult:
    """Simulate one run; see ``SimResult``. ``track=None``: open ground for ``duration_s``."""
    spec = make_run_spec(track, speed_kmh, steering, vehicle, criterion, excitation,
                         stop_on_violation, duration_s)
    return simulate_batch([signal], [spec], dt=dt, signal_dt=signal_dt, record=True).run(0)


def simulate_steering(
    psi: ArrayLike, m_phi: ArrayLike, dt: float, steering: SteeringParams | None = None
) -> NDArray[np.float64]:
    """The steering system alone under prescribed psi(t) [rad] and M_phi(t) [Nm] sampled every
    ``dt`` (equal lengths; M_phi may be a scalar). Starts at rest, phi(0) = 0. Returns phi(t).
    """
    return simulate_steering_full(psi, m_phi, dt, steering)[0]


def simulate_steering_full(
    psi: ArrayLike, m_phi: ArrayLike, dt: float, steering: SteeringParams | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Like ``simulate_steering`` but returns (phi, phi_dot)."""
    dt = check_dt(dt)
    steering = steering or SteeringParams()
    psi_a = np.ascontiguousarray(psi, dtype=np.float64)
    if psi_a.ndim != 1 or psi_a.size < 2:
        raise ValueError("psi must be a 1-D array with at least 2 samples")
    m_a = np.asarray(m_phi, dtype=np.float64)
    if m_a.ndim != 0 and m_a.shape != psi_a.shape:
        raise ValueError(f"m_phi has shape {m_a.shape}; expected a scalar or one sample per "
                         f"psi sample, shape {psi_a.shape}")
    m_a = np.broadcast_to(m_a, psi_a.shape).copy()
    if not (np.all(np.isfinite(psi_a)) and np.all(np.isfinite(m_a))):
        raise ValueError("psi and m_phi must be finite")
    spec = RunSpec(steering=steering, track=None, speed_kmh=40.0, duration_s=1.0)
    check_stability(spec, dt)
    return kernel.steering_only(psi_a, m_a, dt, pack_params(spec))
