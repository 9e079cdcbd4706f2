"""The vehicle models' forces at one state (``kernel.run_row`` calls them every substep): the
axle forces of the single-track model, and the wheel loads, Ackermann angles and tyre forces of
the twin-track model with roll; tyres linear or the simplified Magic Formula.
``lanes`` has the single-track arithmetic in select form for the SIMD lanes.
"""

from __future__ import annotations

import math

from numba import njit

from steer_env.physics import maths
from steer_env.physics.layout import (
    P_FZ_F,
    P_FZ_R,
    P_KY_A4,
    P_KY_A5,
    P_LT_F,
    P_LT_R,
    P_ROAD_MU,
    P_ROLL_CF,
    P_ROLL_CR,
    P_ROLL_I,
    P_ROLL_KF,
    P_ROLL_KR,
    P_ROLL_MH,
    P_TRACK_F,
    P_TRACK_R,
)

# a fingerprint of the sources compiled in here (``steer_env.physics.jit_sources``; a test checks)
COMPILED_AGAINST = "4ef0ac1e0aee"

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}
# small functions of the hot loop are inlined into it at numba's IR level (see ``kernel``)
_INLINE = {**_JIT, "inline": "always"}


@njit(**_INLINE)
def tyre_force(alpha, c_alpha, b, c, d, e, linear):
    """Axle lateral force [N] at slip angle alpha [rad]: linear or simplified Magic Formula."""
    if linear:
        return c_alpha * alpha
    ba = b * alpha
    at = maths.atan(ba)
    if e != 0.0:
        at = maths.atan(ba - e * (ba - at))
    return d * maths.sin(c * at)


@njit(**_INLINE)
def vehicle_forces(phi, vy, r, v, inv_v, lf, lr, cf, cr, bf, br, csh, ee, df, dr, linear,
                   inv_mass, inv_iz, trail):
    """Axle forces of the single-track model at one state, as (a_y, v_y', r', M_phi)."""
    af = phi - maths.atan((vy + lf * r) * inv_v)
    ar = -maths.atan((vy - lr * r) * inv_v)
    ff = tyre_force(af, cf, bf, csh, df, ee, linear)
    fr = tyre_force(ar, cr, br, csh, dr, ee, linear)
    cphi = maths.cos(phi)
    ay = (ff * cphi + fr) * inv_mass
    return ay, ay - v * r, (lf * ff * cphi - lr * fr) * inv_iz, -trail * ff


@njit(**_INLINE)
def wheel_force(alpha, fz, c_norm, a4, a5, csh, ee, road_mu, linear):
    """Lateral force [N] of one tyre at slip alpha [rad] under load fz [N] (twin-track).

    Cornering stiffness ``c_norm * sin(a4 * atan(a5 * fz))`` (degressive in the load), Magic
    Formula peak ``D = road_mu * fz``; a lifted wheel (fz == 0) carries nothing.
    """
    if fz <= 0.0:
        return 0.0
    c_alpha = c_norm * maths.sin(a4 * maths.atan(a5 * fz))
    if linear:
        return c_alpha * alpha
    d = road_mu * fz
    return tyre_force(alpha, c_alpha, c_alpha / (csh * d), csh, d, ee, False)


@njit(**_INLINE)
def axle_loads(fz_axle, transfer):
    """(left, right) wheel loads [N] of an axle under a load transfer to the right [N],
    clamped at wheel lift so that the two always sum to the axle load."""
    half = 0.5 * fz_axle
    transfer = min(max(transfer, -half), half)
    return half - transfer, half + transfer


@njit(**_INLINE)
def ackermann(phi, k):
    """The front wheels' angles under Ackermann steering from the virtual centre wheel's phi
    [rad], with k = t_f / (2 L): ``tan(delta) = tan(phi) / (1 -+ k tan(phi))``, the left wheel
    steering more when phi > 0 (the inner wheel of a left turn); in atan2 form, finite at any
    phi. Returns (delta, cos, sin) of the left wheel, then of the right one."""
    sp = maths.sin(phi)
    cp = maths.cos(phi)
    nl = cp - k * sp
    nr = cp + k * sp
    hl = math.sqrt(sp * sp + nl * nl)
    hr = math.sqrt(sp * sp + nr * nr)
    return math.atan2(sp, nl), nl / hl, sp / hl, math.atan2(sp, nr), nr / hr, sp / hr


