"""atan, sin and cos for the kernel, in two forms that give the same bits: a branching form for
a row's own loop (``kernel.run_row``) and a select form that LLVM vectorises across the rows
of a block (``lanes``), so that a row's numbers do not depend on the path it takes.

Libm's functions cannot be vectorised here (the pip llvmlite has no SVML) and were most of a
substep's cost. Cephes' reductions and coefficients (S. L. Moshier, *Methods and Programs for
Mathematical Functions*, 1989), the sin/cos polynomials evaluated by Estrin's scheme. Against
numpy (``tests/test_kernel_lanes.py``): atan within 1 ulp; sin and cos within 2 ulp for
|x| <= 1e4 rad except near their zeros, where the error is below 1e-30 absolute (the kernel's
arguments stay below 10 rad); NaN gives NaN, atan(+-inf) = +-pi/2, sin and cos of |x| >= 1e15
(inf included) NaN. Also ``minimum`` / ``maximum``: Python's min / max as selects.
"""

from __future__ import annotations

import math

from numba import njit

# plain numba functions, which LLVM inlines where they are called (and vectorises there):
# numba-level inlining (inline="always") of their ~40 call sites made compiling the row kernel
# take 41 s instead of 6 s, for the same machine code speed
_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}

_PIO2 = 1.5707963267948966
_PIO4 = 0.7853981633974483
_MOREBITS = 6.123233995736765886130e-17  # pi/2 - float(pi/2)
_T3P8 = 2.41421356237309504880  # tan(3 pi / 8)
_FOPI = 1.27323954473516268615  # 4 / pi
# pi/4 in three parts, for the reduction x - j pi/4 without cancellation
_DP1 = 7.85398125648498535156e-1
_DP2 = 3.77489470793079817668e-8
_DP3 = 2.69515142907905952645e-15
_XMAX = 1e15  # beyond it the three-part reduction loses every digit


@njit(**_JIT)
def minimum(a: float, b: float) -> float:
    """``min(a, b)`` as Python and numba define it (a unless b < a, so NaN in a stays), as a
    select: numba's builtin keeps LLVM from vectorising the loop around it."""
    return b if b < a else a


@njit(**_JIT)
def maximum(a: float, b: float) -> float:
    """``max(a, b)`` (a unless b > a), as a select."""
    return b if b > a else a


_P = (-8.750608600031904122785e-1, -1.615753718733365076637e1, -7.500855792314704667340e1,
      -1.228866684490136173410e2, -6.485021904942025371773e1)
_Q = (2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
      4.853903996359136964868e2, 1.945506571482613964425e2)


@njit(**_JIT)
def _atan_reduced(xr: float) -> float:
    """atan(xr) for |xr| <= 0.66: Cephes' xr + xr z P(z) / Q(z), z = xr^2."""
    z = xr * xr
    p = (((_P[0] * z + _P[1]) * z + _P[2]) * z + _P[3]) * z + _P[4]
    q = ((((z + _Q[0]) * z + _Q[1]) * z + _Q[2]) * z + _Q[3]) * z + _Q[4]
    return xr * (z * p / q) + xr


@njit(**_JIT)
def atan(x: float) -> float:
    """arctan(x) [rad], branching form (a row's own loop): reduced to |xr| <= 0.66 by
    atan(x) = pi/4 + atan((x-1)/(x+1)) or pi/2 - atan(1/x). Bitwise equal to ``atan_lanes``."""
    ax = abs(x)
    if ax > _T3P8:
        r = _PIO2 + (_atan_reduced(-1.0 / ax) + _MOREBITS)
    elif ax > 0.66:
        r = _PIO4 + (_atan_reduced((ax - 1.0) / (ax + 1.0)) + 0.5 * _MOREBITS)
    else:
        r = _atan_reduced(ax)
    return -r if x < 0.0 else r


