"""Stored open-loop steering-wheel signals: the two-pulse formula and the default feasible
signal of each track (the residual action mode plays them; ``baselines.sinusoid`` builds its
signal families on the same formula).

A two-pulse signal is (t1 [s], A1 [rad], f1 [Hz], t2 [s], A2 [rad], f2 [Hz]):
``psi(t) = A1 sin(2 pi f1 (t - t1))`` on ``[t1, t1 + 1/f1]`` minus ``A2 sin(2 pi f2 (t - t2))``
on ``[t2, t2 + 1/f2]``, 0 elsewhere (the pulses add where they overlap).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

# (name, low, high) of each two-pulse parameter: generic sanity ranges of any signal (a
# signal family's bounds are tighter and track-specific)
TWO_PULSE_LIMITS: tuple[tuple[str, float, float], ...] = (
    ("t1_s", 0.0, 600.0),
    ("a1_rad", -10.0, 10.0),
    ("f1_hz", 0.01, 20.0),
    ("t2_s", 0.0, 600.0),
    ("a2_rad", -10.0, 10.0),
    ("f2_hz", 0.01, 20.0),
)
# ... and of a two-pulse driver torque (torque excitation), amplitudes in Nm
TORQUE_PULSE_LIMITS: tuple[tuple[str, float, float], ...] = tuple(
    (name.replace("_rad", "_nm"), *((-200.0, 200.0) if name.endswith("_rad") else (lo, hi)))
    for name, lo, hi in TWO_PULSE_LIMITS)
# Feasible two-pulse signals (t1, A1, f1, t2, A2, f2) for the default car at each track's
# default speed, found with the CMA-ES optimiser (baselines.optimise, seed 0) on the nominal model
# under a_y <= 3.9 m/s^2 (a 0.1 m/s^2 margin to the 4 m/s^2 limit), rounded to 3 decimals.
DEFAULT_SIGNALS: dict[str, tuple[float, float, float, float, float, float]] = {
    "iso3888-2": (0.439, 1.84, 0.409, 2.448, 1.439, 0.362),
    "iso3888-1": (0.501, 0.905, 0.409, 3.429, 0.728, 0.368),
    "overtaking": (0.448, 0.134, 0.197, 12.865, 0.13, 0.193),
}


def two_pulse_samples(x: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
    """psi [rad] of B two-pulse signals at times t [s].

    ``x``: (B, 6) rows (t1, A1, f1, t2, A2, f2); ``t``: any shape S. Returns (B, *S).
    """
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    t = np.asarray(t, dtype=np.float64)
    shp = (x.shape[0],) + (1,) * t.ndim
    t1, a1, f1, t2, a2, f2 = (x[:, k].reshape(shp) for k in range(6))
    return _pulse(t, t1, a1, f1) - _pulse(t, t2, a2, f2)


def _pulse(t: NDArray[np.float64], t0: NDArray[np.float64] | float,
           a: NDArray[np.float64] | float, f: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """One full-period sine pulse of amplitude a starting at t0, zero elsewhere (broadcasting).

    The sine is evaluated inside the pulse only (a pulse covers a fraction of a long signal;
    the same values as ``np.where(on, a * sin(...), 0)``, at a fraction of its cost)."""
    on = (t >= t0) & (t <= t0 + 1.0 / f)
    phase = np.broadcast_to(2 * np.pi * f * (t - t0), on.shape)
    out = np.zeros(on.shape)
    out[on] = np.broadcast_to(a, on.shape)[on] * np.sin(phase[on])
    return out
