"""The boundary distance of ``lanes``' blocks: the same results as
``contact.boundary_distance`` per lane, in three steps per substep: where the body is inside
one segment or in a gap far from every cone (``fast_boundary``, vectorised); the exact
contact where the body meets one segment end and nothing else is within reach
(``one_segment_contact``, vectorised, selects); the exact contact of the rest, lane by lane
(``boundary``). Also the layout of the blocks' per-lane scratch array X, which the dynamics
loops share.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from steer_env.physics import contact, layout, maths

# a fingerprint of the sources compiled in here (``steer_env.physics.jit_sources``; a test checks)
COMPILED_AGAINST = "6f61010f0ec3"

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}
_INLINE = {**_JIT, "inline": "always"}

# rows of the per-lane scratch array X
(X_ACT, X_PSI0, X_INV_V, X_INV_MASS, X_INV_IZ, X_INV_SPAN, X_D_ALL, X_D_GATE, X_MIN_CX, X_FULL,
 X_XP, X_YP, X_CP, X_SP, X_LO, X_CUR_X0, X_CUR_X1, X_CUR_YR, X_CUR_YL, X_CUR_GATE,
 X_PREV_X1, X_NEXT_X0, X_PSI_T, X_PSID_T, X_HI) = range(25)
NX = 25

# the one-segment contact's vector loop costs about 7 ns a lane (all of the block's), the
# scalar exact contact about 45 ns a lane that needs it: the loop runs where at least one in
# this many of the block's lanes needs it
ONE_SEGMENT_LANES_PER_USE = 6


@njit(**_INLINE)
def cursor(seg, nseg, lo, X, ln):
    """Point lane ln's segment cursor at the first segment ending at or beyond lo."""
    j = 0
    while j < nseg and seg[j, 1] < lo:
        j += 1
    X[X_PREV_X1, ln] = seg[j - 1, 1] if j > 0 else -np.inf
    X[X_NEXT_X0, ln] = seg[j + 1, 0] if j + 1 < nseg else np.inf
    if j < nseg:
        X[X_CUR_X0, ln] = seg[j, 0]
        X[X_CUR_X1, ln] = seg[j, 1]
        X[X_CUR_YR, ln] = seg[j, 2]
        X[X_CUR_YL, ln] = seg[j, 3]
        X[X_CUR_GATE, ln] = seg[j, 4]
    else:
        X[X_CUR_X0, ln] = np.inf
        X[X_CUR_X1, ln] = np.inf
        X[X_CUR_YR, ln] = 0.0
        X[X_CUR_YL, ln] = 0.0
        X[X_CUR_GATE, ln] = 0.0


@njit(**_INLINE)
def fast_boundary(L, Q, X, nl):
    """Phase 2a: the boundary distance where the body is inside the cursor's segment or in a
    gap, clear of every cone (``contact.boundary_distance``'s fast path); ``X_FULL`` =
    1.0 for the active lanes where neither holds (returns how many), 2.0 where the cursor is
    wrong."""
    n_full = 0
    for ln in range(nl):
        act = X[X_ACT, ln] != 0.0
        half_len = Q[layout.P_HALF_LEN, ln]
        half_w = Q[layout.P_HALF_W, ln]
        x = L[layout.S_X, ln]
        y = L[layout.S_Y, ln]
        c = L[layout.S_COS, ln]
        s = L[layout.S_SIN, ln]
        x0 = X[X_CUR_X0, ln]
        x1 = X[X_CUR_X1, ln]
        prev_x1 = X[X_PREV_X1, ln]
        yr = X[X_CUR_YR, ln]
        yl = X[X_CUR_YL, ln]
        gate = X[X_CUR_GATE, ln] > 0.5
        ext = half_len * abs(c) + half_w * abs(s)
        ext_p = half_len * abs(X[X_CP, ln]) + half_w * abs(X[X_SP, ln])
        xp = X[X_XP, ln]
        lo = maths.minimum(x - ext, xp - ext_p)
        hi = maths.maximum(x + ext, xp + ext_p)
        valid = x1 >= lo and prev_x1 < lo
        ey = half_len * abs(s) + half_w * abs(c)
        dd = maths.minimum((y - ey) - yr, yl - (y + ey))
        cone_range = contact.CONE_RANGE_M
        m = maths.minimum(maths.maximum(dd, 0.0), cone_range) if gate else cone_range
        inside = valid and x0 < lo and hi < x1 and x0 < lo - m and hi + m < x1
        gap = valid and x0 - hi > contact.CONE_RANGE_M and lo - prev_x1 > contact.CONE_RANGE_M
        X[X_D_ALL, ln] = dd if inside else np.inf
        X[X_D_GATE, ln] = dd if (inside and gate) else np.inf
        X[X_MIN_CX, ln] = x - ext
        X[X_LO, ln] = lo
        X[X_HI, ln] = hi
        # 1.0: the exact path (the cursor is right), 2.0: the cursor moved (``boundary``)
        full = 0.0 if (inside or gap or not act) else (1.0 if valid else 2.0)
        X[X_FULL, ln] = full
        n_full += 1 if full == 1.0 else 0
    return n_full


