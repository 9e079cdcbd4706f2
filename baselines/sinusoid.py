"""The paper's piecewise sinusoid / constant steering-wheel signals (section 4).

The default family is two full-period sine pulses of opposite sign with a hold between them:
``psi(t) = A1 sin(2 pi f1 (t - t1))`` on ``[t1, t1 + 1/f1]``, then 0 until ``t2``, then
``-A2 sin(2 pi f2 (t - t2))`` on ``[t2, t2 + 1/f2]``, then 0. Angles in steering-wheel rad,
times in s, frequencies in Hz.
"""

from __future__ import annotations

from dataclasses import astuple, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from steer_env.params import check_range


@dataclass(frozen=True)
class TwoPulse:
    """Two opposite full-period sine pulses: (t1, A1, f1, t2, A2, f2)."""

    t1_s: float
    a1_rad: float
    f1_hz: float
    t2_s: float
    a2_rad: float
    f2_hz: float

    def __post_init__(self) -> None:
        for name, lo, hi in (
            ("t1_s", 0.0, 600.0),
            ("a1_rad", -10.0, 10.0),
            ("f1_hz", 0.01, 20.0),
            ("t2_s", 0.0, 600.0),
            ("a2_rad", -10.0, 10.0),
            ("f2_hz", 0.01, 20.0),
        ):
            object.__setattr__(self, name, check_range("TwoPulse", name, getattr(self, name),
                                                       lo, hi))

    def as_array(self) -> NDArray[np.float64]:
        return np.array(astuple(self), dtype=np.float64)

    def __call__(self, t: ArrayLike) -> NDArray[np.float64]:
        t = np.asarray(t, dtype=np.float64)
        return _pulse(t, self.t1_s, self.a1_rad, self.f1_hz) - _pulse(
            t, self.t2_s, self.a2_rad, self.f2_hz
        )


def _pulse(t: NDArray[np.float64], t0: float, a: float, f: float) -> NDArray[np.float64]:
    """One full-period sine pulse of amplitude a starting at t0, zero elsewhere."""
    on = (t >= t0) & (t <= t0 + 1.0 / f)
    return np.where(on, a * np.sin(2 * np.pi * f * (t - t0)), 0.0)