@njit(**_JIT)
def atan_lanes(x: float) -> float:
    """``atan`` in select form, which vectorises across rows (both reductions are computed):
    the small-argument case divides by 1.0 and adds 0.0 to a value >= 0, which leaves it as
    ``atan`` gives it."""
    ax = abs(x)
    big = ax > _T3P8
    mid = ax > 0.66
    num = -1.0 if big else (ax - 1.0 if mid else ax)
    den = ax if big else (ax + 1.0 if mid else 1.0)
    y0 = _PIO2 if big else (_PIO4 if mid else 0.0)
    more = _MOREBITS if big else (0.5 * _MOREBITS if mid else 0.0)
    r = y0 + (_atan_reduced(num / den) + more)
    return -r if x < 0.0 else r


@njit(**_JIT)
def _octant(ax: float) -> tuple[int, float]:
    """(octant, j) for ax = j pi/4 + z, j even, |z| <= pi/4; ax < 1e15."""
    j = int(ax * _FOPI)
    j += j & 1  # odd j rounds up: z in [-pi/4, pi/4]
    return j & 7, float(j)


@njit(**_JIT)
def _reduced(ax: float, y: float) -> float:
    """z = ax - y pi/4 in three steps (exact for y = 0)."""
    return ((ax - y * _DP1) - y * _DP2) - y * _DP3


# Cephes' polynomials in zz = z^2, evaluated by Estrin's scheme (half Horner's latency)
@njit(**_JIT)
def _sin_poly(z: float, zz: float) -> float:
    z4 = zz * zz
    a = 1.58962301576546568060e-10 * zz - 2.50507477628578072866e-8
    b = 2.75573136213857245213e-6 * zz - 1.98412698295895385996e-4
    c = 8.33333333332211858878e-3 * zz - 1.66666666666666307295e-1
    return z + z * zz * ((a * z4 + b) * z4 + c)


@njit(**_JIT)
def _cos_poly(zz: float) -> float:
    z4 = zz * zz
    a = -1.13585365213876817300e-11 * zz + 2.08757008419747316778e-9
    b = -2.75573141792967388112e-7 * zz + 2.48015872888517045348e-5
    c = -1.38888888888730564116e-3 * zz + 4.16666666666665929218e-2
    return 1.0 - 0.5 * zz + z4 * ((a * z4 + b) * z4 + c)


@njit(**_JIT)
def _sin_cos(x: float, cosine: bool) -> float:
    """sin(x) or cos(x), branching form: only the polynomial the octant needs."""
    ax = abs(x)
    if not ax < _XMAX:
        return math.nan
    octant, y = _octant(ax)
    z = ax if octant == 0 and y == 0.0 else _reduced(ax, y)
    zz = z * z
    r = _cos_poly(zz) if ((octant == 2) | (octant == 6)) != cosine else _sin_poly(z, zz)
    neg = ((octant == 2) | (octant == 4)) if cosine else ((octant >= 4) != (x < 0.0))
    return -r if neg else r


@njit(**_JIT)
def _sin_cos_lanes(x: float, cosine: bool) -> float:
    """``_sin_cos`` in select form (vectorises across rows): both polynomials, the same bits."""
    ax = abs(x)
    ok = ax < _XMAX
    octant, y = _octant(ax if ok else 0.0)
    z = _reduced(ax, y)
    zz = z * z
    r = _cos_poly(zz) if ((octant == 2) | (octant == 6)) != cosine else _sin_poly(z, zz)
    neg = ((octant == 2) | (octant == 4)) if cosine else ((octant >= 4) != (x < 0.0))
    r = -r if neg else r
    return r if ok else math.nan


@njit(**_JIT)
def sin(x: float) -> float:
    """sin(x), x [rad]; NaN for |x| >= 1e15 (and inf, NaN). Bitwise equal to ``sin_lanes``."""
    return _sin_cos(x, False)


@njit(**_JIT)
def cos(x: float) -> float:
    """cos(x), x [rad]; NaN for |x| >= 1e15 (and inf, NaN). Bitwise equal to ``cos_lanes``."""
    return _sin_cos(x, True)


@njit(**_JIT)
def sin_lanes(x: float) -> float:
    """``sin`` in select form (vectorises across rows)."""
    return _sin_cos_lanes(x, False)


@njit(**_JIT)
def cos_lanes(x: float) -> float:
    """``cos`` in select form (vectorises across rows)."""
    return _sin_cos_lanes(x, True)