@njit(**_INLINE)
def _side_crossing(xe, cx, cy, nx, ny, top, bot):
    """``contact.boundary_distance_full``'s update of the extreme y values where the side
    from corner (cx, cy) to (nx, ny) crosses x = xe, in select form."""
    cr = maths.minimum(cx, nx) < xe and xe < maths.maximum(cx, nx)
    ye = cy + (xe - cx) / (nx - cx) * (ny - cy)
    return (maths.maximum(top, ye) if cr else top), (maths.minimum(bot, ye) if cr else bot)


@njit(**_INLINE)
def one_segment_contact(L, Q, X, nl):
    """Phase 2b: ``contact.boundary_distance_full`` in select form for the lanes phase
    2a left to the exact contact (``X_FULL`` = 1) where it reduces to one segment with one end near
    the body (its cones within ``CONE_RANGE_M``, no other segment within it, no corner
    crossing an end during the substep): the same operations in the same order, so the same
    bits. ``X_FULL`` = 0 where it has set the distances; the other lanes keep theirs."""
    rng = contact.CONE_RANGE_M
    for ln in range(nl):
        x = L[layout.S_X, ln]
        y = L[layout.S_Y, ln]
        c = L[layout.S_COS, ln]
        s = L[layout.S_SIN, ln]
        cp = X[X_CP, ln]
        sp = X[X_SP, ln]
        hl = Q[layout.P_HALF_LEN, ln]
        hw = Q[layout.P_HALF_W, ln]
        x0 = X[X_CUR_X0, ln]
        x1 = X[X_CUR_X1, ln]
        yr = X[X_CUR_YR, ln]
        yl = X[X_CUR_YL, ln]
        gate = X[X_CUR_GATE, ln] > 0.5
        lo = X[X_LO, ln]  # the body's x-extent over the substep, from phase 2a
        hi = X[X_HI, ln]
        xp = X[X_XP, ln]
        full = X[X_FULL, ln]
        d_all_old = X[X_D_ALL, ln]
        d_gate_old = X[X_D_GATE, ln]
        reach = abs(x - xp) + hl * abs(c - cp) + hw * abs(s - sp)
        # the four corners (``kernel._corner``: front left, front right, rear right, rear left)
        c0x = x + hl * c - hw * s
        c0y = y + hl * s + hw * c
        c1x = x + hl * c - (-hw) * s
        c1y = y + hl * s + (-hw) * c
        c2x = x + (-hl) * c - (-hw) * s
        c2y = y + (-hl) * s + (-hw) * c
        c3x = x + (-hl) * c - hw * s
        c3y = y + (-hl) * s + hw * c
        near = (abs(c0x - x0) <= reach or abs(c0x - x1) <= reach
                or abs(c1x - x0) <= reach or abs(c1x - x1) <= reach
                or abs(c2x - x0) <= reach or abs(c2x - x1) <= reach
                or abs(c3x - x0) <= reach or abs(c3x - x1) <= reach)
        in0 = maths.maximum(x0 - hi, lo - x0) <= rng  # the cones at x0 count
        in1 = maths.maximum(x1 - hi, lo - x1) <= rng
        one = (full == 1.0 and lo - X[X_PREV_X1, ln] > rng
               and X[X_NEXT_X0, ln] - hi > rng and not near and not (in0 and in1))
        used = maths.maximum(x0 - hi, lo - x1) <= rng  # the segment is within range
        # only the end within range can be crossed by a side (the other is beyond the body)
        xe = x0 if in0 else x1
        top = -np.inf
        bot = np.inf
        i0 = x0 <= c0x and c0x <= x1
        top = maths.maximum(top, c0y) if i0 else top
        bot = maths.minimum(bot, c0y) if i0 else bot
        top, bot = _side_crossing(xe, c0x, c0y, c1x, c1y, top, bot)
        i1 = x0 <= c1x and c1x <= x1
        top = maths.maximum(top, c1y) if i1 else top
        bot = maths.minimum(bot, c1y) if i1 else bot
        top, bot = _side_crossing(xe, c1x, c1y, c2x, c2y, top, bot)
        i2 = x0 <= c2x and c2x <= x1
        top = maths.maximum(top, c2y) if i2 else top
        bot = maths.minimum(bot, c2y) if i2 else bot
        top, bot = _side_crossing(xe, c2x, c2y, c3x, c3y, top, bot)
        i3 = x0 <= c3x and c3x <= x1
        top = maths.maximum(top, c3y) if i3 else top
        bot = maths.minimum(bot, c3y) if i3 else bot
        top, bot = _side_crossing(xe, c3x, c3y, c0x, c0y, top, bot)
        dd = np.inf
        dd_edge = maths.minimum(maths.minimum(dd, yl - top), bot - yr)
        dd = dd_edge if top > -np.inf else dd
        cones = in0 or in1
        ux = xe - x
        uy = yr - y
        d_r = contact.point_box_distance(ux * c + uy * s, -ux * s + uy * c, hl, hw)
        uy = yl - y
        d_l = contact.point_box_distance(ux * c + uy * s, -ux * s + uy * c, hl, hw)
        dd_cones = maths.minimum(maths.minimum(dd, d_r), d_l)
        dd = dd_cones if cones else dd
        d_all = dd if (used and dd < np.inf) else np.inf
        d_gate = d_all if gate else np.inf
        X[X_D_ALL, ln] = d_all if one else d_all_old
        X[X_D_GATE, ln] = d_gate if one else d_gate_old
        X[X_FULL, ln] = 0.0 if one else full


