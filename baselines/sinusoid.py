"""The paper's piecewise sinusoid / constant steering-wheel signals (section 4) and their bounds.

Two representations of the same idea:

- ``TwoPulse(t1, A1, f1, t2, A2, f2)``: the default family, two full-period sine pulses of
  opposite sign with a hold (psi = 0) between them:
  ``psi(t) = A1 sin(2 pi f1 (t - t1))`` on ``[t1, t1 + 1/f1]``, ``-A2 sin(2 pi f2 (t - t2))`` on
  ``[t2, t2 + 1/f2]``, 0 elsewhere (the two pulses add where they overlap).
- ``PulseSequence(t0, pieces)``: a general sequence, from ``t0`` on, of half-sine lobes
  (``Lobe(duration, amplitude)``: ``A sin(pi tau / duration)``, 0 at both ends) and holds at zero
  (``Hold(duration)``); psi = 0 before ``t0`` and after the last piece. A full-period pulse is two
  lobes of equal duration and opposite amplitude, so every ``TwoPulse`` without overlap is a
  ``PulseSequence`` (``TwoPulse.as_sequence``).

Families (``TwoPulseFamily``, ``SequenceFamily``) map a point ``u`` of the unit cube to signal
parameters within physical bounds; the optimiser (``baselines.optimise``) searches the cube.
The two-pulse family places the second pulse after the first one's half period
(``t2 >= t1 + 1/(2 f1)``): the pulses may overlap by up to half a pulse, as the best ISO 3888-2
signals do; amplitudes and frequencies / durations are searched on a log scale.

Units: angles in steering-wheel rad (positive steers left, towards +Y), times in s,
frequencies in Hz. Sampled signals are arrays of shape (B, N) (B signals, N instants).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import astuple, dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from steer_env.batch import RunSpec
from steer_env.params import check_range
from steer_env.signals import TORQUE_PULSE_LIMITS, TWO_PULSE_LIMITS, two_pulse_samples


@dataclass(frozen=True)
class TwoPulse:
    """Two opposite full-period sine pulses: (t1 [s], A1 [rad], f1 [Hz], t2 [s], A2 [rad], f2 [Hz]).

    Callable: ``sig(t)`` with t [s] of any shape returns psi [rad] of the same shape.
    """

    t1_s: float
    a1_rad: float
    f1_hz: float
    t2_s: float
    a2_rad: float
    f2_hz: float

    def __post_init__(self) -> None:
        for name, lo, hi in TWO_PULSE_LIMITS:
            object.__setattr__(self, name, check_range("TwoPulse", name, getattr(self, name),
                                                       lo, hi))

    @classmethod
    def from_array(cls, x: ArrayLike) -> TwoPulse:
        """From (t1, A1, f1, t2, A2, f2), shape (6,)."""
        v = np.asarray(x, dtype=np.float64).reshape(-1)
        if v.size != 6:
            raise ValueError(f"a TwoPulse needs 6 parameters, got {v.size}")
        return cls(*(float(a) for a in v))

    def as_array(self) -> NDArray[np.float64]:
        """(t1, A1, f1, t2, A2, f2), shape (6,)."""
        return np.array(astuple(self), dtype=np.float64)

    def as_dict(self) -> dict[str, float]:
        return {name: float(getattr(self, name)) for name, _, _ in TWO_PULSE_LIMITS}

    @property
    def end_s(self) -> float:
        """When the signal is back at zero for good [s]."""
        return max(self.t1_s + 1.0 / self.f1_hz, self.t2_s + 1.0 / self.f2_hz)

    @property
    def hold_s(self) -> float:
        """Gap from the end of the first pulse to the start of the second [s] (< 0: overlap)."""
        return self.t2_s - (self.t1_s + 1.0 / self.f1_hz)

    def as_sequence(self) -> PulseSequence:
        """The same signal as a PulseSequence (needs ``hold_s >= 0``)."""
        if self.hold_s < 0.0:
            raise ValueError(f"the pulses overlap (hold {self.hold_s:.4g} s): not a sequence")
        h1, h2 = 0.5 / self.f1_hz, 0.5 / self.f2_hz
        return PulseSequence(self.t1_s, (
            Lobe(h1, self.a1_rad), Lobe(h1, -self.a1_rad), Hold(self.hold_s),
            Lobe(h2, -self.a2_rad), Lobe(h2, self.a2_rad),
        ))

    def __call__(self, t: ArrayLike) -> NDArray[np.float64]:
        return two_pulse_samples(self.as_array()[None, :], np.asarray(t, dtype=np.float64))[0]


@dataclass(frozen=True)
class TorquePulse:
    """The two-pulse form as a driver torque on the steering wheel (torque excitation):
    (t1 [s], A1 [Nm], f1 [Hz], t2 [s], A2 [Nm], f2 [Hz]), ``M_d(t)`` by the formula of
    ``TwoPulse``. Callable: ``sig(t)`` with t [s] of any shape returns M_d [Nm]."""

    t1_s: float
    a1_nm: float
    f1_hz: float
    t2_s: float
    a2_nm: float
    f2_hz: float

    def __post_init__(self) -> None:
        for name, lo, hi in TORQUE_PULSE_LIMITS:
            object.__setattr__(self, name, check_range("TorquePulse", name,
                                                       getattr(self, name), lo, hi))

    @classmethod
    def from_array(cls, x: ArrayLike) -> TorquePulse:
        """From (t1, A1, f1, t2, A2, f2), shape (6,)."""
        v = np.asarray(x, dtype=np.float64).reshape(-1)
        if v.size != 6:
            raise ValueError(f"a TorquePulse needs 6 parameters, got {v.size}")
        return cls(*(float(a) for a in v))

    def as_array(self) -> NDArray[np.float64]:
        return np.array(astuple(self), dtype=np.float64)

    def as_dict(self) -> dict[str, float]:
        return {name: float(getattr(self, name)) for name, _, _ in TORQUE_PULSE_LIMITS}

    def __call__(self, t: ArrayLike) -> NDArray[np.float64]:
        return two_pulse_samples(self.as_array()[None, :], np.asarray(t, dtype=np.float64))[0]


# --- general sequences ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Lobe:
    """A half-sine lobe ``amplitude * sin(pi * tau / duration)``, tau in [0, duration]."""

    duration_s: float
    amplitude_rad: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "duration_s",
                           check_range("Lobe", "duration_s", self.duration_s, 1e-3, 600.0))
        object.__setattr__(self, "amplitude_rad",
                           check_range("Lobe", "amplitude_rad", self.amplitude_rad, -10.0, 10.0))


@dataclass(frozen=True)
class Hold:
    """psi held at zero for ``duration`` [s] (0 allowed)."""

    duration_s: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "duration_s",
                           check_range("Hold", "duration_s", self.duration_s, 0.0, 600.0))


Piece = Lobe | Hold


@dataclass(frozen=True)
class PulseSequence:
    """From ``t0_s`` on, half-sine lobes and zero holds one after another; 0 outside.

    Continuous (every piece starts and ends at 0); psi' jumps at lobe boundaries only.
    """

    t0_s: float
    pieces: tuple[Piece, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        object.__setattr__(self, "t0_s", check_range("PulseSequence", "t0_s", self.t0_s,
                                                     0.0, 600.0))
        pieces = tuple(self.pieces)
        for p in pieces:
            if not isinstance(p, (Lobe, Hold)):
                raise TypeError(f"PulseSequence pieces must be Lobe or Hold, got {type(p)}")
        object.__setattr__(self, "pieces", pieces)

    @property
    def pattern(self) -> str:
        """One letter per piece: 'L' lobe, 'H' hold (e.g. 'LLHLL' for the two-pulse form)."""
        return "".join("L" if isinstance(p, Lobe) else "H" for p in self.pieces)

    @property
    def end_s(self) -> float:
        return self.t0_s + sum(p.duration_s for p in self.pieces)

    def as_array(self) -> NDArray[np.float64]:
        """(t0, then per piece its duration and, for a lobe, its amplitude)."""
        out = [self.t0_s]
        for p in self.pieces:
            out.append(p.duration_s)
            if isinstance(p, Lobe):
                out.append(p.amplitude_rad)
        return np.array(out, dtype=np.float64)

    @classmethod
    def from_array(cls, pattern: str, x: ArrayLike) -> PulseSequence:
        """Inverse of ``as_array`` for a pattern of 'L' and 'H'."""
        v = [float(a) for a in np.asarray(x, dtype=np.float64).reshape(-1)]
        n = 1 + sum(2 if c == "L" else 1 for c in _check_pattern(pattern))
        if len(v) != n:
            raise ValueError(f"pattern {pattern!r} needs {n} parameters, got {len(v)}")
        pieces: list[Piece] = []
        k = 1
        for c in pattern:
            if c == "L":
                pieces.append(Lobe(v[k], v[k + 1]))
                k += 2
            else:
                pieces.append(Hold(v[k]))
                k += 1
        return cls(v[0], tuple(pieces))

    def __call__(self, t: ArrayLike) -> NDArray[np.float64]:
        return sequence_samples(self.pattern, self.as_array()[None, :],
                                np.asarray(t, dtype=np.float64))[0]


def _check_pattern(pattern: str) -> str:
    if not pattern or any(c not in "LH" for c in pattern):
        raise ValueError(f"pattern = {pattern!r} must be a non-empty string of 'L' and 'H'")
    if "L" not in pattern:
        raise ValueError(f"pattern = {pattern!r} needs at least one lobe 'L'")
    return pattern


def sequence_samples(pattern: str, x: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
    """psi [rad] of B pulse sequences of one pattern at times t [s].

    ``x``: (B, n) rows as ``PulseSequence.as_array``; ``t``: any shape S. Returns (B, *S).
    """
    _check_pattern(pattern)
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    t = np.asarray(t, dtype=np.float64)
    shp = (x.shape[0],) + (1,) * t.ndim
    out = np.zeros(shp[:1] + t.shape)
    start = x[:, 0].reshape(shp)
    k = 1
    for c in pattern:
        dur = x[:, k].reshape(shp)
        if c == "L":
            amp = x[:, k + 1].reshape(shp)
            tau = t - start
            on = (tau >= 0.0) & (tau < dur)
            out = out + np.where(on, amp * np.sin(np.pi * np.clip(tau / dur, 0.0, 1.0)), 0.0)
            k += 2
        else:
            k += 1
        start = start + dur
    return out


# --- families with bounds -------------------------------------------------------------------------
# Smallest searched amplitude as a fraction of the largest (amplitudes on a log scale).
AMPLITUDE_RANGE = 0.02

def _log_map(u: NDArray[np.float64], lo: float, hi: float) -> NDArray[np.float64]:
    return lo * (hi / lo) ** u


def _log_unmap(v: NDArray[np.float64], lo: float, hi: float) -> NDArray[np.float64]:
    return np.log(v / lo) / math.log(hi / lo)


@dataclass(frozen=True)
class SignalBounds:
    """Physical bounds of a signal family for one track and speed.

    ``t_start_max_s``: latest start of the first pulse [s]; ``amplitude_max_rad``: largest
    steering-wheel amplitude [rad] (the smallest is ``amplitude_max_rad * AMPLITUDE_RANGE``,
    amplitudes are searched on a log scale); ``freq_min_hz`` / ``freq_max_hz``: full-period pulse
    frequencies [Hz] (a lobe lasts half a period); ``hold_max_s``: longest hold [s].
    """

    t_start_max_s: float
    amplitude_max_rad: float
    freq_min_hz: float
    freq_max_hz: float
    hold_max_s: float

    def __post_init__(self) -> None:
        check_range("SignalBounds", "t_start_max_s", self.t_start_max_s, 0.0, 600.0)
        check_range("SignalBounds", "amplitude_max_rad", self.amplitude_max_rad, 1e-3, 10.0)
        check_range("SignalBounds", "freq_min_hz", self.freq_min_hz, 0.01, 20.0)
        check_range("SignalBounds", "freq_max_hz", self.freq_max_hz, self.freq_min_hz * 1.0001,
                    20.0)
        check_range("SignalBounds", "hold_max_s", self.hold_max_s, 0.0, 600.0)

    @property
    def amplitude_min_rad(self) -> float:
        return self.amplitude_max_rad * AMPLITUDE_RANGE

    @classmethod
    def for_spec(cls, spec: RunSpec, amplitude_factor: float = 2.5) -> SignalBounds:
        """Bounds from the track, speed and car of a run.

        Amplitude: ``amplitude_factor`` times the steering-wheel angle of steady cornering at the
        a_y limit (linear bicycle model, ``p (l/V^2 + K_us) a_lim``) plus twice the effective
        dead zone (freeplay + friction gap). Frequencies: from one pulse per nominal manoeuvre
        time T up to 2 Hz (a fast human hand). Start of the first pulse: within T/2; hold:
        up to T.
        """
        if spec.track is None:
            raise ValueError("signal bounds need a track (spec.track is None)")
        t_nom = spec.nominal_time_s
        v = spec.speed_mps
        veh, st = spec.vehicle, spec.steering
        lim = spec.criterion.a_y_limit_mps2
        delta = (veh.wheelbase_m / v**2 + veh.understeer_gradient_rad_s2_per_m) * lim
        a_max = amplitude_factor * st.gear_ratio * delta + 2.0 * st.effective_dead_zone_rad
        return cls(
            t_start_max_s=0.5 * t_nom,
            amplitude_max_rad=min(a_max, 10.0),
            freq_min_hz=max(1.0 / t_nom, 0.01),
            freq_max_hz=2.0,
            hold_max_s=t_nom,
        )


@dataclass(frozen=True)
class TorqueBounds:
    """Physical bounds of a two-pulse driver torque (torque excitation) for one track and
    speed: as ``SignalBounds`` with the amplitudes in Nm (``amplitude_max_nm``; the smallest is
    ``AMPLITUDE_RANGE`` of it, searched on a log scale)."""

    t_start_max_s: float
    amplitude_max_nm: float
    freq_min_hz: float
    freq_max_hz: float
    hold_max_s: float

    def __post_init__(self) -> None:
        check_range("TorqueBounds", "t_start_max_s", self.t_start_max_s, 0.0, 600.0)
        check_range("TorqueBounds", "amplitude_max_nm", self.amplitude_max_nm, 1e-3, 200.0)
        check_range("TorqueBounds", "freq_min_hz", self.freq_min_hz, 0.01, 20.0)
        check_range("TorqueBounds", "freq_max_hz", self.freq_max_hz, self.freq_min_hz * 1.0001,
                    20.0)
        check_range("TorqueBounds", "hold_max_s", self.hold_max_s, 0.0, 600.0)

    @property
    def amplitude_min_nm(self) -> float:
        return self.amplitude_max_nm * AMPLITUDE_RANGE

    @classmethod
    def for_spec(cls, spec: RunSpec, amplitude_factor: float = 2.5) -> TorqueBounds:
        """Bounds from the track, speed, car and steering of a run; times and frequencies as
        ``SignalBounds.for_spec``.

        Amplitude: ``amplitude_factor`` times the driver torque of a pulse that reaches the a_y
        limit: the steady torque of cornering there (aligning moment ``trail * F_yf`` with
        ``F_yf = m a_lim l_r / L``, self-centring ``k_sc phi`` and static friction, all over
        the gear ratio p) plus the viscous torque of the steering wheel and the wheels,
        ``(c_psi + mu_phi / p^2) psi'``, for a pulse of the steady steering-wheel angle at one
        pulse per half manoeuvre time (2 / T).
        """
        angle = SignalBounds.for_spec(spec)
        veh, st = spec.vehicle, spec.steering
        lim = spec.criterion.a_y_limit_mps2
        phi = (veh.wheelbase_m / spec.speed_mps**2 + veh.understeer_gradient_rad_s2_per_m) * lim
        f_yf = veh.mass_kg * lim * veh.l_rear_m / veh.wheelbase_m
        p = st.gear_ratio
        steady = (veh.trail_m * f_yf + st.centring_stiffness_nm_per_rad * phi
                  + st.friction_static_nm) / p
        viscous = ((st.steering_wheel_damping_nms_per_rad + st.damping_nms_per_rad / p**2)
                   * 2.0 * math.pi * (2.0 / spec.nominal_time_s) * p * phi)
        return cls(
            t_start_max_s=angle.t_start_max_s,
            amplitude_max_nm=min(amplitude_factor * (steady + viscous), 200.0),
            freq_min_hz=angle.freq_min_hz,
            freq_max_hz=angle.freq_max_hz,
            hold_max_s=angle.hold_max_s,
        )


class TwoPulseFamily:
    """The default family on the unit cube: u = (t1, A1, f1, hold, A2, f2) scaled to bounds.

    t1 in [0, t_start_max] (linear), A in [amplitude_min, amplitude_max] (log), f in [freq_min,
    freq_max] (log); the second pulse starts between the end of the first pulse's positive lobe
    and a hold of ``hold_max`` after its end: ``t2 = t1 + 1/(2 f1) + u3 (1/(2 f1) + hold_max)``.
    So the pulses may overlap by up to half of the first (they add there, as in ``TwoPulse``):
    the best ISO 3888-2 signals do overlap, the second pulse's right lobe merging with the
    first's. Amplitudes are non-negative: the first pulse steers left first, the second right
    first (the lane changes of the tracks here all go left, then back).
    """

    dim = 6
    names = ("t1_s", "a1_rad", "f1_hz", "t2_s", "a2_rad", "f2_hz")

    def __init__(self, bounds: SignalBounds) -> None:
        self.bounds = bounds

    @property
    def amplitude_range(self) -> tuple[float, float]:
        """The smallest and largest amplitude searched (steering-wheel rad)."""
        return self.bounds.amplitude_min_rad, self.bounds.amplitude_max_rad

    def decode(self, u: ArrayLike) -> NDArray[np.float64]:
        """(B, 6) unit-cube points -> (B, 6) TwoPulse parameters (clipped to the cube first)."""
        b = self.bounds
        a_lo, a_hi = self.amplitude_range
        u = np.clip(np.atleast_2d(np.asarray(u, dtype=np.float64)), 0.0, 1.0)
        if u.shape[1] != 6:
            raise ValueError(f"u must have 6 columns, got {u.shape}")
        t1 = u[:, 0] * b.t_start_max_s
        a1 = _log_map(u[:, 1], a_lo, a_hi)
        f1 = _log_map(u[:, 2], b.freq_min_hz, b.freq_max_hz)
        t2 = t1 + 0.5 / f1 + u[:, 3] * (0.5 / f1 + b.hold_max_s)
        a2 = _log_map(u[:, 4], a_lo, a_hi)
        f2 = _log_map(u[:, 5], b.freq_min_hz, b.freq_max_hz)
        return np.stack([t1, a1, f1, t2, a2, f2], axis=1)

    def encode(self, x: ArrayLike) -> NDArray[np.float64]:
        """Inverse of ``decode`` (may fall outside the cube if x is outside the bounds)."""
        b = self.bounds
        a_lo, a_hi = self.amplitude_range
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))
        t1, a1, f1, t2, a2, f2 = x.T
        gap = (t2 - t1 - 0.5 / f1) / (0.5 / f1 + b.hold_max_s)
        return np.stack([
            t1 / b.t_start_max_s if b.t_start_max_s > 0 else np.zeros_like(t1),
            _log_unmap(a1, a_lo, a_hi),
            _log_unmap(f1, b.freq_min_hz, b.freq_max_hz),
            gap,
            _log_unmap(a2, a_lo, a_hi),
            _log_unmap(f2, b.freq_min_hz, b.freq_max_hz),
        ], axis=1)

    def samples(self, x: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
        """psi (B, N) of parameter rows x (B, 6) at times t (N,)."""
        return two_pulse_samples(x, t)

    def signal(self, x: ArrayLike) -> TwoPulse:
        return TwoPulse.from_array(x)

    def describe(self, x: ArrayLike) -> dict[str, float]:
        return TwoPulse.from_array(x).as_dict()


class TorquePulseFamily(TwoPulseFamily):
    """The two-pulse family as a driver torque (torque excitation): the same unit cube and
    timing as ``TwoPulseFamily``, amplitudes in Nm within ``TorqueBounds``; its points are
    ``TorquePulse`` signals."""

    names = ("t1_s", "a1_nm", "f1_hz", "t2_s", "a2_nm", "f2_hz")

    def __init__(self, bounds: TorqueBounds) -> None:
        self.bounds = bounds  # type: ignore[assignment]

    @property
    def amplitude_range(self) -> tuple[float, float]:
        """The smallest and largest amplitude searched (Nm)."""
        b = self.bounds
        assert isinstance(b, TorqueBounds)
        return b.amplitude_min_nm, b.amplitude_max_nm

    def signal(self, x: ArrayLike) -> TorquePulse:  # type: ignore[override]
        return TorquePulse.from_array(x)

    def describe(self, x: ArrayLike) -> dict[str, float]:
        return TorquePulse.from_array(x).as_dict()


class SequenceFamily:
    """A general pulse sequence of a fixed pattern on the unit cube.

    u = (t0, then per piece: lobe duration (log, from 1/(2 freq_max) to 1/(2 freq_min)) and
    signed amplitude (linear in [-amplitude_max, amplitude_max]), or hold duration (linear in
    [0, hold_max])). ``signs``: optional fixed sign per lobe (+1 / -1) so that the amplitude's
    magnitude is searched in [amplitude_min, amplitude_max] (log) with that sign (e.g. the
    two-pulse form 'LLHLL' with signs (+1, -1, -1, +1)); None leaves each sign free.
    """

    def __init__(self, bounds: SignalBounds, pattern: str = "LLHLL",
                 signs: Sequence[int] | None = None) -> None:
        self.bounds = bounds
        self.pattern = _check_pattern(pattern)
        n_lobes = pattern.count("L")
        if signs is not None:
            signs = tuple(int(s) for s in signs)
            if len(signs) != n_lobes or any(s not in (-1, 1) for s in signs):
                raise ValueError(f"signs must be {n_lobes} values of +1 or -1, got {signs}")
        self.signs = signs
        self.dim = 1 + sum(2 if c == "L" else 1 for c in pattern)
        names = ["t0_s"]
        for i, c in enumerate(pattern):
            if c == "L":
                names += [f"lobe{i}_duration_s", f"lobe{i}_amplitude_rad"]
            else:
                names.append(f"hold{i}_duration_s")
        self.names = tuple(names)

    def decode(self, u: ArrayLike) -> NDArray[np.float64]:
        """(B, dim) unit-cube points -> (B, dim) ``PulseSequence.as_array`` rows."""
        b = self.bounds
        u = np.clip(np.atleast_2d(np.asarray(u, dtype=np.float64)), 0.0, 1.0)
        if u.shape[1] != self.dim:
            raise ValueError(f"u must have {self.dim} columns, got {u.shape}")
        x = np.empty_like(u)
        x[:, 0] = u[:, 0] * b.t_start_max_s
        d_lo, d_hi = 0.5 / b.freq_max_hz, 0.5 / b.freq_min_hz
        k, j = 1, 0
        for c in self.pattern:
            if c == "L":
                x[:, k] = _log_map(u[:, k], d_lo, d_hi)
                if self.signs is None:
                    x[:, k + 1] = (2.0 * u[:, k + 1] - 1.0) * b.amplitude_max_rad
                else:
                    x[:, k + 1] = self.signs[j] * _log_map(u[:, k + 1], b.amplitude_min_rad,
                                                           b.amplitude_max_rad)
                k += 2
                j += 1
            else:
                x[:, k] = u[:, k] * b.hold_max_s
                k += 1
        return x

    def samples(self, x: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
        return sequence_samples(self.pattern, x, t)

    def signal(self, x: ArrayLike) -> PulseSequence:
        return PulseSequence.from_array(self.pattern, x)

    def describe(self, x: ArrayLike) -> dict[str, float]:
        v = np.asarray(x, dtype=np.float64).reshape(-1)
        return {n: float(a) for n, a in zip(self.names, v, strict=True)}


class SymmetricTwoPulseFamily:
    """The two-pulse form with equal pulses (A2 = A1, f2 = f1): u = (t1, A, f, gap), 4-D.

    Decodes to the same six ``TwoPulse`` parameters as ``TwoPulseFamily`` (whose bounds it
    shares), so its optima are points of the full family; a cheaper first search where the best
    signal is nearly symmetric (overtaking: the lane change out and back are alike).
    """

    dim = 4
    names = ("t1_s", "a_rad", "f_hz", "t2_s")

    def __init__(self, bounds: SignalBounds) -> None:
        self.bounds = bounds
        self._full = TwoPulseFamily(bounds)

    @classmethod
    def of(cls, full: TwoPulseFamily) -> SymmetricTwoPulseFamily:
        """The symmetric subfamily of ``full`` (a ``TwoPulseFamily`` or ``TorquePulseFamily``:
        its bounds, units and signals)."""
        sym = cls.__new__(cls)
        sym.bounds = full.bounds  # type: ignore[assignment]
        sym._full = full
        return sym

    def decode(self, u: ArrayLike) -> NDArray[np.float64]:
        """(B, 4) unit-cube points -> (B, 6) TwoPulse parameters."""
        u = np.atleast_2d(np.asarray(u, dtype=np.float64))
        if u.shape[1] != 4:
            raise ValueError(f"u must have 4 columns, got {u.shape}")
        return self._full.decode(np.stack([u[:, 0], u[:, 1], u[:, 2], u[:, 3], u[:, 1],
                                           u[:, 2]], axis=1))

    # decoded points are full TwoPulse parameters: the rest is the full family's
    def samples(self, x: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
        return self._full.samples(x, t)

    def signal(self, x: ArrayLike) -> TwoPulse:
        return self._full.signal(x)

    def describe(self, x: ArrayLike) -> dict[str, float]:
        return self._full.describe(x)
