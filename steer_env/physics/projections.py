"""The luz(...) and tar(...) projections of eq. (1)-(2), numpy-broadcasting.

``luz(x, a)`` is the dead zone of half-width ``a``; ``tar(x, a)`` its inverse, which is
set-valued at ``x = 0`` (the interval [-a, a]); here ``tar(0, a) == 0``, and the friction law
of the kernel handles the stick branch separately. Both are elementwise math: a NaN ``x`` gives
NaN, as the formulas of eq. (1)-(2) do.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def _check_a(a: NDArray[np.float64]) -> None:
    if np.any(~np.isfinite(a)) or np.any(a < 0):
        raise ValueError("luz/tar: a must be finite and >= 0 (allowed [0, inf))")


def luz(x: ArrayLike, a: ArrayLike) -> NDArray[np.float64] | float:
    """Dead zone ``x + (|x - a| - |x + a|) / 2`` for ``a >= 0``.

    Evaluated in the equivalent branch form (``x - a`` above ``a``, ``x + a`` below ``-a``,
    0 between) so that the dead zone is exactly 0.0 in floating point, as in the kernel.
    """
    xa = np.asarray(x, dtype=np.float64)
    aa = np.asarray(a, dtype=np.float64)
    _check_a(aa)
    # NaN fails both comparisons: pass it through rather than into the dead zone's 0.0
    inside = np.where(np.isnan(xa), xa, 0.0)
    out = np.where(xa > aa, xa - aa, np.where(xa < -aa, xa + aa, inside))
    return float(out) if out.ndim == 0 else out


def tar(x: ArrayLike, a: ArrayLike) -> NDArray[np.float64] | float:
    """Inverse dead zone: ``x + a * sign(x)`` (0 at ``x = 0``)."""
    xa = np.asarray(x, dtype=np.float64)
    aa = np.asarray(a, dtype=np.float64)
    _check_a(aa)
    out = xa + aa * np.sign(xa)
    return float(out) if out.ndim == 0 else out