@njit(**_INLINE)
def boundary(L, Q, X, SEG, NSEG, rows, nl):
    """Phase 2c: the exact boundary distance of the lanes 2a and 2b left to it, and the segment
    cursor moved where it no longer points at the first segment ending beyond the body."""
    for ln in range(nl):
        full = X[X_FULL, ln]
        if full == 0.0:
            continue
        b = rows[ln]
        x = L[layout.S_X, ln]
        y = L[layout.S_Y, ln]
        c = L[layout.S_COS, ln]
        s = L[layout.S_SIN, ln]
        xp = X[X_XP, ln]
        yp = X[X_YP, ln]
        cp = X[X_CP, ln]
        sp = X[X_SP, ln]
        half_len = Q[layout.P_HALF_LEN, ln]
        half_w = Q[layout.P_HALF_W, ln]
        if full == 1.0:  # the cursor is right: phase 2a has found the fast path closed
            d_all, d_gate, _ = contact.boundary_distance_full(x, y, c, s, xp, yp, cp, sp, half_len,
                                                              half_w, SEG[b], NSEG[b])
        else:
            d_all, d_gate, _ = contact.boundary_distance(x, y, c, s, xp, yp, cp, sp, half_len,
                                                         half_w, SEG[b], NSEG[b])
            cursor(SEG[b], NSEG[b], X[X_LO, ln], X, ln)
        X[X_D_ALL, ln] = d_all
        X[X_D_GATE, ln] = d_gate
