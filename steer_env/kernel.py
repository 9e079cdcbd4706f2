"""The batched physics kernel: steering (eq. 13-15), single-track vehicle, boundary distance and
the Jw accumulators, in one numba function per row. This is the only implementation of the
dynamics; the envs, ``simulate`` and the optimiser all call it.

Arrays (leading batch axis ``B``):

- state ``S`` (B, NS) float64, columns ``S_*`` below; advanced in place.
- params ``P`` (B, NP) float64, columns ``P_*`` below (``steer_env.simulate.pack_params``).
- segments ``SEG`` (B, MAXSEG, 5): x_start, x_end, y_right, y_left, is_gate; ``NSEG`` (B,) int64.
- input ``U`` (B, K): per control segment of ``n_sub`` substeps, either the steering-wheel angle
  [rad] at the segment's end (kinematic excitation: a linear ramp from the current psi), or the
  driver torque [Nm] held over the segment (torque excitation).
- record ``REC`` (B, K+1, NREC) float64, optional: the state at t0 and after every segment.

Integration per substep ``dt``:

- steering wheel (torque mode): symplectic Euler with implicit damping.
- steered wheels: symplectic Euler, viscous term implicit, dry friction as a set-valued force
  solved exactly in the step (a stick branch with w == 0.0 exactly; breakaway only when
  |M| > M_T0S; a velocity zero crossing ends in stick unless |M| > M_T0S).
- vehicle: Adams-Bashforth 2 for v_y and r, trapezoid for yaw, X, Y (second order, one tyre
  evaluation per substep).
- criterion: sampled on the state after every substep (and at t0 by ``init_rows``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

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
S_FVY_PREV = 14
S_FR_PREV = 15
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
NS = 33

# --- parameter columns ---------------------------------------------------------------------------
P_GEAR = 0
P_K = 1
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
P_E = 24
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
NP = 35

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
NREC = 14

# --- failure codes -------------------------------------------------------------------------------
FAIL_NONE = 0
FAIL_BOUNDARY = 1
FAIL_LATERAL_ACCELERATION = 2
FAIL_HEADING = 3
FAIL_TIME_LIMIT = 4
FAILURE_NAMES = {
    FAIL_NONE: None,
    FAIL_BOUNDARY: "boundary",
    FAIL_LATERAL_ACCELERATION: "lateral_acceleration",
    FAIL_HEADING: "heading",
    FAIL_TIME_LIMIT: "time_limit",
}

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}


@njit(**_JIT)
def luz_scalar(x: float, a: float) -> float:
    """Dead zone of half-width a (eq. 1)."""
    return x + 0.5 * (abs(x - a) - abs(x + a))


@njit(**_JIT)
def tyre_force(alpha, c_alpha, b, c, d, e, linear):
    """Axle lateral force [N] at slip angle alpha [rad]: linear or simplified Magic Formula."""
    if linear:
        return c_alpha * alpha
    ba = b * alpha
    at = math.atan(ba)
    if e != 0.0:
        at = math.atan(ba - e * (ba - at))
    return d * math.sin(c * at)


@njit(**_JIT)
def wheel_step(phi, w, m, mk, ms, inertia, mu, w_stribeck, dt):
    """One substep of the steered wheels (eq. 13) under total torque m [Nm].

    Symplectic Euler with the viscous term implicit and dry friction solved as a set-valued
    force: a stuck wheel (w == 0.0) stays exactly stuck while |m| <= ms; a slipping wheel whose
    velocity would reach zero within the step sticks unless |m| > ms. Returns (phi, w).
    """
    denom = inertia + dt * mu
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
    z = inertia * w + dt * m
    if z * sgn > dt * mkw:
        wn = (z - dt * mkw * sgn) / denom
        return phi + dt * wn, wn
    # the velocity reaches zero inside this step: stick, or reverse if |m| beats static friction
    if abs(m) > ms and z * m > 0.0 and abs(z) > dt * mkw:
        s2 = 1.0 if z > 0.0 else -1.0
        wn = (z - dt * mkw * s2) / denom
        return phi + dt * wn, wn
    return phi, 0.0


@njit(**_JIT)
def boundary_distance(x, y, c, s, half_len, half_w, seg, nseg):
    """Signed distance of the body corners to the bounds in force (> 0 inside) [m].

    Returns (d_all, d_gate, min_corner_x): d_all over corners in any bounded segment, d_gate over
    corners in gates only (inf when no corner is in one).
    """
    ax = half_len * c
    ay = half_len * s
    bx = -half_w * s
    by = half_w * c
    d_all = np.inf
    d_gate = np.inf
    min_cx = np.inf
    for k in range(4):
        fl = 1.0 if k < 2 else -1.0
        sl = 1.0 if (k % 2) == 0 else -1.0
        cx = x + fl * ax + sl * bx
        cy = y + fl * ay + sl * by
        if cx < min_cx:
            min_cx = cx
        for j in range(nseg):
            if cx < seg[j, 0]:
                break
            if cx <= seg[j, 1]:
                dd = min(cy - seg[j, 2], seg[j, 3] - cy)
                if dd < d_all:
                    d_all = dd
                if seg[j, 4] > 0.5 and dd < d_gate:
                    d_gate = dd
                break
    return d_all, d_gate, min_cx


@njit(**_JIT)
def _sample(st, pr, seg, nseg, dt_weight):
    """Criterion and constraint bookkeeping on the current state (in place)."""
    d_all, d_gate, min_cx = boundary_distance(
        st[S_X], st[S_Y], st[S_COS], st[S_SIN], pr[P_HALF_LEN], pr[P_HALF_W], seg, nseg
    )
    st[S_D] = d_all
    st[S_DGATE] = d_gate
    if d_gate > 0.0 and d_gate < np.inf:
        k2 = 1.0 / (d_gate * d_gate)
        if k2 > st[S_KMAX2]:
            st[S_KMAX2] = k2
    ay = abs(st[S_AY])
    if ay > st[S_AYMAX]:
        st[S_AYMAX] = ay
    span = pr[P_X_FINISH] + pr[P_HALF_LEN] - pr[P_X0]
    prog = (st[S_X] - pr[P_X0]) / span
    prog = min(max(prog, 0.0), 1.0)
    if prog > st[S_PROGRESS]:
        st[S_PROGRESS] = prog
    code = FAIL_NONE
    if d_all <= 0.0:
        st[S_PEN_D] += -d_all * dt_weight
        code = FAIL_BOUNDARY
    if ay > pr[P_AYLIM]:
        st[S_PEN_AY] += (ay - pr[P_AYLIM]) * dt_weight
        if code == FAIL_NONE:
            code = FAIL_LATERAL_ACCELERATION
    if abs(st[S_YAW]) > 0.5 * math.pi:
        code = FAIL_HEADING
    if code != FAIL_NONE and st[S_FAIL] == FAIL_NONE:
        st[S_FAIL] = code
        st[S_FAIL_T] = st[S_T]
        st[S_FAIL_PROGRESS] = st[S_PROGRESS]
    if code == FAIL_HEADING or (code != FAIL_NONE and pr[P_STOP_ON_VIOLATION] > 0.5):
        st[S_DONE] = 1.0
    elif min_cx > pr[P_X_FINISH]:
        st[S_DONE] = 1.0
    elif st[S_T] >= pr[P_TMAX] - 1e-9:
        if st[S_FAIL] == FAIL_NONE:
            st[S_FAIL] = FAIL_TIME_LIMIT
            st[S_FAIL_T] = st[S_T]
            st[S_FAIL_PROGRESS] = st[S_PROGRESS]
        st[S_DONE] = 1.0


@njit(**_JIT)
def init_row(st, pr, seg, nseg):
    """Reset one row: the car centred in the first gate, rear at its start, all at rest."""
    st[:] = 0.0
    st[S_X] = pr[P_X0]
    st[S_Y] = pr[P_Y0]
    st[S_COS] = 1.0
    st[S_XDOT] = pr[P_V]
    st[S_D] = np.inf
    st[S_DGATE] = np.inf
    _sample(st, pr, seg, nseg, 0.0)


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


@njit(**_JIT)
def run_row(st, pr, seg, nseg, u, n_sub, dt, rec, record):
    """Advance one row through len(u) control segments of n_sub substeps (in place)."""
    p = pr[P_GEAR]
    kg = pr[P_K]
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
    ee = pr[P_E]
    df = pr[P_DF]
    dr = pr[P_DR]
    v = pr[P_V]
    torque_mode = pr[P_TORQUE_MODE] > 0.5
    if record:
        _record(st, rec[0])
    seg_time = n_sub * dt
    for k in range(u.shape[0]):
        if st[S_DONE] == 0.0:
            psi0 = st[S_PSI]
            if torque_mode:
                md = u[k]
                st[S_MD] = md
            else:
                md = 0.0
                st[S_PSI_DOT] = (u[k] - psi0) / seg_time
            psi = psi0
            psid = st[S_PSI_DOT]
            phi = st[S_PHI]
            w = st[S_PHI_DOT]
            vy = st[S_VY]
            r = st[S_R]
            for i in range(n_sub):
                # tyre forces and vehicle derivatives at the current state
                af = phi - math.atan((vy + lf * r) / v)
                ar = -math.atan((vy - lr * r) / v)
                ff = tyre_force(af, cf, bf, csh, df, ee, linear)
                fr = tyre_force(ar, cr, br, csh, dr, ee, linear)
                cphi = math.cos(phi)
                ay = (ff * cphi + fr) / mass
                fvy = ay - v * r
                fyaw = (lf * ff * cphi - lr * fr) / iz
                m_phi = -trail * ff
                # steering wheel
                if torque_mode:
                    m_psi = kg * luz_scalar(psi - p * phi, e0)
                    psid = (psid + dt * (md - m_psi) / ipsi) / (1.0 + dt * cpsi / ipsi)
                    psi = psi + dt * psid
                else:
                    m_psi = kg * luz_scalar(psi + 0.5 * dt * psid - p * phi, e0)
                    psi = psi0 + (i + 1) * dt * psid
                # steered wheels
                m_tot = p * m_psi + m_phi - ksc * phi
                phi, w = wheel_step(phi, w, m_tot, mk, ms, iphi, mu, wst, dt)
                # vehicle: AB2 on (v_y, r), trapezoid on (yaw, X, Y)
                if st[S_STARTED] == 0.0:
                    st[S_FVY_PREV] = fvy
                    st[S_FR_PREV] = fyaw
                    st[S_STARTED] = 1.0
                vy_n = vy + dt * (1.5 * fvy - 0.5 * st[S_FVY_PREV])
                r_n = r + dt * (1.5 * fyaw - 0.5 * st[S_FR_PREV])
                st[S_FVY_PREV] = fvy
                st[S_FR_PREV] = fyaw
                yaw = st[S_YAW] + 0.5 * dt * (r + r_n)
                c = math.cos(yaw)
                s = math.sin(yaw)
                xd = v * c - vy_n * s
                yd = v * s + vy_n * c
                st[S_X] += 0.5 * dt * (st[S_XDOT] + xd)
                st[S_Y] += 0.5 * dt * (st[S_YDOT] + yd)
                st[S_XDOT] = xd
                st[S_YDOT] = yd
                st[S_YAW] = yaw
                st[S_COS] = c
                st[S_SIN] = s
                vy = vy_n
                r = r_n
                st[S_T] += dt
                st[S_NSUB] += 1.0
                st[S_INT_PSIDOT2] += psid * psid * dt
                st[S_PSI] = psi
                st[S_PSI_DOT] = psid
                st[S_PHI] = phi
                st[S_PHI_DOT] = w
                st[S_VY] = vy
                st[S_R] = r
                st[S_AY] = ay
                st[S_MPHI] = m_phi
                _sample(st, pr, seg, nseg, dt)
                if st[S_DONE] != 0.0:
                    break
            if not torque_mode and st[S_DONE] == 0.0:
                st[S_PSI] = u[k]
        if record:
            _record(st, rec[k + 1])


@njit(**_JIT)
def run_serial(S, P, SEG, NSEG, U, n_sub, dt, REC, record):
    """All rows, one after another (best for small batches)."""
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

    Uses the same ``wheel_step`` as the full kernel; psi is linear between samples.
    Returns (phi, phi_dot) sampled at the same instants.
    """
    n = psi.shape[0]
    phi_out = np.zeros(n)
    w_out = np.zeros(n)
    p = pr[P_GEAR]
    phi = 0.0
    w = 0.0
    for i in range(n - 1):
        psi_mid = 0.5 * (psi[i] + psi[i + 1])
        m_tot = p * pr[P_K] * luz_scalar(psi_mid - p * phi, pr[P_FREEPLAY]) + m_phi[i]
        m_tot -= pr[P_KSC] * phi
        phi, w = wheel_step(phi, w, m_tot, pr[P_MK], pr[P_MS], pr[P_IPHI], pr[P_MU],
                            pr[P_WSTRIBECK], dt)
        phi_out[i + 1] = phi
        w_out[i + 1] = w
    return phi_out, w_out
