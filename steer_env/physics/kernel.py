"""The batched physics kernel: steering (eq. 13-15), single- or twin-track vehicle, boundary
distance and the Jw accumulators, in one numba function per row (``run_row``; the vehicle
models' forces are in ``vehicle``, the boundary distance in ``contact``). This is
the implementation of the dynamics; ``lanes`` runs the same arithmetic across the rows of a
batch in SIMD lanes (bitwise the same results), and the envs, ``simulate`` and the optimiser
call that.

Arrays (leading batch axis ``B``):

- state ``S`` (B, NS) float64, columns ``S_*`` (``steer_env.physics.layout``, as all the
  layouts below); advanced in place.
- params ``P`` (B, NP) float64, columns ``P_*`` (``steer_env.batch.pack_params``).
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
  substep integrates with them. The twin-track model (``P_MODEL``,
  ``vehicle.twin_track_forces``) integrates its roll the same way (AB2 on the rate,
  trapezoid on the angle); its wheel loads take a_y extrapolated linearly from the last two
  evaluations (second order). A single-track row runs the single-track arithmetic alone, bit
  for bit as before the twin-track existed.
- criterion: sampled on the state after every substep (and at t0 by ``init_row``). The
  boundary distance is the body rectangle's against each segment's edges and end points (the
  cones), and continuous in time: a corner that crosses a segment's end within a substep is
  also checked at the crossing point (``contact.boundary_distance_full``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from steer_env.physics import contact, layout, maths, vehicle

# a fingerprint of the sources compiled in here (``steer_env.physics.jit_sources``; a test checks)
COMPILED_AGAINST = "5ad790f5745d"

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
def gear_torque(psi, phi, p, k, e0):
    """M_psi of eq. (15): the torque through the gear with freeplay, steering-wheel side [Nm]."""
    return k * luz_scalar(psi - p * phi, e0)


@njit(**_INLINE)
def wheel_torque(m_psi, m_phi, phi, p, ksc):
    """M of eq. (14) on the steered wheels [Nm]: the gear's torque times p, the aligning
    moment, and the optional self-centring torque."""
    return p * m_psi + m_phi - ksc * phi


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
    code = layout.FAIL_NONE
    if d_all <= 0.0:
        code = layout.FAIL_BOUNDARY
    elif ay_abs > ay_limit:
        code = layout.FAIL_LATERAL_ACCELERATION
    if abs(yaw) > 0.5 * math.pi:
        code = layout.FAIL_HEADING
    if not (ay_abs < np.inf and abs(yaw) < np.inf and abs(phi) < layout.MAX_PHI_RAD):
        code = layout.FAIL_DIVERGED
    return code


@njit(**_INLINE)
def _progress(x, x0, inv_span):
    """How far along the track the CG is, 0 at the start to 1 when the body has left it."""
    return maths.minimum(maths.maximum((x - x0) * inv_span, 0.0), 1.0)


@njit(**_INLINE)
def _ends(code, finished, t, t_max, stop_on_violation):
    """Whether a run ends at this sample, and the failure to record if it ends by time."""
    if code >= layout.FAIL_HEADING or (code != layout.FAIL_NONE and stop_on_violation):
        return True, layout.FAIL_NONE
    if finished:
        return True, layout.FAIL_NONE
    if t >= t_max - 1e-9:
        return True, layout.FAIL_TIME_LIMIT
    return False, layout.FAIL_NONE


@njit(**_JIT)
def init_row(st, pr, seg, nseg):
    """Reset one row: the car centred in the first gate, rear at its start, all at rest.

    The t0 sample of the criterion is taken here (kappa of the start position).
    """
    st[:] = 0.0
    st[layout.S_X] = pr[layout.P_X0]
    st[layout.S_Y] = pr[layout.P_Y0]
    st[layout.S_COS] = 1.0
    st[layout.S_XDOT] = pr[layout.P_V]
    if pr[layout.P_MODEL] > 0.5:
        st[layout.S_FZ_FL] = st[layout.S_FZ_FR] = 0.5 * pr[layout.P_FZ_F]
        st[layout.S_FZ_RL] = st[layout.S_FZ_RR] = 0.5 * pr[layout.P_FZ_R]
    x0 = st[layout.S_X]
    y0 = st[layout.S_Y]
    d_all, d_gate, min_cx = contact.boundary_distance(x0, y0, 1.0, 0.0, x0, y0, 1.0, 0.0,
                                                      pr[layout.P_HALF_LEN], pr[layout.P_HALF_W],
                                                      seg, nseg)
    st[layout.S_D] = d_all
    st[layout.S_DGATE] = d_gate
    st[layout.S_DGATE_MIN] = d_gate if d_gate > 0.0 else np.inf
    st[layout.S_KMAX2] = 0.0 if st[layout.S_DGATE_MIN] == np.inf else 1.0 / (d_gate * d_gate)
    code = _failure(d_all, 0.0, 0.0, 0.0, pr[layout.P_AYLIM])
    if code != layout.FAIL_NONE:
        st[layout.S_FAIL] = code
    end, _ = _ends(code, min_cx > pr[layout.P_X_FINISH], 0.0, pr[layout.P_TMAX],
                   pr[layout.P_STOP_ON_VIOLATION] > 0.5)
    st[layout.S_DONE] = 1.0 if end else 0.0


@njit(**_JIT)
def _record(st, out):
    out[layout.R_T] = st[layout.S_T]
    out[layout.R_PSI] = st[layout.S_PSI]
    out[layout.R_PSI_DOT] = st[layout.S_PSI_DOT]
    out[layout.R_PHI] = st[layout.S_PHI]
    out[layout.R_PHI_DOT] = st[layout.S_PHI_DOT]
    out[layout.R_X] = st[layout.S_X]
    out[layout.R_Y] = st[layout.S_Y]
    out[layout.R_YAW] = st[layout.S_YAW]
    out[layout.R_VY] = st[layout.S_VY]
    out[layout.R_R] = st[layout.S_R]
    out[layout.R_AY] = st[layout.S_AY]
    out[layout.R_D] = st[layout.S_D]
    out[layout.R_MPHI] = st[layout.S_MPHI]
    out[layout.R_MD] = st[layout.S_MD]
    out[layout.R_ROLL] = st[layout.S_ROLL]
    out[layout.R_FZ_FL] = st[layout.S_FZ_FL]
    out[layout.R_FZ_FR] = st[layout.S_FZ_FR]
    out[layout.R_FZ_RL] = st[layout.S_FZ_RL]
    out[layout.R_FZ_RR] = st[layout.S_FZ_RR]


@njit(**_JIT)
def run_row(st, pr, seg, nseg, u, n_sub, dt, rec, record):
    """Advance one row through len(u) control segments of n_sub substeps (in place)."""
    p = pr[layout.P_GEAR]
    kg = pr[layout.P_STIFFNESS]
    e0 = pr[layout.P_FREEPLAY]
    mk = pr[layout.P_MK]
    ms = pr[layout.P_MS]
    iphi = pr[layout.P_IPHI]
    mu = pr[layout.P_MU]
    ksc = pr[layout.P_KSC]
    wst = pr[layout.P_WSTRIBECK]
    ipsi = pr[layout.P_IPSI]
    cpsi = pr[layout.P_CPSI]
    mass = pr[layout.P_MASS]
    iz = pr[layout.P_IZ]
    lf = pr[layout.P_LF]
    lr = pr[layout.P_LR]
    trail = pr[layout.P_TRAIL]
    linear = pr[layout.P_LINEAR] > 0.5
    cf = pr[layout.P_CF]
    cr = pr[layout.P_CR]
    bf = pr[layout.P_BF]
    br = pr[layout.P_BR]
    csh = pr[layout.P_CSHAPE]
    ee = pr[layout.P_CURVATURE]
    df = pr[layout.P_DF]
    dr = pr[layout.P_DR]
    v = pr[layout.P_V]
    inv_v = 1.0 / v
    inv_mass = 1.0 / mass
    inv_iz = 1.0 / iz
    torque_mode = pr[layout.P_TORQUE_MODE] > 0.5
    psi_max = pr[layout.P_PSI_MAX]
    twin = pr[layout.P_MODEL] > 0.5
    cw_f = cw_r = k_roll_eff = 0.0
    if twin:
        a4, a5 = pr[layout.P_KY_A4], pr[layout.P_KY_A5]
        cw_f = vehicle.wheel_stiffness_scale(cf, pr[layout.P_FZ_F], a4, a5)
        cw_r = vehicle.wheel_stiffness_scale(cr, pr[layout.P_FZ_R], a4, a5)
        k_roll_eff = (pr[layout.P_ROLL_KF] + pr[layout.P_ROLL_KR]
                      - pr[layout.P_ROLL_MH] * layout.GRAVITY_MPS2)
    if record:
        _record(st, rec[0])
    seg_time = n_sub * dt
    # the state lives in locals inside the loop; st is written at segment ends
    t = st[layout.S_T]
    psi = st[layout.S_PSI]
    psid = st[layout.S_PSI_DOT]
    phi = st[layout.S_PHI]
    w = st[layout.S_PHI_DOT]
    vy = st[layout.S_VY]
    r = st[layout.S_R]
    x = st[layout.S_X]
    y = st[layout.S_Y]
    yaw = st[layout.S_YAW]
    c = st[layout.S_COS]
    s = st[layout.S_SIN]
    xd = st[layout.S_XDOT]
    yd = st[layout.S_YDOT]
    fvy_prev = st[layout.S_FVY_PREV]
    fyaw_prev = st[layout.S_FYAW_PREV]
    int_psid2 = st[layout.S_INT_PSIDOT2]
    nsub_done = st[layout.S_NSUB]
    ay = st[layout.S_AY]
    m_phi = st[layout.S_MPHI]
    fvy = st[layout.S_FVY]
    fyaw = st[layout.S_FYAW]
    roll = st[layout.S_ROLL]
    roll_rate = st[layout.S_ROLL_RATE]
    froll = st[layout.S_FROLL]
    froll_prev = st[layout.S_FROLL_PREV]
    ay_prev = st[layout.S_AY_PREV]
    fz_fl = st[layout.S_FZ_FL]
    fz_fr = st[layout.S_FZ_FR]
    fz_rl = st[layout.S_FZ_RL]
    fz_rr = st[layout.S_FZ_RR]
    md = st[layout.S_MD]
    d_all = st[layout.S_D]
    d_gate = st[layout.S_DGATE]
    dgate_min = st[layout.S_DGATE_MIN]
    aymax = st[layout.S_AYMAX]
    pen_d = st[layout.S_PEN_D]
    pen_ay = st[layout.S_PEN_AY]
    fail = st[layout.S_FAIL]
    fail_t = st[layout.S_FAIL_T]
    fail_prog = st[layout.S_FAIL_PROGRESS]
    done = st[layout.S_DONE] != 0.0
    half_len = pr[layout.P_HALF_LEN]
    half_w = pr[layout.P_HALF_W]
    ay_limit = pr[layout.P_AYLIM]
    x_finish = pr[layout.P_X_FINISH]
    x0 = pr[layout.P_X0]
    inv_span = 1.0 / (x_finish + half_len - x0)
    t_max = pr[layout.P_TMAX]
    stop_on_violation = pr[layout.P_STOP_ON_VIOLATION] > 0.5
    for k in range(u.shape[0]):
        if not done:
            psi0 = psi
            if torque_mode:
                md = u[k]
            else:
                psid = (u[k] - psi0) / seg_time
            if st[layout.S_STARTED] == 0.0:
                st[layout.S_STARTED] = 1.0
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
                     fz_rr) = vehicle.twin_track_forces(phi, vy, r, roll, roll_rate, ay_est, v,
                                                        lf, lr, inv_mass, inv_iz, trail, csh, ee,
                                                        linear, cw_f, cw_r, k_roll_eff, pr)
                else:
                    ay, fvy, fyaw, m_phi = vehicle.vehicle_forces(phi, vy, r, v, inv_v, lf, lr,
                                                                  cf, cr, bf, br, csh, ee, df, dr,
                                                                  linear, inv_mass, inv_iz, trail)
                # criterion and constraints on the new state
                ay_abs = abs(ay)
                d_all, d_gate, min_cx = contact.boundary_distance(x, y, c, s, xp, yp, cp, sp,
                                                                  half_len, half_w, seg, nseg)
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
                if code == layout.FAIL_NONE:
                    code = late  # the time limit, if the run ends by it
                # the first failure is kept, except that divergence overrides it (the numbers
                # after it mean nothing)
                if code != layout.FAIL_NONE and (fail == layout.FAIL_NONE
                                                 or code == layout.FAIL_DIVERGED):
                    fail = code
                    fail_t = t
                    fail_prog = _progress(x, x0, inv_span)
                if end:
                    done = True
                    break
            if not torque_mode and not done:
                psi = u[k]
            st[layout.S_T] = t
            st[layout.S_PSI] = psi
            st[layout.S_PSI_DOT] = psid
            st[layout.S_PHI] = phi
            st[layout.S_PHI_DOT] = w
            st[layout.S_VY] = vy
            st[layout.S_R] = r
            st[layout.S_X] = x
            st[layout.S_Y] = y
            st[layout.S_YAW] = yaw
            st[layout.S_COS] = c
            st[layout.S_SIN] = s
            st[layout.S_XDOT] = xd
            st[layout.S_YDOT] = yd
            st[layout.S_FVY_PREV] = fvy_prev
            st[layout.S_FYAW_PREV] = fyaw_prev
            st[layout.S_INT_PSIDOT2] = int_psid2
            st[layout.S_NSUB] = nsub_done
            st[layout.S_AY] = ay
            st[layout.S_MPHI] = m_phi
            st[layout.S_FVY] = fvy
            st[layout.S_FYAW] = fyaw
            st[layout.S_ROLL] = roll
            st[layout.S_ROLL_RATE] = roll_rate
            st[layout.S_FROLL] = froll
            st[layout.S_FROLL_PREV] = froll_prev
            st[layout.S_AY_PREV] = ay_prev
            st[layout.S_FZ_FL] = fz_fl
            st[layout.S_FZ_FR] = fz_fr
            st[layout.S_FZ_RL] = fz_rl
            st[layout.S_FZ_RR] = fz_rr
            st[layout.S_MD] = md
            st[layout.S_D] = d_all
            st[layout.S_DGATE] = d_gate
            st[layout.S_DGATE_MIN] = dgate_min
            st[layout.S_KMAX2] = 0.0 if dgate_min == np.inf else 1.0 / (dgate_min * dgate_min)
            st[layout.S_AYMAX] = aymax
            st[layout.S_PEN_D] = pen_d
            st[layout.S_PEN_AY] = pen_ay
            st[layout.S_FAIL] = fail
            st[layout.S_FAIL_T] = fail_t
            st[layout.S_FAIL_PROGRESS] = fail_prog
            st[layout.S_PROGRESS] = _progress(x, x0, inv_span)
            st[layout.S_DONE] = 1.0 if done else 0.0
        if record:
            _record(st, rec[k + 1])


@njit(**_JIT)
def run_serial(S, P, SEG, NSEG, U, n_sub, dt, REC, record):
    """All rows, one after another: the reference that ``lanes`` is checked against."""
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
    p = pr[layout.P_GEAR]
    phi = 0.0
    w = 0.0
    for i in range(n - 1):
        m_psi = gear_torque(psi[i], phi, p, pr[layout.P_STIFFNESS], pr[layout.P_FREEPLAY])
        m_tot = wheel_torque(m_psi, m_phi[i], phi, p, pr[layout.P_KSC])
        phi, w = wheel_step(phi, w, m_tot, pr[layout.P_MK], pr[layout.P_MS], pr[layout.P_IPHI],
                            pr[layout.P_MU], pr[layout.P_WSTRIBECK], dt)
        phi_out[i + 1] = phi
        w_out[i + 1] = w
    return phi_out, w_out
