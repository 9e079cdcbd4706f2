"""The compiled per-step functions of the lane-change envs: actions -> kernel inputs, and after
the kernel: reward, episode-end flags, info and observation, for every row of a batch.

Column layouts (the contract with :mod:`steer_env.envs.core`):

- ``C`` (NC,) float64: the scalar settings ``C_*``;
- ``OUT`` (B, N_OUT) float64: reward, terminated, truncated (1.0 / 0.0), the state part of the
  info (``INFO_STATE_KEYS``) and the failure code;
- ``TERMS`` (B, 3): the steering, precision and comfort parts of the *rewarded* criterion after
  the previous step (capped in the bounded reward mode, exact otherwise).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from steer_env.envs.config import INFO_FLOAT_KEYS, MODE_ANGLE, MODE_RATE
from steer_env.envs.observation import N_PRIVILEGED, N_SENSOR
from steer_env.physics import kernel, layout

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}
# a fingerprint of the sources compiled in here (``steer_env.physics.jit_sources``; a test checks)
COMPILED_AGAINST = "56fae6e8ee5d"

# Scalar settings, packed into one float64 array ``C`` (fewer arguments make the per-step
# dispatch cheaper).
(C_MODE, C_PSI_MAX, C_CONTROL_DT, C_PEN_BASE, C_PEN_EXTRA, C_PRIVILEGED, C_KCAP2, C_AYCAP,
 C_PEN_BOUND, C_RESIDUAL, C_NFEAT, C_LOG) = range(12)
NC = 12
O_REWARD, O_TERMINATED, O_TRUNCATED = 0, 1, 2
O_INFO = 3
INFO_STATE_KEYS = INFO_FLOAT_KEYS[:12]  # jw_so_far .. a_y_max_mps2
O_FAIL = O_INFO + len(INFO_STATE_KEYS)
N_OUT = O_FAIL + 1


@njit(**_JIT)
def actions_to_inputs(S, a, C, SCALE, RESIDUAL, ACTIVE, U):
    """Actions ``a`` (B,) in [-1, 1] -> kernel inputs ``U`` (B, 1); ``ACTIVE`` (B,) <- the
    rows not done yet.

    ``SCALE`` (B,): what action 1 means per row (rad/s, rad or Nm). Finite actions outside
    [-1, 1] saturate. rate: psi at the step end = psi + a*scale*h, held within the lock
    +-psi_max; angle: a*scale; residual angle: ``RESIDUAL[k]`` (the open-loop signal at the end of
    step k) + a*scale, within the lock; torque: a*scale [Nm]. Returns the index of the first
    non-finite action, or -1.
    """
    mode = int(C[C_MODE])
    psi_max = C[C_PSI_MAX]
    h = C[C_CONTROL_DT]
    residual = C[C_RESIDUAL] != 0.0
    last = RESIDUAL.shape[0] - 1
    for b in range(a.shape[0]):
        x = a[b]
        if not math.isfinite(x):
            return b
        ACTIVE[b] = S[b, layout.S_DONE] == 0.0
        x = min(max(x, -1.0), 1.0)
        if mode == MODE_RATE:
            u = S[b, layout.S_PSI] + x * SCALE[b] * h
            U[b, 0] = min(max(u, -psi_max), psi_max)
        elif mode == MODE_ANGLE:
            if residual:
                k = min(int(S[b, layout.S_T] / h + 0.5), last)
                u = RESIDUAL[k] + x * SCALE[b]
                U[b, 0] = min(max(u, -psi_max), psi_max)
            else:
                U[b, 0] = x * SCALE[b]
        else:
            U[b, 0] = x * SCALE[b]
    return -1


@njit(**_JIT)
def _clip(v, lo, hi):
    if v < lo:
        return lo
    if v > hi:
        return hi
    return v


@njit(**_JIT)
def observe_row(st, pr, seg, nseg, preview, nfeat, privileged, bounds, inv_scale, out):
    """The observation of one row (layout: ``EnvConfig.observation_names``), clipped into
    ``bounds`` (2, obs_dim) = (low, high) in SI units, then times ``inv_scale`` (obs_dim,)."""
    lo = bounds[0]
    hi = bounds[1]
    y = st[layout.S_Y]
    sensors = (st[layout.S_PSI], st[layout.S_PSI_DOT], st[layout.S_R], st[layout.S_AY],
               st[layout.S_YAW], y, pr[layout.P_V], st[layout.S_PROGRESS])
    for i in range(N_SENSOR):
        out[i] = _clip(sensors[i], lo[i], hi[i]) * inv_scale[i]
    x = st[layout.S_X]
    n = preview.shape[0]
    last_gate = nseg - 1  # tracks end with a gate
    for j in range(n):
        xp = x + preview[j]
        k = nseg - 1  # past the last segment: keep the finish gate's edges
        for i in range(nseg):
            if xp <= seg[i, 1]:
                k = i  # in force at xp, or the next bounded segment ahead of it
                break
        o = N_SENSOR + nfeat * j
        out[o] = _clip(seg[k, 2] - y, lo[o], hi[o]) * inv_scale[o]
        out[o + 1] = _clip(seg[k, 3] - y, lo[o + 1], hi[o + 1]) * inv_scale[o + 1]
        if nfeat == 4:
            g = last_gate
            for i in range(k, nseg):
                if seg[i, 4] > 0.5:
                    g = i  # the gate in force at xp, or the next gate ahead of it
                    break
            out[o + 2] = _clip(seg[g, 2] - y, lo[o + 2], hi[o + 2]) * inv_scale[o + 2]
            out[o + 3] = _clip(seg[g, 3] - y, lo[o + 3], hi[o + 3]) * inv_scale[o + 3]
    if privileged:
        o = N_SENSOR + nfeat * n
        vals = (st[layout.S_PHI], st[layout.S_PHI_DOT], st[layout.S_VY], st[layout.S_MPHI],
                st[layout.S_D], pr[layout.P_FREEPLAY], pr[layout.P_MK], pr[layout.P_MS],
                1.0 if st[layout.S_PHI_DOT] == 0.0 else 0.0)
        for i in range(N_PRIVILEGED):
            out[o + i] = _clip(vals[i], lo[o + i], hi[o + i]) * inv_scale[o + i]


@njit(**_JIT)
def _info_row(st, w, tn, out):
    """The state part of the info (INFO_STATE_KEYS, the paper's exact Jw terms) and the
    failure code into ``out``. ``jw``: the criterion so far while the episode runs, then Jw:
    exact when the episode ended in success, inf otherwise (the paper's convention)."""
    t0 = w[0] / tn * st[layout.S_INT_PSIDOT2]
    t1 = w[1] * st[layout.S_KMAX2]
    t2 = w[2] * st[layout.S_AYMAX] * st[layout.S_AYMAX]
    total = t0 + t1 + t2
    out[O_INFO] = total
    out[O_INFO + 1] = t0
    out[O_INFO + 2] = t1
    out[O_INFO + 3] = t2
    out[O_INFO + 4] = st[layout.S_D]
    out[O_INFO + 5] = st[layout.S_AY]
    out[O_INFO + 6] = st[layout.S_PROGRESS]
    out[O_INFO + 7] = st[layout.S_T]
    out[O_INFO + 10] = st[layout.S_DGATE_MIN]
    out[O_INFO + 11] = st[layout.S_AYMAX]
    code = st[layout.S_FAIL]
    if st[layout.S_DONE] == 0.0 or code == layout.FAIL_NONE:
        out[O_INFO + 8] = total
    else:
        out[O_INFO + 8] = np.inf
    out[O_FAIL] = code


@njit(**_JIT)
def _rewarded_terms(st, w, tn, C):
    """The three terms of the criterion the reward pays: exact, or with kappa^2 capped at
    ``C_KCAP2`` and a_ymax at ``C_AYCAP`` (both inf in the paper mode: min(x, inf) == x)."""
    ay = min(st[layout.S_AYMAX], C[C_AYCAP])
    return (w[0] / tn * st[layout.S_INT_PSIDOT2], w[1] * min(st[layout.S_KMAX2], C[C_KCAP2]),
            w[2] * ay * ay)


@njit(**_JIT)
def observe_reset(S, P, SEG, NSEG, W, TN, rows, preview, C, bounds, inv_scale, TERMS, PEN,
                  OBS, OUT):
    """After a reset of the rows where ``rows`` is True: TERMS <- 0, OUT's reward / flags <- 0,
    OUT's info part and the observations OBS (B, obs_dim) float32."""
    privileged = C[C_PRIVILEGED] != 0.0
    nfeat = int(C[C_NFEAT])
    for b in range(S.shape[0]):
        if rows[b]:
            TERMS[b, :] = 0.0
            PEN[b] = S[b, layout.S_PEN_D] + S[b, layout.S_PEN_AY]
            OUT[b, :] = 0.0
            _info_row(S[b], W[b], TN[b], OUT[b])
            observe_row(S[b], P[b], SEG[b], NSEG[b], preview, nfeat, privileged, bounds,
                        inv_scale, OBS[b])


@njit(**_JIT)
def post_row(b, S, P, SEG, NSEG, W, TN, ACTIVE, TERMS, PEN, preview, C, bounds, inv_scale, OBS,
             OUT):
    """``post_step`` for row b."""
    pen_base = C[C_PEN_BOUND] + C[C_PEN_BASE]
    pen_extra = C[C_PEN_EXTRA]
    privileged = C[C_PRIVILEGED] != 0.0
    nfeat = int(C[C_NFEAT])
    st = S[b]
    j_prev = TERMS[b, 0] + TERMS[b, 1] + TERMS[b, 2]
    t0, t1, t2 = _rewarded_terms(st, W[b], TN[b], C)
    done = st[layout.S_DONE] != 0.0
    code = int(st[layout.S_FAIL])
    r = 0.0
    if ACTIVE[b]:
        if done and code != layout.FAIL_NONE and code != layout.FAIL_TIME_LIMIT:
            pen = pen_base + pen_extra * (1.0 - st[layout.S_PROGRESS])
            if C[C_LOG] != 0.0:  # the criterion without this step's precision increment
                r = -(math.log1p(t0 + TERMS[b, 1] + t2) - math.log1p(j_prev)) - pen
            else:
                r = -((t0 - TERMS[b, 0]) + (t2 - TERMS[b, 2])) - pen
        elif C[C_LOG] != 0.0:
            r = -(math.log1p(t0 + t1 + t2) - math.log1p(j_prev))
        else:
            r = -((t0 + t1 + t2) - j_prev)
    OUT[b, O_REWARD] = r
    OUT[b, O_TERMINATED] = 1.0 if done and code != layout.FAIL_TIME_LIMIT else 0.0
    OUT[b, O_TRUNCATED] = 1.0 if done and code == layout.FAIL_TIME_LIMIT else 0.0
    TERMS[b, 0] = t0
    TERMS[b, 1] = t1
    TERMS[b, 2] = t2
    _info_row(st, W[b], TN[b], OUT[b])
    pen = st[layout.S_PEN_D] + st[layout.S_PEN_AY]
    OUT[b, O_INFO + 9] = pen - PEN[b] if ACTIVE[b] else 0.0
    PEN[b] = pen
    observe_row(st, P[b], SEG[b], NSEG[b], preview, nfeat, privileged, bounds, inv_scale, OBS[b])


@njit(**_JIT)
def post_step(S, P, SEG, NSEG, W, TN, ACTIVE, TERMS, PEN, preview, C, bounds, inv_scale, OBS,
              OUT):
    """After the kernel step: Jw terms, reward, episode-end flags and observation per row.

    ``W`` (B, 3) weights, ``TN`` (B,) nominal times T [s]. Reward: ``-(J_k - J_{k-1})`` with
    ``J = sum(TERMS)`` the rewarded criterion (``_rewarded_terms``; with ``C_LOG``: ``-(log(1 +
    J_k) - log(1 + J_{k-1}))``); on the step that ends in a violation (boundary, a_y, heading)
    the precision increment is replaced by the penalty
    ``pen_bound + pen_base + pen_extra * (1 - progress)``. Rows not ACTIVE (already done
    before the step) get reward 0. ``PEN`` (B,) holds each row's violation measure after the
    previous step (integral of boundary penetration [m s] plus of the a_y excess [m/s]); the
    info's ``cost`` is its increment over this step.
    """
    for b in range(S.shape[0]):
        post_row(b, S, P, SEG, NSEG, W, TN, ACTIVE, TERMS, PEN, preview, C, bounds, inv_scale,
                 OBS, OUT)


@njit(parallel=True, **_JIT)
def post_step_parallel(S, P, SEG, NSEG, W, TN, ACTIVE, TERMS, PEN, preview, C, bounds,
                       inv_scale, OBS, OUT):
    """``post_step`` with the rows spread over the cores (the rows are independent)."""
    for b in prange(S.shape[0]):
        post_row(b, S, P, SEG, NSEG, W, TN, ACTIVE, TERMS, PEN, preview, C, bounds, inv_scale,
                 OBS, OUT)


# One compiled call per env step of the single env: actions -> row kernel -> reward, flags,
# info, observation. A batch of lanes.MIN_LANES rows or more takes three calls instead
# (``core.LaneChangeCore.step``): one function holding the lanes kernel as well compiled three
# times as long as the lanes kernel alone (from an empty cache), which KernelBatch compiles
# anyway; and a cached function calling numba's parallel=True kernel segfaulted when loaded
# from the cache (numba 0.68).
@njit(**_JIT)
def env_step_rows(S, P, SEG, NSEG, a, C, SCALE, RESIDUAL, ACTIVE, U, n_sub, dt, REC, W, TN, TERMS,
                  PEN, preview, bounds, inv_scale, OBS, OUT):
    """``actions_to_inputs``, ``kernel.run_serial`` and ``post_step`` in one call, for a batch
    below ``lanes.MIN_LANES`` rows (the single env): the same numbers as the lanes kernel
    (``run_lanes_serial`` runs such a batch row by row), and its first compile leaves the
    lanes' loops out. Returns the index of the first non-finite action (nothing is stepped
    then), or -1."""
    bad = actions_to_inputs(S, a, C, SCALE, RESIDUAL, ACTIVE, U)
    if bad >= 0:
        return bad
    kernel.run_serial(S, P, SEG, NSEG, U, n_sub, dt, REC, False)
    post_step(S, P, SEG, NSEG, W, TN, ACTIVE, TERMS, PEN, preview, C, bounds, inv_scale, OBS,
              OUT)
    return -1
