"""The kernel vectorised across rows: blocks of ``LANES`` rows advance one substep at a time,
every quantity a row of a (quantity, lane) array, so that LLVM compiles the per-lane loops to
SIMD instructions. Same arithmetic as ``kernel.run_row`` in the same order, branches written as
selects: the results are bitwise those of ``run_row`` (``tests/test_kernel_lanes.py``).

Rows of the single-track model with Coulomb friction run here; twin-track rows and Stribeck
friction (an ``exp`` per substep, which would keep the loop scalar) take ``run_row``. Per
substep of a block:

1. integration and tyre forces (two vectorised loops, here);
2. the boundary distance (``lanes_contact``): where the body is inside one segment or in
   a gap far from every cone, and, where enough lanes need the exact contact, of those that
   meet a single segment end (the body entering, leaving or approaching a gate whose
   neighbours are beyond reach: nearly all of them on ISO 3888-2), both vectorised; then the
   exact contact (``contact.boundary_distance``) of the other lanes, one by one;
3. criterion, failure codes and the end of each run (vectorised, here).

The torque excitation's steering step and the Magic Formula curvature's second ``atan`` per
tyre run (in loops of their own) only in blocks that have rows needing them.

A lane that ends keeps its state (later substeps select the old values) until the next control
segment starts, when the ended rows leave the block.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

from steer_env.physics import kernel, lanes_contact, layout, maths
from steer_env.physics.lanes_contact import (
    NX,
    ONE_SEGMENT_LANES_PER_USE,
    X_ACT,
    X_CP,
    X_D_ALL,
    X_D_GATE,
    X_INV_IZ,
    X_INV_MASS,
    X_INV_SPAN,
    X_INV_V,
    X_MIN_CX,
    X_PSI0,
    X_PSI_T,
    X_PSID_T,
    X_SP,
    X_XP,
    X_YP,
)

# a fingerprint of the sources compiled in here (``steer_env.physics.jit_sources``; a test checks)
COMPILED_AGAINST = "17c2b18a966b"

LANES = 32  # rows per block: 8 AVX2 vectors
MIN_LANES = 4  # fewer rows than this run one by one (``run_row``): the block costs more
# numba's thread count, frozen into the compiled code (numba.get_num_threads() would make it
# uncacheable); it only decides how a small batch is cut into blocks
_CORES = numba.config.NUMBA_NUM_THREADS
_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}
_INLINE = {**_JIT, "inline": "always"}


@njit(**_INLINE)
def _tyre_force(alpha, c_alpha, b, c, d, e, linear, curved):
    """``vehicle.tyre_force`` in select form; ``curved``: whether any lane of the block has a
    curvature factor (else its second ``atan`` is left out: what it selects is the first)."""
    ba = b * alpha
    at = maths.atan_lanes(ba)
    at2 = maths.atan_lanes(ba - e * (ba - at)) if curved else at
    at = at2 if e != 0.0 else at
    nonlin = d * maths.sin_lanes(c * at)
    return c_alpha * alpha if linear else nonlin


@njit(**_INLINE)
def _wheel_step(phi, w, m, mk, ms, inertia, mu, dt):
    """``kernel.wheel_step`` (Coulomb friction) in select form: the three cases' numerators
    are selected before the one division, which leaves every value as the branches give it."""
    half = 0.5 * dt * mu
    denom = inertia + half
    sgn_m = 1.0 if m > 0.0 else -1.0
    num_break = dt * (m - mk * sgn_m)
    sgn = 1.0 if w > 0.0 else -1.0
    z = (inertia - half) * w + dt * m
    slip = z * sgn > dt * mk
    num_slip = z - dt * mk * sgn
    s2 = 1.0 if z > 0.0 else -1.0
    rev = abs(m) > ms and z * m > 0.0 and abs(z) > dt * mk
    num_rev = z - dt * mk * s2
    stuck = w == 0.0
    moves = abs(m) > ms if stuck else (slip or rev)
    num = num_break if stuck else (num_slip if slip else num_rev)
    wn = num / denom
    return (phi + dt * wn, wn) if moves else (phi, 0.0)


@njit(**_INLINE)
def _load(S, P, SEG, NSEG, rows, nl, L, Q, X):
    for ln in range(nl):
        b = rows[ln]
        for q in range(layout.NS):
            L[q, ln] = S[b, q]
        for q in range(layout.NP):
            Q[q, ln] = P[b, q]
        X[X_INV_V, ln] = 1.0 / P[b, layout.P_V]
        X[X_INV_MASS, ln] = 1.0 / P[b, layout.P_MASS]
        X[X_INV_IZ, ln] = 1.0 / P[b, layout.P_IZ]
        X[X_INV_SPAN, ln] = 1.0 / (P[b, layout.P_X_FINISH] + P[b, layout.P_HALF_LEN]
                                   - P[b, layout.P_X0])
        lanes_contact.cursor(SEG[b], NSEG[b], -np.inf, X, ln)


@njit(**_INLINE)
def _integrate_torque(L, Q, X, nl, dt):
    """Phase 1a': the steering wheel's step under torque excitation (leapfrog, trapezoidal
    damping, the lock) into ``X_PSI_T`` / ``X_PSID_T``, which ``_integrate`` selects for the
    torque-excited lanes; run only for blocks that have any."""
    for ln in range(nl):
        ipsi = Q[layout.P_IPSI, ln]
        cpsi = Q[layout.P_CPSI, ln]
        psi_max = Q[layout.P_PSI_MAX, ln]
        psi = L[layout.S_PSI, ln]
        psid = L[layout.S_PSI_DOT, ln]
        md = L[layout.S_MD, ln]
        m_psi = kernel.gear_torque(psi, L[layout.S_PHI, ln], Q[layout.P_GEAR, ln],
                                   Q[layout.P_STIFFNESS, ln], Q[layout.P_FREEPLAY, ln])
        den = ipsi + 0.5 * dt * cpsi
        psid_t = ((ipsi - 0.5 * dt * cpsi) * psid + dt * (md - m_psi)) / den
        psi_t = psi + dt * psid_t
        over = psi_t > psi_max
        under = psi_t < -psi_max
        X[X_PSI_T, ln] = psi_max if over else (-psi_max if under else psi_t)
        X[X_PSID_T, ln] = 0.0 if (over or under) else psid_t


@njit(**_INLINE)
def _integrate(L, Q, X, nl, i, dt):
    """Phase 1a: ``run_row``'s integration of the steering and of the vehicle over a substep,
    with the forces of the previous state; the torque-excited lanes' steering wheel from
    ``_integrate_torque``."""
    for ln in range(nl):
        act = X[X_ACT, ln] != 0.0
        p = Q[layout.P_GEAR, ln]
        v = Q[layout.P_V, ln]
        torque_mode = Q[layout.P_TORQUE_MODE, ln] > 0.5
        psi_t = X[X_PSI_T, ln]
        psid_t = X[X_PSID_T, ln]
        psi = L[layout.S_PSI, ln]
        psid = L[layout.S_PSI_DOT, ln]
        phi = L[layout.S_PHI, ln]
        w = L[layout.S_PHI_DOT, ln]
        vy = L[layout.S_VY, ln]
        r = L[layout.S_R, ln]
        x = L[layout.S_X, ln]
        y = L[layout.S_Y, ln]
        yaw = L[layout.S_YAW, ln]
        c = L[layout.S_COS, ln]
        s = L[layout.S_SIN, ln]
        xd = L[layout.S_XDOT, ln]
        yd = L[layout.S_YDOT, ln]
        fvy = L[layout.S_FVY, ln]
        fyaw = L[layout.S_FYAW, ln]
        fvy_prev = L[layout.S_FVY_PREV, ln]
        fyaw_prev = L[layout.S_FYAW_PREV, ln]
        nsub = L[layout.S_NSUB, ln]
        psi0 = X[X_PSI0, ln]
        t = L[layout.S_T, ln]
        int_psid2 = L[layout.S_INT_PSIDOT2, ln]
        m_phi = L[layout.S_MPHI, ln]

        m_psi = kernel.gear_torque(psi, phi, p, Q[layout.P_STIFFNESS, ln], Q[layout.P_FREEPLAY, ln])
        # torque excitation (``_integrate_torque``) or the kinematic ramp
        psi_n = psi_t if torque_mode else psi0 + (i + 1) * dt * psid
        psid_n = psid_t if torque_mode else psid
        m_tot = kernel.wheel_torque(m_psi, m_phi, phi, p, Q[layout.P_KSC, ln])
        phi_n, w_n = _wheel_step(phi, w, m_tot, Q[layout.P_MK, ln], Q[layout.P_MS, ln],
                                 Q[layout.P_IPHI, ln], Q[layout.P_MU, ln], dt)
        vy_n = vy + dt * (1.5 * fvy - 0.5 * fvy_prev)
        r_n = r + dt * (1.5 * fyaw - 0.5 * fyaw_prev)
        dyaw = 0.5 * dt * (r + r_n)
        c_n, s_n = kernel.rotate(c, s, dyaw)
        xd_n = v * c_n - vy_n * s_n
        yd_n = v * s_n + vy_n * c_n
        nsub_n = nsub + 1.0

        X[X_XP, ln] = x
        X[X_YP, ln] = y
        X[X_CP, ln] = c
        X[X_SP, ln] = s
        L[layout.S_PSI, ln] = psi_n if act else psi
        L[layout.S_PSI_DOT, ln] = psid_n if act else psid
        L[layout.S_PHI, ln] = phi_n if act else phi
        L[layout.S_PHI_DOT, ln] = w_n if act else w
        L[layout.S_VY, ln] = vy_n if act else vy
        L[layout.S_R, ln] = r_n if act else r
        L[layout.S_FVY_PREV, ln] = fvy if act else fvy_prev
        L[layout.S_FYAW_PREV, ln] = fyaw if act else fyaw_prev
        L[layout.S_YAW, ln] = yaw + dyaw if act else yaw
        L[layout.S_COS, ln] = c_n if act else c
        L[layout.S_SIN, ln] = s_n if act else s
        L[layout.S_XDOT, ln] = xd_n if act else xd
        L[layout.S_YDOT, ln] = yd_n if act else yd
        L[layout.S_X, ln] = x + 0.5 * dt * (xd + xd_n) if act else x
        L[layout.S_Y, ln] = y + 0.5 * dt * (yd + yd_n) if act else y
        L[layout.S_NSUB, ln] = nsub_n if act else nsub
        L[layout.S_T, ln] = nsub_n * dt if act else t
        L[layout.S_INT_PSIDOT2, ln] = int_psid2 + psid_n * psid_n * dt if act else int_psid2


@njit(**_INLINE)
def _forces(L, Q, X, nl, curved):
    """Phase 1b: the tyre forces on the new state (``vehicle.vehicle_forces``); ``curved``
    (a constant where this is inlined) as in ``_tyre_force``. It reads only the state it does
    not write (and, for the lanes that have ended, what it leaves as it was), so running it
    again with ``curved`` gives what that run alone would."""
    for ln in range(nl):
        act = X[X_ACT, ln] != 0.0
        phi = L[layout.S_PHI, ln]
        vy = L[layout.S_VY, ln]
        r = L[layout.S_R, ln]
        lf = Q[layout.P_LF, ln]
        lr = Q[layout.P_LR, ln]
        inv_v = X[X_INV_V, ln]
        linear = Q[layout.P_LINEAR, ln] > 0.5
        csh = Q[layout.P_CSHAPE, ln]
        ee = Q[layout.P_CURVATURE, ln]
        ay_old = L[layout.S_AY, ln]
        fvy_old = L[layout.S_FVY, ln]
        fyaw_old = L[layout.S_FYAW, ln]
        m_phi_old = L[layout.S_MPHI, ln]
        af = phi - maths.atan_lanes((vy + lf * r) * inv_v)
        ar = -maths.atan_lanes((vy - lr * r) * inv_v)
        ff = _tyre_force(af, Q[layout.P_CF, ln], Q[layout.P_BF, ln], csh, Q[layout.P_DF, ln], ee,
                         linear, curved)
        fr = _tyre_force(ar, Q[layout.P_CR, ln], Q[layout.P_BR, ln], csh, Q[layout.P_DR, ln], ee,
                         linear, curved)
        cphi = maths.cos_lanes(phi)
        ay = (ff * cphi + fr) * X[X_INV_MASS, ln]
        L[layout.S_AY, ln] = ay if act else ay_old
        L[layout.S_FVY, ln] = ay - Q[layout.P_V, ln] * r if act else fvy_old
        L[layout.S_FYAW, ln] = (lf * ff * cphi - lr * fr) * X[X_INV_IZ, ln] if act else fyaw_old
        L[layout.S_MPHI, ln] = -Q[layout.P_TRAIL, ln] * ff if act else m_phi_old


@njit(**_INLINE)
def _criterion(L, Q, X, nl, dt):
    """Phase 3: ``run_row``'s criterion, constraints and run ends; returns the lanes still
    active."""
    n_act = 0
    for ln in range(nl):
        act = X[X_ACT, ln] != 0.0
        d_all = X[X_D_ALL, ln]
        d_gate = X[X_D_GATE, ln]
        ay_abs = abs(L[layout.S_AY, ln])
        ay_limit = Q[layout.P_AYLIM, ln]
        t = L[layout.S_T, ln]
        dgate_min = L[layout.S_DGATE_MIN, ln]
        aymax = L[layout.S_AYMAX, ln]
        pen_d = L[layout.S_PEN_D, ln]
        pen_ay = L[layout.S_PEN_AY, ln]
        fail = L[layout.S_FAIL, ln]
        fail_t = L[layout.S_FAIL_T, ln]
        fail_prog = L[layout.S_FAIL_PROGRESS, ln]
        d_old = L[layout.S_D, ln]
        dgate_old = L[layout.S_DGATE, ln]
        yaw = L[layout.S_YAW, ln]
        phi = L[layout.S_PHI, ln]
        x = L[layout.S_X, ln]
        dgate_min_n = d_gate if (d_gate > 0.0 and d_gate < dgate_min) else dgate_min
        aymax_n = ay_abs if ay_abs > aymax else aymax
        pen_d_n = pen_d - d_all * dt if d_all <= 0.0 else pen_d
        pen_ay_n = pen_ay + (ay_abs - ay_limit) * dt if ay_abs > ay_limit else pen_ay
        code = kernel._failure(d_all, ay_abs, yaw, phi, ay_limit)
        # ``kernel._ends``: a hard failure, the finish, then the time limit
        hard = code >= layout.FAIL_HEADING or (code != layout.FAIL_NONE and
                                          Q[layout.P_STOP_ON_VIOLATION, ln] > 0.5)
        finished = X[X_MIN_CX, ln] > Q[layout.P_X_FINISH, ln]
        timeout = t >= Q[layout.P_TMAX, ln] - 1e-9
        end = hard or finished or timeout
        late = layout.FAIL_TIME_LIMIT if (timeout and not (hard or finished)) else layout.FAIL_NONE
        code = late if code == layout.FAIL_NONE else code
        first = act and code != layout.FAIL_NONE and (fail == layout.FAIL_NONE
                                                      or code == layout.FAIL_DIVERGED)
        prog = kernel._progress(x, Q[layout.P_X0, ln], X[X_INV_SPAN, ln])
        L[layout.S_FAIL, ln] = code if first else fail
        L[layout.S_FAIL_T, ln] = t if first else fail_t
        L[layout.S_FAIL_PROGRESS, ln] = prog if first else fail_prog
        L[layout.S_D, ln] = d_all if act else d_old
        L[layout.S_DGATE, ln] = d_gate if act else dgate_old
        L[layout.S_DGATE_MIN, ln] = dgate_min_n if act else dgate_min
        L[layout.S_AYMAX, ln] = aymax_n if act else aymax
        L[layout.S_PEN_D, ln] = pen_d_n if act else pen_d
        L[layout.S_PEN_AY, ln] = pen_ay_n if act else pen_ay
        still = act and not end
        X[X_ACT, ln] = 1.0 if still else 0.0
        n_act += 1 if still else 0
    return n_act


@njit(**_INLINE)
def _substeps(L, Q, X, SEG, NSEG, rows, nl, n_sub, dt, torque, curved):
    """The substeps of one control segment. ``torque`` / ``curved``: whether any lane of the
    block is torque-excited / has a Magic Formula curvature factor; the loops for those run
    only then, outside the others, so that each loop is compiled once (two copies of every
    loop, one per kind of block, made the kernel's compile four times longer)."""
    n_act = nl
    for i in range(n_sub):
        if n_act == 0:
            break
        if torque:
            _integrate_torque(L, Q, X, nl, dt)
        _integrate(L, Q, X, nl, i, dt)
        _forces(L, Q, X, nl, False)
        if curved:  # the same forces with the second atan, for every lane
            _forces(L, Q, X, nl, True)
        if lanes_contact.fast_boundary(L, Q, X, nl) * ONE_SEGMENT_LANES_PER_USE >= nl:
            lanes_contact.one_segment_contact(L, Q, X, nl)
        lanes_contact.boundary(L, Q, X, SEG, NSEG, rows, nl)
        n_act = _criterion(L, Q, X, nl, dt)


@njit(**_JIT)
def run_block(S, P, SEG, NSEG, U, n_sub, dt, REC, record, rows):
    """``kernel.run_row`` for the rows ``rows`` (at most ``LANES``), in lanes.

    At each control segment's start the rows that have ended leave the block (their lanes are
    filled by moving the others down), so that the vector loops only run lanes still moving;
    an ended row's state is already in ``S``, from which its records are taken.
    """
    nl = rows.shape[0]
    lane_rows = rows.copy()  # the row in each lane
    gone = np.empty(nl, np.int64)  # rows that have left the block
    n_gone = 0
    L = np.empty((layout.NS, LANES))
    Q = np.empty((layout.NP, LANES))
    X = np.zeros((NX, LANES))
    _load(S, P, SEG, NSEG, lane_rows, nl, L, Q, X)
    seg_time = n_sub * dt
    if record:
        for ln in range(nl):
            kernel._record(S[lane_rows[ln]], REC[lane_rows[ln], 0])
    for k in range(U.shape[1]):
        # compact: ended rows out, the others moved down (a lane's arithmetic does not depend
        # on its position)
        kept = 0
        for ln in range(nl):
            if L[layout.S_DONE, ln] != 0.0:
                gone[n_gone] = lane_rows[ln]
                n_gone += 1
                continue
            if kept != ln:
                L[:, kept] = L[:, ln]
                Q[:, kept] = Q[:, ln]
                X[:, kept] = X[:, ln]
                lane_rows[kept] = lane_rows[ln]
            kept += 1
        nl = kept
        if nl == 0 and not record:
            break
        for ln in range(nl):
            b = lane_rows[ln]
            X[X_ACT, ln] = 1.0
            X[X_PSI0, ln] = L[layout.S_PSI, ln]
            if Q[layout.P_TORQUE_MODE, ln] > 0.5:
                L[layout.S_MD, ln] = U[b, k]
            else:
                L[layout.S_PSI_DOT, ln] = (U[b, k] - L[layout.S_PSI, ln]) / seg_time
            if L[layout.S_STARTED, ln] == 0.0:
                L[layout.S_STARTED, ln] = 1.0
                L[layout.S_FVY_PREV, ln] = L[layout.S_FVY, ln]  # first substep: Euler start for AB2
                L[layout.S_FYAW_PREV, ln] = L[layout.S_FYAW, ln]
                L[layout.S_FROLL_PREV, ln] = L[layout.S_FROLL, ln]
                L[layout.S_AY_PREV, ln] = L[layout.S_AY, ln]
        # blocks of the default models only (angle excitation, no Magic Formula curvature)
        # skip a division and two atan per lane and substep
        torque = False
        curved = False
        for ln in range(nl):
            torque |= Q[layout.P_TORQUE_MODE, ln] > 0.5
            curved |= Q[layout.P_CURVATURE, ln] != 0.0
        _substeps(L, Q, X, SEG, NSEG, lane_rows, nl, n_sub, dt, torque, curved)
        for ln in range(nl):
            b = lane_rows[ln]
            done = X[X_ACT, ln] == 0.0
            if Q[layout.P_TORQUE_MODE, ln] <= 0.5 and not done:
                L[layout.S_PSI, ln] = U[b, k]
            dgate_min = L[layout.S_DGATE_MIN, ln]
            L[layout.S_KMAX2, ln] = 0.0 if dgate_min == np.inf else 1.0 / (dgate_min * dgate_min)
            L[layout.S_PROGRESS, ln] = kernel._progress(L[layout.S_X, ln], Q[layout.P_X0, ln],
                                                        X[X_INV_SPAN, ln])
            L[layout.S_DONE, ln] = 1.0 if done else 0.0
            for q in range(layout.NS):
                S[b, q] = L[q, ln]
            if record:
                kernel._record(S[b], REC[b, k + 1])
        if record:
            for g in range(n_gone):
                kernel._record(S[gone[g]], REC[gone[g], k + 1])


@njit(**_INLINE)
def _split(P, n_rows):
    """(rows for the lanes, rows for ``run_row``)."""
    lanes = np.empty(n_rows, np.int64)
    single = np.empty(n_rows, np.int64)
    nl = 0
    ns = 0
    for b in range(n_rows):
        if P[b, layout.P_MODEL] < 0.5 and P[b, layout.P_WSTRIBECK] == 0.0:
            lanes[nl] = b
            nl += 1
        else:
            single[ns] = b
            ns += 1
    if nl < MIN_LANES:
        single[ns:ns + nl] = lanes[:nl]
        ns += nl
        nl = 0
    return lanes[:nl], single[:ns]


@njit(**_JIT)
def run_lanes_serial(S, P, SEG, NSEG, U, n_sub, dt, REC, record):
    """All rows of ``kernel.run_serial``'s arguments: blocks of lanes, then the rest by row."""
    if S.shape[0] < MIN_LANES:  # the single env: no block, and nothing to allocate
        for b in range(S.shape[0]):
            kernel.run_row(S[b], P[b], SEG[b], NSEG[b], U[b], n_sub, dt, REC[b], record)
        return
    lanes, single = _split(P, S.shape[0])
    for j in range(0, lanes.shape[0], LANES):
        run_block(S, P, SEG, NSEG, U, n_sub, dt, REC, record, lanes[j:j + LANES])
    for b in single:
        kernel.run_row(S[b], P[b], SEG[b], NSEG[b], U[b], n_sub, dt, REC[b], record)


@njit(parallel=True, **_JIT)
def run_lanes_parallel(S, P, SEG, NSEG, U, n_sub, dt, REC, record):
    """``run_lanes_serial`` with the blocks and the single rows spread over the cores; a batch
    of fewer than ``LANES`` rows per core is cut into one block per core (of at least
    ``MIN_LANES`` rows) so that every core has a share."""
    lanes, single = _split(P, S.shape[0])
    n = lanes.shape[0]
    n_blocks = max((n + LANES - 1) // LANES, min(_CORES, n // MIN_LANES))
    size = (n + n_blocks - 1) // n_blocks if n_blocks > 0 else 0
    for j in prange(n_blocks):
        run_block(S, P, SEG, NSEG, U, n_sub, dt, REC, record,
                  lanes[j * size:min((j + 1) * size, n)])
    for q in prange(single.shape[0]):
        b = single[q]
        kernel.run_row(S[b], P[b], SEG[b], NSEG[b], U[b], n_sub, dt, REC[b], record)
