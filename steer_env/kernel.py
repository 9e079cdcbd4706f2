"""The batched physics kernel: steering (eq. 13-15), single- or twin-track vehicle, boundary
distance and the Jw accumulators, in one numba function per row (``run_row``). This is the
implementation of the dynamics; ``kernel_lanes`` runs the same arithmetic across the rows of a
batch in SIMD lanes (bitwise the same results), and the envs, ``simulate`` and the optimiser
call that.

Arrays (leading batch axis ``B``):

- state ``S`` (B, NS) float64, columns ``S_*`` below; advanced in place.
- params ``P`` (B, NP) float64, columns ``P_*`` below (``steer_env.simulate.pack_params``).
- segments ``SEG`` (B, MAXSEG, 5): x_start, x_end, y_right, y_left, is_gate; ``NSEG`` (B,) int64.
- input ``U`` (B, K): per control segment of ``n_sub`` substeps, either the steering-wheel angle
  [rad] at the segment's end (kinematic excitation: a linear ramp from the current psi), or the
  driver torque [Nm] held over the segment (torque excitation).
- record ``REC`` (B, K+1, NREC) float64, optional: the state at t0 and after every segment.

Integration per substep ``dt``:

- steering wheel (torque mode) and steered wheels: leapfrog (rates over the substep, angles at
  its ends), viscous terms trapezoidal; for the wheels dry friction is a set-valued force
  solved exactly in the step (a stick branch with w == 0.0 exactly; breakaway only when
  |M| > M_T0S; a rate zero crossing ends in stick unless |M| > M_T0S).
- vehicle: Adams-Bashforth 2 for v_y and r, trapezoid for yaw, X, Y (second order). The tyre
  forces, a_y and M_phi are evaluated once per substep, on the state after it; the next
  substep integrates with them. The twin-track model (``P_MODEL``, ``twin_track_forces``)
  integrates its roll the same way (AB2 on the rate, trapezoid on the angle); its wheel loads
  take a_y extrapolated linearly from the last two evaluations (second order). A single-track
  row runs the single-track arithmetic alone, bit for bit as before the twin-track existed.
- criterion: sampled on the state after every substep (and at t0 by ``init_row``). The
  boundary distance is the body rectangle's against each segment's edges and end points (the
  cones), and continuous in time: a corner that crosses a segment's end within a substep is
  also checked at the crossing point (``kernel_contact.boundary_distance_full``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from steer_env import kernel_contact as KC
from steer_env import kernel_math as KM

# the kernel_contact and kernel_math sources compiled in here (``steer_env.jit_sources``; a
# test checks)
COMPILED_AGAINST = "ac181b8a77dd"

# --- state columns -------------------------------------------------------------------------------
S_T = 0
S_PSI = 1
S_PSI_DOT = 2
S_PHI = 3
S_PHI_DOT = 4
S_VY = 5
S_R = 6
S_X = 7
S_Y = 8
S_YAW = 9
S_COS = 10
S_SIN = 11
S_XDOT = 12
S_YDOT = 13
S_FVY_PREV = 14  # v_y' of the previous substep (AB2)
S_FYAW_PREV = 15  # yaw acceleration r' of the previous substep (AB2)
S_AY = 16
S_D = 17
S_MPHI = 18
S_INT_PSIDOT2 = 19
S_KMAX2 = 20
S_AYMAX = 21
S_PEN_D = 22
S_PEN_AY = 23
S_FAIL = 24
S_FAIL_T = 25
S_FAIL_PROGRESS = 26
S_DONE = 27
S_NSUB = 28
S_STARTED = 29
S_DGATE = 30
S_MD = 31
S_PROGRESS = 32
S_DGATE_MIN = 33
S_FVY = 34
S_FYAW = 35
# twin-track only (0 in single-track rows)
S_ROLL = 36  # roll angle of the sprung mass [rad], > 0 leaning right (outward when a_y > 0)
S_ROLL_RATE = 37
S_FROLL = 38  # roll acceleration on the current state
S_FROLL_PREV = 39  # ... of the previous substep (AB2)
S_AY_PREV = 40  # a_y of the force evaluation before S_AY's (extrapolates the load transfer)
S_FZ_FL = 41  # wheel loads [N]: front left, front right, rear left, rear right
S_FZ_FR = 42
S_FZ_RL = 43
S_FZ_RR = 44
NS = 45

# --- parameter columns ---------------------------------------------------------------------------
P_GEAR = 0
P_STIFFNESS = 1
P_FREEPLAY = 2
P_MK = 3
P_MS = 4
P_IPHI = 5
P_MU = 6
P_KSC = 7
P_WSTRIBECK = 8
P_IPSI = 9
P_CPSI = 10
P_MASS = 11
P_IZ = 12
P_LF = 13
P_LR = 14
P_HALF_LEN = 15
P_HALF_W = 16
P_TRAIL = 17
P_LINEAR = 18
P_CF = 19
P_CR = 20
P_BF = 21
P_BR = 22
P_CSHAPE = 23
P_CURVATURE = 24
P_DF = 25
P_DR = 26
P_V = 27
P_AYLIM = 28
P_TMAX = 29
P_TORQUE_MODE = 30
P_STOP_ON_VIOLATION = 31
P_X_FINISH = 32
P_X0 = 33
P_Y0 = 34
P_PSI_MAX = 35
# twin-track (``twin_track_forces``); single-track rows carry them unused
P_MODEL = 36  # 0 single-track, 1 twin-track
P_TRACK_F = 37
P_TRACK_R = 38
P_FZ_F = 39  # static axle loads [N]
P_FZ_R = 40
P_ROAD_MU = 41
P_KY_A4 = 42  # C_alpha(F_z) ~ sin(a4 * atan(a5 * F_z))
P_KY_A5 = 43
P_LT_F = 44  # direct (geometric + unsprung) load transfer per a_y [kg], front and rear
P_LT_R = 45
P_ROLL_KF = 46
P_ROLL_KR = 47
P_ROLL_CF = 48
P_ROLL_CR = 49
P_ROLL_MH = 50  # m_s h' [kg m]
P_ROLL_I = 51  # effective roll inertia [kg m^2]
NP = 52

# --- record columns ------------------------------------------------------------------------------
R_T = 0
R_PSI = 1
R_PSI_DOT = 2
R_PHI = 3
R_PHI_DOT = 4
R_X = 5
R_Y = 6
R_YAW = 7
R_VY = 8
R_R = 9
R_AY = 10
R_D = 11
R_MPHI = 12
R_MD = 13
R_ROLL = 14  # twin-track: roll angle [rad] and wheel loads [N] (0 for single-track)
R_FZ_FL = 15
R_FZ_FR = 16
R_FZ_RL = 17
R_FZ_RR = 18
NREC = 19

# --- failure codes -------------------------------------------------------------------------------
FAIL_NONE = 0
FAIL_BOUNDARY = 1
FAIL_LATERAL_ACCELERATION = 2
FAIL_HEADING = 3
FAIL_TIME_LIMIT = 4
FAIL_DIVERGED = 5
MAX_PHI_RAD = 10.0  # a steered-wheel angle beyond this means the integration diverged
GRAVITY_MPS2 = 9.81  # = steer_env.params.GRAVITY_MPS2 (a test checks)
FAILURE_NAMES = {
    FAIL_NONE: None,
    FAIL_BOUNDARY: "boundary",
    FAIL_LATERAL_ACCELERATION: "lateral_acceleration",
    FAIL_HEADING: "heading",
    FAIL_TIME_LIMIT: "time_limit",
    FAIL_DIVERGED: "diverged",
}



def layout() -> dict[str, int]:
    """Every column constant of the state (``S_*``, ``NS``), parameter (``P_*``, ``NP``) and
    record (``R_*``, ``NREC``) layouts, by name."""
    return {k: v for k, v in globals().items()
            if (k.split("_")[0] in ("S", "P", "R") and k[1] == "_" and isinstance(v, int))
            or k in ("NS", "NP", "NREC")}


_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}
# small functions of the hot loop are inlined into it at numba's IR level: measured 12 %
# faster than leaving the calls to LLVM
_INLINE = {**_JIT, "inline": "always"}


@njit(**_INLINE)
def luz_scalar(x: float, a: float) -> float:
    """Dead zone of half-width a (eq. 1), branch form: exactly 0.0 inside [-a, a]; NaN stays
    NaN (as in ``steer_env.luz``)."""
    if x != x:
        return x
    if x > a:
        return x - a
    if x < -a:
        return x + a
    return 0.0


@njit(**_INLINE)
def tyre_force(alpha, c_alpha, b, c, d, e, linear):
    """Axle lateral force [N] at slip angle alpha [rad]: linear or simplified Magic Formula."""
    if linear:
        return c_alpha * alpha
    ba = b * alpha
    at = KM.atan(ba)
    if e != 0.0:
        at = KM.atan(ba - e * (ba - at))
    return d * KM.sin(c * at)


@njit(**_INLINE)
def gear_torque(psi, phi, p, k, e0):
    """M_psi of eq. (15): the torque through the gear with freeplay, steering-wheel side [Nm]."""
    return k * luz_scalar(psi - p * phi, e0)


@njit(**_INLINE)
def wheel_torque(m_psi, m_phi, phi, p, ksc):
    """M of eq. (14) on the steered wheels [Nm]: the gear's torque times p, the aligning
    moment, and the optional self-centring torque."""
    return p * m_psi + m_phi - ksc * phi


@njit(**_INLINE)
def vehicle_forces(phi, vy, r, v, inv_v, lf, lr, cf, cr, bf, br, csh, ee, df, dr, linear,
                   inv_mass, inv_iz, trail):
    """Axle forces of the single-track model at one state, as (a_y, v_y', r', M_phi)."""
    af = phi - KM.atan((vy + lf * r) * inv_v)
    ar = -KM.atan((vy - lr * r) * inv_v)
    ff = tyre_force(af, cf, bf, csh, df, ee, linear)
    fr = tyre_force(ar, cr, br, csh, dr, ee, linear)
    cphi = KM.cos(phi)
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
    c_alpha = c_norm * KM.sin(a4 * KM.atan(a5 * fz))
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
    sp = KM.sin(phi)
    cp = KM.cos(phi)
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
    f_fl = wheel_force(dl - KM.atan(vf / (v - 0.5 * tf * r)), fz_fl, cw_f, a4, a5, csh, ee,
                       road_mu, linear)
    f_fr = wheel_force(dr - KM.atan(vf / (v + 0.5 * tf * r)), fz_fr, cw_f, a4, a5, csh, ee,
                       road_mu, linear)
    f_rl = wheel_force(-KM.atan(vr / (v - 0.5 * tr * r)), fz_rl, cw_r, a4, a5, csh, ee,
                       road_mu, linear)
    f_rr = wheel_force(-KM.atan(vr / (v + 0.5 * tr * r)), fz_rr, cw_r, a4, a5, csh, ee,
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
    return 0.5 * c_axle / KM.sin(a4 * KM.atan(a5 * 0.5 * fz_axle))


@njit(**_INLINE)
def rotate(c, s, da):
    """(cos, sin) of an angle advanced by a small da (|da| < 0.01 rad).

    Taylor series to da^5 (truncation below 1e-22 per step), renormalised so cos^2 + sin^2
    stays 1 to rounding: equal to (cos(a + da), sin(a + da)) within ~1e-14 over 1e6 steps,
    at a fraction of the cost of two libm calls per substep.
    """
    d2 = da * da
    cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0))
    sd = da * (1.0 - d2 * ((1.0 / 6.0) - d2 * (1.0 / 120.0)))
    cn = c * cd - s * sd
    sn = s * cd + c * sd
    # one Newton step of 1/sqrt(cn^2 + sn^2) around 1
    g = 1.5 - 0.5 * (cn * cn + sn * sn)
    return cn * g, sn * g


@njit(**_INLINE)
def wheel_step(phi, w, m, mk, ms, inertia, mu, w_stribeck, dt):
    """One substep of the steered wheels (eq. 13) under total torque m [Nm] at phi.

    Leapfrog: w is the rate over the substep (a half-step value), phi is advanced with the new
    rate; the viscous term is trapezoidal (second order, A-stable) and dry friction is solved
    as a set-valued force: a stuck wheel (w == 0.0) stays exactly stuck while |m| <= ms; a
    slipping wheel whose rate would reach zero within the step sticks unless |m| > ms.
    Returns (phi, w).
    """
    half = 0.5 * dt * mu
    denom = inertia + half
    if w == 0.0:
        if abs(m) <= ms:
            return phi, 0.0
        sgn = 1.0 if m > 0.0 else -1.0
        # the kinetic level at zero velocity (Stribeck: the static level)
        mk0 = ms if w_stribeck > 0.0 else mk
        wn = dt * (m - mk0 * sgn) / denom
        return phi + dt * wn, wn
    sgn = 1.0 if w > 0.0 else -1.0
    mkw = mk
    if w_stribeck > 0.0:
        q = w / w_stribeck
        mkw = mk + (ms - mk) * math.exp(-q * q)
    z = (inertia - half) * w + dt * m
    if z * sgn > dt * mkw:
        wn = (z - dt * mkw * sgn) / denom
        return phi + dt * wn, wn
    # the rate reaches zero inside this step: stick, or reverse if |m| beats static friction
    if abs(m) > ms and z * m > 0.0 and abs(z) > dt * mkw:
        s2 = 1.0 if z > 0.0 else -1.0
        wn = (z - dt * mkw * s2) / denom
        return phi + dt * wn, wn
    return phi, 0.0


@njit(**_INLINE)
def _failure(d_all, ay_abs, yaw, phi, ay_limit):
    """Failure code of one sampled state: boundary, then a_y, then heading (worst wins); a
    diverged state (non-finite, or steered wheels beyond 10 rad: parameters past the
    integrator's stability, which ``KernelBatch`` refuses) ends the run."""
    code = FAIL_NONE
    if d_all <= 0.0:
        code = FAIL_BOUNDARY
    elif ay_abs > ay_limit:
        code = FAIL_LATERAL_ACCELERATION
    if abs(yaw) > 0.5 * math.pi:
        code = FAIL_HEADING
    if not (ay_abs < np.inf and abs(yaw) < np.inf and abs(phi) < MAX_PHI_RAD):
        code = FAIL_DIVERGED
    return code


@njit(**_INLINE)
def _progress(x, x0, inv_span):
    """How far along the track the CG is, 0 at the start to 1 when the body has left it."""
    return KM.minimum(KM.maximum((x - x0) * inv_span, 0.0), 1.0)


@njit(**_INLINE)
def _ends(code, finished, t, t_max, stop_on_violation):
    """Whether a run ends at this sample, and the failure to record if it ends by time."""
    if code >= FAIL_HEADING or (code != FAIL_NONE and stop_on_violation):
        return True, FAIL_NONE
    if finished:
        return True, FAIL_NONE
    if t >= t_max - 1e-9:
        return True, FAIL_TIME_LIMIT
    return False, FAIL_NONE


@njit(**_JIT)
def init_row(st, pr, seg, nseg):
    """Reset one row: the car centred in the first gate, rear at its start, all at rest.

    The t0 sample of the criterion is taken here (kappa of the start position).
    """
    st[:] = 0.0
    st[S_X] = pr[P_X0]
    st[S_Y] = pr[P_Y0]
    st[S_COS] = 1.0
    st[S_XDOT] = pr[P_V]
    if pr[P_MODEL] > 0.5:
        st[S_FZ_FL] = st[S_FZ_FR] = 0.5 * pr[P_FZ_F]
        st[S_FZ_RL] = st[S_FZ_RR] = 0.5 * pr[P_FZ_R]
    d_all, d_gate, min_cx = KC.boundary_distance(st[S_X], st[S_Y], 1.0, 0.0, st[S_X], st[S_Y], 1.0,
                                                 0.0, pr[P_HALF_LEN], pr[P_HALF_W], seg, nseg)
    st[S_D] = d_all
    st[S_DGATE] = d_gate
    st[S_DGATE_MIN] = d_gate if d_gate > 0.0 else np.inf
    st[S_KMAX2] = 0.0 if st[S_DGATE_MIN] == np.inf else 1.0 / (d_gate * d_gate)
    code = _failure(d_all, 0.0, 0.0, 0.0, pr[P_AYLIM])
    if code != FAIL_NONE:
        st[S_FAIL] = code
    end, _ = _ends(code, min_cx > pr[P_X_FINISH], 0.0, pr[P_TMAX],
                   pr[P_STOP_ON_VIOLATION] > 0.5)
    st[S_DONE] = 1.0 if end else 0.0


@njit(**_JIT)
def _record(st, out):
    out[R_T] = st[S_T]
    out[R_PSI] = st[S_PSI]
    out[R_PSI_DOT] = st[S_PSI_DOT]
    out[R_PHI] = st[S_PHI]
    out[R_PHI_DOT] = st[S_PHI_DOT]
    out[R_X] = st[S_X]
    out[R_Y] = st[S_Y]
    out[R_YAW] = st[S_YAW]
    out[R_VY] = st[S_VY]
    out[R_R] = st[S_R]
    out[R_AY] = st[S_AY]
    out[R_D] = st[S_D]
    out[R_MPHI] = st[S_MPHI]
    out[R_MD] = st[S_MD]
    out[R_ROLL] = st[S_ROLL]
    out[R_FZ_FL] = st[S_FZ_FL]
    out[R_FZ_FR] = st[S_FZ_FR]
    out[R_FZ_RL] = st[S_FZ_RL]
    out[R_FZ_RR] = st[S_FZ_RR]


@njit(**_JIT)
def run_row(st, pr, seg, nseg, u, n_sub, dt, rec, record):
    """Advance one row through len(u) control segments of n_sub substeps (in place)."""
    p = pr[P_GEAR]
    kg = pr[P_STIFFNESS]
    e0 = pr[P_FREEPLAY]
    mk = pr[P_MK]
    ms = pr[P_MS]
    iphi = pr[P_IPHI]
    mu = pr[P_MU]
    ksc = pr[P_KSC]
    wst = pr[P_WSTRIBECK]
    ipsi = pr[P_IPSI]
    cpsi = pr[P_CPSI]
    mass = pr[P_MASS]
    iz = pr[P_IZ]
    lf = pr[P_LF]
    lr = pr[P_LR]
    trail = pr[P_TRAIL]
    linear = pr[P_LINEAR] > 0.5
    cf = pr[P_CF]
    cr = pr[P_CR]
    bf = pr[P_BF]
    br = pr[P_BR]
    csh = pr[P_CSHAPE]
    ee = pr[P_CURVATURE]
    df = pr[P_DF]
    dr = pr[P_DR]
    v = pr[P_V]
    inv_v = 1.0 / v
    inv_mass = 1.0 / mass
    inv_iz = 1.0 / iz
    torque_mode = pr[P_TORQUE_MODE] > 0.5
    psi_max = pr[P_PSI_MAX]
    twin = pr[P_MODEL] > 0.5
    cw_f = cw_r = k_roll_eff = 0.0
    if twin:
        cw_f = wheel_stiffness_scale(cf, pr[P_FZ_F], pr[P_KY_A4], pr[P_KY_A5])
        cw_r = wheel_stiffness_scale(cr, pr[P_FZ_R], pr[P_KY_A4], pr[P_KY_A5])
        k_roll_eff = pr[P_ROLL_KF] + pr[P_ROLL_KR] - pr[P_ROLL_MH] * GRAVITY_MPS2
    if record:
        _record(st, rec[0])
    seg_time = n_sub * dt
    # the state lives in locals inside the loop; st is written at segment ends
    t = st[S_T]
    psi = st[S_PSI]
    psid = st[S_PSI_DOT]
    phi = st[S_PHI]
    w = st[S_PHI_DOT]
    vy = st[S_VY]
    r = st[S_R]
    x = st[S_X]
    y = st[S_Y]
    yaw = st[S_YAW]
    c = st[S_COS]
    s = st[S_SIN]
    xd = st[S_XDOT]
    yd = st[S_YDOT]
    fvy_prev = st[S_FVY_PREV]
    fyaw_prev = st[S_FYAW_PREV]
    int_psid2 = st[S_INT_PSIDOT2]
    nsub_done = st[S_NSUB]
    ay = st[S_AY]
    m_phi = st[S_MPHI]
    fvy = st[S_FVY]
    fyaw = st[S_FYAW]
    roll = st[S_ROLL]
    roll_rate = st[S_ROLL_RATE]
    froll = st[S_FROLL]
    froll_prev = st[S_FROLL_PREV]
    ay_prev = st[S_AY_PREV]
    fz_fl = st[S_FZ_FL]
    fz_fr = st[S_FZ_FR]
    fz_rl = st[S_FZ_RL]
    fz_rr = st[S_FZ_RR]
    md = st[S_MD]
    d_all = st[S_D]
    d_gate = st[S_DGATE]
    dgate_min = st[S_DGATE_MIN]
    aymax = st[S_AYMAX]
    pen_d = st[S_PEN_D]
    pen_ay = st[S_PEN_AY]
    fail = st[S_FAIL]
    fail_t = st[S_FAIL_T]
    fail_prog = st[S_FAIL_PROGRESS]
    done = st[S_DONE] != 0.0
    half_len = pr[P_HALF_LEN]
    half_w = pr[P_HALF_W]
    ay_limit = pr[P_AYLIM]
    x_finish = pr[P_X_FINISH]
    x0 = pr[P_X0]
    inv_span = 1.0 / (x_finish + half_len - x0)
    t_max = pr[P_TMAX]
    stop_on_violation = pr[P_STOP_ON_VIOLATION] > 0.5
    for k in range(u.shape[0]):
        if not done:
            psi0 = psi
            if torque_mode:
                md = u[k]
            else:
                psid = (u[k] - psi0) / seg_time
            if st[S_STARTED] == 0.0:
                st[S_STARTED] = 1.0
                fvy_prev = fvy  # first substep: Euler start for AB2
                fyaw_prev = fyaw
                froll_prev = froll
                ay_prev = ay
            for i in range(n_sub):
                # fvy, fyaw, m_phi: the forces on the current state (from the last substep)
                m_psi = gear_torque(psi, phi, p, kg, e0)
                if torque_mode:
                    # leapfrog, trapezoidal damping, as for the wheels
                    psid = ((ipsi - 0.5 * dt * cpsi) * psid + dt * (md - m_psi)) / (
                        ipsi + 0.5 * dt * cpsi)
                    psi = psi + dt * psid
                    # steering lock: an inelastic end stop at +-psi_max
                    if psi > psi_max:
                        psi = psi_max
                        psid = 0.0
                    elif psi < -psi_max:
                        psi = -psi_max
                        psid = 0.0
                else:
                    psi = psi0 + (i + 1) * dt * psid
                # steered wheels
                m_tot = wheel_torque(m_psi, m_phi, phi, p, ksc)
                phi, w = wheel_step(phi, w, m_tot, mk, ms, iphi, mu, wst, dt)
                # vehicle: AB2 on (v_y, r), trapezoid on (yaw, X, Y)
                vy_n = vy + dt * (1.5 * fvy - 0.5 * fvy_prev)
                r_n = r + dt * (1.5 * fyaw - 0.5 * fyaw_prev)
                fvy_prev = fvy
                fyaw_prev = fyaw
                if twin:
                    # roll as (v_y, r): AB2 on its rate, trapezoid on the angle
                    rr_n = roll_rate + dt * (1.5 * froll - 0.5 * froll_prev)
                    froll_prev = froll
                    roll += 0.5 * dt * (roll_rate + rr_n)
                    roll_rate = rr_n
                dyaw = 0.5 * dt * (r + r_n)
                yaw = yaw + dyaw
                xp, yp, cp, sp = x, y, c, s
                c, s = rotate(c, s, dyaw)
                xd_n = v * c - vy_n * s
                yd_n = v * s + vy_n * c
                x += 0.5 * dt * (xd + xd_n)
                y += 0.5 * dt * (yd + yd_n)
                xd = xd_n
                yd = yd_n
                vy = vy_n
                r = r_n
                nsub_done += 1.0
                t = nsub_done * dt
                int_psid2 += psid * psid * dt
                # the forces on the new state: its a_y for the criterion, derivatives for the
                # next substep
                if twin:
                    # the loads need this state's a_y: extrapolated from the last two (second
                    # order; KernelBatch bounds the loop gain so that this converges)
                    ay_est = 2.0 * ay - ay_prev
                    ay_prev = ay
                    (ay, fvy, fyaw, m_phi, froll, fz_fl, fz_fr, fz_rl,
                     fz_rr) = twin_track_forces(phi, vy, r, roll, roll_rate, ay_est, v, lf, lr,
                                                inv_mass, inv_iz, trail, csh, ee, linear, cw_f,
                                                cw_r, k_roll_eff, pr)
                else:
                    ay, fvy, fyaw, m_phi = vehicle_forces(phi, vy, r, v, inv_v, lf, lr, cf, cr,
                                                          bf, br, csh, ee, df, dr, linear,
                                                          inv_mass, inv_iz, trail)
                # criterion and constraints on the new state
                ay_abs = abs(ay)
                d_all, d_gate, min_cx = KC.boundary_distance(x, y, c, s, xp, yp, cp, sp, half_len,
                                                             half_w, seg, nseg)
                if d_gate > 0.0 and d_gate < dgate_min:
                    dgate_min = d_gate
                if ay_abs > aymax:
                    aymax = ay_abs
                if d_all <= 0.0:
                    pen_d -= d_all * dt
                if ay_abs > ay_limit:
                    pen_ay += (ay_abs - ay_limit) * dt
                code = _failure(d_all, ay_abs, yaw, phi, ay_limit)
                end, late = _ends(code, min_cx > x_finish, t, t_max, stop_on_violation)
                if code == FAIL_NONE:
                    code = late  # the time limit, if the run ends by it
                # the first failure is kept, except that divergence overrides it (the numbers
                # after it mean nothing)
                if code != FAIL_NONE and (fail == FAIL_NONE or code == FAIL_DIVERGED):
                    fail = code
                    fail_t = t
                    fail_prog = _progress(x, x0, inv_span)
                if end:
                    done = True
                    break
            if not torque_mode and not done:
                psi = u[k]
            st[S_T] = t
            st[S_PSI] = psi
            st[S_PSI_DOT] = psid
            st[S_PHI] = phi
            st[S_PHI_DOT] = w
            st[S_VY] = vy
            st[S_R] = r
            st[S_X] = x
            st[S_Y] = y
            st[S_YAW] = yaw
            st[S_COS] = c
            st[S_SIN] = s
            st[S_XDOT] = xd
            st[S_YDOT] = yd
            st[S_FVY_PREV] = fvy_prev
            st[S_FYAW_PREV] = fyaw_prev
            st[S_INT_PSIDOT2] = int_psid2
            st[S_NSUB] = nsub_done
            st[S_AY] = ay
            st[S_MPHI] = m_phi
            st[S_FVY] = fvy
            st[S_FYAW] = fyaw
            st[S_ROLL] = roll
            st[S_ROLL_RATE] = roll_rate
            st[S_FROLL] = froll
            st[S_FROLL_PREV] = froll_prev
            st[S_AY_PREV] = ay_prev
            st[S_FZ_FL] = fz_fl
            st[S_FZ_FR] = fz_fr
            st[S_FZ_RL] = fz_rl
            st[S_FZ_RR] = fz_rr
            st[S_MD] = md
            st[S_D] = d_all
            st[S_DGATE] = d_gate
            st[S_DGATE_MIN] = dgate_min
            st[S_KMAX2] = 0.0 if dgate_min == np.inf else 1.0 / (dgate_min * dgate_min)
            st[S_AYMAX] = aymax
            st[S_PEN_D] = pen_d
            st[S_PEN_AY] = pen_ay
            st[S_FAIL] = fail
            st[S_FAIL_T] = fail_t
            st[S_FAIL_PROGRESS] = fail_prog
            st[S_PROGRESS] = _progress(x, x0, inv_span)
            st[S_DONE] = 1.0 if done else 0.0
        if record:
            _record(st, rec[k + 1])


@njit(**_JIT)
def run_serial(S, P, SEG, NSEG, U, n_sub, dt, REC, record):
    """All rows, one after another: the reference that ``kernel_lanes`` is checked against."""
    for b in range(S.shape[0]):
        run_row(S[b], P[b], SEG[b], NSEG[b], U[b], n_sub, dt, REC[b], record)


@njit(parallel=True, **_JIT)
def run_parallel(S, P, SEG, NSEG, U, n_sub, dt, REC, record):
    """All rows, spread over the cores with prange."""
    for b in prange(S.shape[0]):
        run_row(S[b], P[b], SEG[b], NSEG[b], U[b], n_sub, dt, REC[b], record)


@njit(**_JIT)
def init_serial(S, P, SEG, NSEG, mask):
    """Reset the rows where mask is True."""
    for b in range(S.shape[0]):
        if mask[b]:
            init_row(S[b], P[b], SEG[b], NSEG[b])


@njit(**_JIT)
def steering_only(psi, m_phi, dt, pr):
    """The steering system alone: prescribed psi(t) [rad] and M_phi(t) [Nm] sampled every dt.

    The same ``gear_torque``, ``wheel_torque`` and ``wheel_step`` as the full kernel, with the
    aligning moment prescribed instead of computed from the tyres. Returns (phi, phi_dot)
    sampled at the same instants.
    """
    n = psi.shape[0]
    phi_out = np.zeros(n)
    w_out = np.zeros(n)
    p = pr[P_GEAR]
    phi = 0.0
    w = 0.0
    for i in range(n - 1):
        m_psi = gear_torque(psi[i], phi, p, pr[P_STIFFNESS], pr[P_FREEPLAY])
        m_tot = wheel_torque(m_psi, m_phi[i], phi, p, pr[P_KSC])
        phi, w = wheel_step(phi, w, m_tot, pr[P_MK], pr[P_MS], pr[P_IPHI], pr[P_MU],
                            pr[P_WSTRIBECK], dt)
        phi_out[i + 1] = phi
        w_out[i + 1] = w
    return phi_out, w_out