@njit(**_INLINE)
def twin_track_forces(phi, vy, r, roll, roll_rate, ay_est, v, lf, lr, inv_mass, inv_iz, trail,
                      csh, ee, linear, cw_f, cw_r, k_roll_eff, pr):
    """Forces of the twin-track model with roll at one state.

    ``vy`` is the CG's lateral velocity; the roll axis (where the tyres are) moves at
    ``vy + (m_s h'/m) roll_rate``. Wheel loads: static halves plus, per axle, the direct
    transfer ``P_LT_* * ay_est`` and the elastic ``(K_phi roll + C_phi roll_rate) / t``;
    ``ay_est`` stands in for this state's a_y, which depends on the loads (an algebraic loop).
    ``cw_f`` / ``cw_r``: each axle's wheel stiffness scale (``c_norm`` of ``wheel_force``);
    ``k_roll_eff``: K_phi_f + K_phi_r - m_s g h'.
    Returns (a_y, v_y', r', M_phi, roll'', fz_fl, fz_fr, fz_rl, fz_rr).
    """
    tf = pr[P_TRACK_F]
    tr = pr[P_TRACK_R]
    kf = pr[P_ROLL_KF]
    kr = pr[P_ROLL_KR]
    cf = pr[P_ROLL_CF]
    cr = pr[P_ROLL_CR]
    mh = pr[P_ROLL_MH]
    a4 = pr[P_KY_A4]
    a5 = pr[P_KY_A5]
    road_mu = pr[P_ROAD_MU]
    fz_fl, fz_fr = axle_loads(pr[P_FZ_F], pr[P_LT_F] * ay_est + (kf * roll + cf * roll_rate) / tf)
    fz_rl, fz_rr = axle_loads(pr[P_FZ_R], pr[P_LT_R] * ay_est + (kr * roll + cr * roll_rate) / tr)
    dl, cl, sl, dr, cr_, sr = ackermann(phi, 0.5 * tf / (lf + lr))
    # wheel velocities (V - r y, v_axis + r x), y to the left
    va = vy + mh * inv_mass * roll_rate
    vf = va + lf * r
    vr = va - lr * r
    f_fl = wheel_force(dl - maths.atan(vf / (v - 0.5 * tf * r)), fz_fl, cw_f, a4, a5, csh, ee,
                       road_mu, linear)
    f_fr = wheel_force(dr - maths.atan(vf / (v + 0.5 * tf * r)), fz_fr, cw_f, a4, a5, csh, ee,
                       road_mu, linear)
    f_rl = wheel_force(-maths.atan(vr / (v - 0.5 * tr * r)), fz_rl, cw_r, a4, a5, csh, ee,
                       road_mu, linear)
    f_rr = wheel_force(-maths.atan(vr / (v + 0.5 * tr * r)), fz_rr, cw_r, a4, a5, csh, ee,
                       road_mu, linear)
    # body-frame lateral forces; the front wheels' longitudinal parts -F sin(delta) at y = +-t/2
    # also yaw the car (the drive that holds the speed is taken to act along the body)
    fyf = f_fl * cl + f_fr * cr_
    fyr = f_rl + f_rr
    ay = (fyf + fyr) * inv_mass
    mz = lf * fyf - lr * fyr + 0.5 * tf * (f_fl * sl - f_fr * sr)
    roll_acc = (mh * ay - k_roll_eff * roll - (cf + cr) * roll_rate) / pr[P_ROLL_I]
    return (ay, ay - v * r, mz * inv_iz, -trail * (f_fl + f_fr), roll_acc, fz_fl, fz_fr, fz_rl,
            fz_rr)


@njit(**_INLINE)
def wheel_stiffness_scale(c_axle, fz_axle, a4, a5):
    """``c_norm`` of ``wheel_force`` for an axle: each wheel gives half the axle's cornering
    stiffness at its static load (half the axle load)."""
    return 0.5 * c_axle / maths.sin(a4 * maths.atan(a5 * 0.5 * fz_axle))
