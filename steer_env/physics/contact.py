"""The body's distance to the track's bounds (``kernel.run_row`` calls it every substep): the
body rectangle against each segment's edge lines and end points (the cones), continuous in
time over a substep, with a fast path where the body is well inside one segment or far from
every cone. ``lanes_contact`` has the same arithmetic for the SIMD lanes.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from steer_env.physics import maths

# a fingerprint of the sources compiled in here (``steer_env.physics.jit_sources``; a test checks)
COMPILED_AGAINST = "48c3656e70e8"

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}
# small functions of the hot loop are inlined into it at numba's IR level (see ``kernel``)
_INLINE = {**_JIT, "inline": "always"}

# cones farther than this along the track from the body are left out of d [m]: no gate of the
# shipped tracks leaves the car more clearance, so kappa and every violation are exact
CONE_RANGE_M = 1.0


@njit(**_INLINE)
def _edge_distance(cy, yr, yl):
    return min(cy - yr, yl - cy)


@njit(**_INLINE)
def _corner(x, y, c, s, k, half_len, half_w):
    """Body corner k (0 front left, 1 front right, 2 rear right, 3 rear left) at pose
    (x, y, cos, sin) [m]."""
    fl = half_len if k < 2 else -half_len
    sl = half_w if (k == 0 or k == 3) else -half_w
    return x + fl * c - sl * s, y + fl * s + sl * c


@njit(**_INLINE)
def point_box_distance(u, v, half_len, half_w):
    """Distance [m] of a point (u, v) in body coordinates from the body rectangle (0 inside);
    ``maths.maximum`` for numba's builtin max (the same values), so that the lanes'
    vectorised loops can call it too."""
    du = maths.maximum(abs(u) - half_len, 0.0)
    dv = maths.maximum(abs(v) - half_w, 0.0)
    return math.sqrt(du * du + dv * dv)


@njit(**_INLINE)
def boundary_distance(x, y, c, s, xp, yp, cp, sp, half_len, half_w, seg, nseg):
    """Signed distance of the body to the bounds (> 0 clear, <= 0 touching or beyond) [m].

    Fast path of ``boundary_distance_full`` (same result): when the body's x-extent, now and
    at the previous substep, lies inside one segment, farther from its ends than the body is
    from its edges (than ``CONE_RANGE_M`` for a road edge, which leaves d_gate to the gates'
    cones), no cone is nearer than an edge and d follows from the extreme corner y values.
    Returns (d_all, d_gate, min_corner_x).
    """
    ext = half_len * abs(c) + half_w * abs(s)
    ext_p = half_len * abs(cp) + half_w * abs(sp)
    lo = min(x - ext, xp - ext_p)
    hi = max(x + ext, xp + ext_p)
    for j in range(nseg):
        if seg[j, 1] < lo:
            continue
        if seg[j, 0] < lo and hi < seg[j, 1]:
            ey = half_len * abs(s) + half_w * abs(c)
            dd = min((y - ey) - seg[j, 2], seg[j, 3] - (y + ey))
            is_gate = seg[j, 4] > 0.5
            m = min(max(dd, 0.0), CONE_RANGE_M) if is_gate else CONE_RANGE_M
            if seg[j, 0] < lo - m and hi + m < seg[j, 1]:
                return dd, (dd if is_gate else np.inf), x - ext
        break
    return boundary_distance_full(x, y, c, s, xp, yp, cp, sp, half_len, half_w, seg, nseg)


@njit(**_INLINE)
def boundary_distance_full(x, y, c, s, xp, yp, cp, sp, half_len, half_w, seg, nseg):
    """Signed distance of the body rectangle to the bounds [m], over the substep from the
    previous pose (xp, yp, cp, sp) to the current one (x, y, c, s).

    A segment bounds the body's part over its x-range: d <= 0 when that part reaches an edge
    line, minus the depth beyond it across the track; otherwise d is the Euclidean distance
    between the body and the nearest edge or cone (a segment's end point). Cones more than
    ``CONE_RANGE_M`` beyond the body's x-extent are left out, so d is exact wherever it is
    below that. A corner that entered or left a segment during the substep is also checked
    where it crossed the segment's end (corners move straight within a substep), so d
    converges at second order in the substep, and a contact that begins and ends between two
    samples is found: with the body translating, a cone can only pass through it if a corner
    crosses the cone's end of the segment beyond the edge line.
    Returns (d_all, d_gate, min_corner_x): d_all over all segments, d_gate over gates only.
    """
    reach = abs(x - xp) + half_len * abs(c - cp) + half_w * abs(s - sp)
    ext = half_len * abs(c) + half_w * abs(s)
    ext_p = half_len * abs(cp) + half_w * abs(sp)
    lo = min(x - ext, xp - ext_p)
    hi = max(x + ext, xp + ext_p)
    d_all = np.inf
    d_gate = np.inf
    for j in range(nseg):
        x0 = seg[j, 0]
        x1 = seg[j, 1]
        yr = seg[j, 2]
        yl = seg[j, 3]
        is_gate = seg[j, 4] > 0.5
        gap = max(x0 - hi, lo - x1)
        if gap > CONE_RANGE_M or (gap > 0.0 and gap >= (d_gate if is_gate else d_all)):
            continue  # clear of the body, and its cones farther than a bound found already
        dd = np.inf
        top = -np.inf  # the extreme y of the body's part over [x0, x1]
        bot = np.inf
        for k in range(4):
            cx, cy = _corner(x, y, c, s, k, half_len, half_w)
            if x0 <= cx <= x1:
                top = max(top, cy)
                bot = min(bot, cy)
            if abs(cx - x0) <= reach or abs(cx - x1) <= reach:
                px, py = _corner(xp, yp, cp, sp, k, half_len, half_w)
                for xe in (x0, x1):
                    if min(px, cx) < xe < max(px, cx):
                        lam = (xe - px) / (cx - px)
                        dd = min(dd, _edge_distance(py + lam * (cy - py), yr, yl))
            # where the side from this corner to the next crosses the segment's ends
            nx, ny = _corner(x, y, c, s, (k + 1) % 4, half_len, half_w)
            for xe in (x0, x1):
                if min(cx, nx) < xe < max(cx, nx):
                    ye = cy + (xe - cx) / (nx - cx) * (ny - cy)
                    top = max(top, ye)
                    bot = min(bot, ye)
        if top > -np.inf:
            dd = min(dd, yl - top, bot - yr)
        # the cones: distance from the body now
        for xe in (x0, x1):
            if max(xe - hi, lo - xe) > CONE_RANGE_M:
                continue
            for ye in (yr, yl):
                ux = xe - x
                uy = ye - y
                dd = min(dd, point_box_distance(ux * c + uy * s, -ux * s + uy * c, half_len,
                                                half_w))
        if dd < d_all:
            d_all = dd
        if is_gate and dd < d_gate:
            d_gate = dd
    return d_all, d_gate, x - ext
