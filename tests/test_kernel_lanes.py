"""The lanes kernel (``lanes``) against the row kernel (``kernel.run_row``): bitwise the
same rows whatever the mix of models, modes, tracks and block fill; and maths's functions
against numpy."""

import numpy as np
import pytest
from numba import njit

import steer_env as se
from steer_env.batch import KernelBatch, RunSpec
from steer_env.params import VEHICLES
from steer_env.physics import contact, kernel, lanes, lanes_contact, layout, maths
from steer_env.tracks import get_track


def _mixed_specs(n, seed=0):
    """Kinematic and torque excitation, Magic Formula (with and without curvature) and linear
    tyres, Coulomb and Stribeck friction, both vehicle models, every track and open ground,
    stopping or not."""
    rng = np.random.default_rng(seed)
    tracks = [get_track(name) for name in ("iso3888-2", "iso3888-1", "overtaking")]
    specs = []
    for i in range(n):
        steering = se.SteeringParams(freeplay_rad=rng.uniform(0, 0.1),
                                     friction_nm=rng.uniform(0, 8.1),
                                     stribeck_velocity_rad_s=0.5 if i % 11 == 5 else 0.0)
        vehicle = VEHICLES["twin_track" if i % 13 == 7 else "single_track"]
        if i % 7 == 3:
            vehicle = vehicle.replace(tyre="linear")
        if i % 9 == 4:
            vehicle = vehicle.replace(curvature_factor=-0.8)
        torque = i % 5 == 2
        track = None if i % 17 == 9 else tracks[i % 3]
        specs.append(RunSpec(steering=steering, vehicle=vehicle, track=track,
                             speed_kmh=rng.uniform(35, 70) if track is not tracks[2] else 80.0,
                             excitation="torque" if torque else "angle",
                             psi_max_rad=6.0 if torque else np.inf,
                             duration_s=4.0 if track is None else None,
                             stop_on_violation=bool(i % 2)))
    return specs


def _default_specs(n, seed=0):
    """The default models only (angle excitation, Magic Formula without curvature, Coulomb
    friction), whose blocks run the lanes' reduced loops."""
    rng = np.random.default_rng(seed)
    tracks = [get_track(name) for name in ("iso3888-2", "iso3888-1", "overtaking")]
    return [RunSpec(steering=se.SteeringParams(freeplay_rad=rng.uniform(0, 0.1),
                                               friction_nm=rng.uniform(0, 8.1)),
                    track=tracks[i % 3], speed_kmh=rng.uniform(35, 80),
                    stop_on_violation=bool(i % 2))
            for i in range(n)]


SPECS = {"mixed": _mixed_specs, "default": _default_specs}


def _inputs(specs, k, seed=1):
    rng = np.random.default_rng(seed)
    t = np.arange(1, k + 1) * 0.05
    u = np.empty((len(specs), k))
    for i, s in enumerate(specs):
        amp = rng.uniform(0.8, 1.8)
        if s.excitation == "torque":
            u[i] = 3.0 * amp * np.sin(np.pi * t)
        else:
            u[i] = amp * np.where(t < 2.0, np.sin(np.pi * t), -0.7 * np.sin(np.pi * (t - 2.0)))
    return u


def _run(run, specs, u, n_sub=50, pieces=1):
    batch = KernelBatch(specs)
    rec = np.zeros((len(specs), u.shape[1] + 1, layout.NREC))
    step = u.shape[1] // pieces
    for j in range(pieces):
        part = np.ascontiguousarray(u[:, j * step:(j + 1) * step])
        r = np.zeros((len(specs), part.shape[1] + 1, layout.NREC))
        run(batch.S, batch.P, batch.SEG, batch.NSEG, part, n_sub, 1e-3, r, True)
        rec[:, j * step:(j + 1) * step + 1] = r
    return batch.S, rec


@pytest.mark.parametrize("kind", list(SPECS))
@pytest.mark.parametrize("n", [1, 3, lanes.MIN_LANES, lanes.LANES + 5, 3 * lanes.LANES])
def test_lanes_equal_rows_bitwise(n, kind):
    specs = SPECS[kind](n)
    u = _inputs(specs, 140)
    s_rows, rec_rows = _run(kernel.run_serial, specs, u)
    for run in (lanes.run_lanes_serial, lanes.run_lanes_parallel):
        s, rec = _run(run, specs, u)
        np.testing.assert_array_equal(s, s_rows)
        np.testing.assert_array_equal(rec, rec_rows)


def test_lanes_in_pieces_and_with_ended_rows_equal_rows():
    """Control steps one call at a time (as the envs call it), rows ending at different
    times inside a block, later calls skipping the ended rows."""
    specs = _mixed_specs(lanes.LANES, seed=4) + _default_specs(lanes.LANES, seed=4)
    u = _inputs(specs, 120, seed=5)
    s_rows, rec_rows = _run(kernel.run_serial, specs, u)
    s, rec = _run(lanes.run_lanes_serial, specs, u, pieces=120)
    ended = s_rows[:, layout.S_DONE] != 0.0
    assert ended.any() and not ended.all()
    assert len(np.unique(s_rows[ended, layout.S_NSUB])) > 3  # rows ended at several times
    np.testing.assert_array_equal(s, s_rows)
    np.testing.assert_array_equal(rec, rec_rows)


def test_most_rows_of_a_batch_run_in_lanes():
    specs = _mixed_specs(64)
    in_lanes, single = lanes._split(KernelBatch(specs).P, 64)
    assert len(in_lanes) + len(single) == 64 and len(in_lanes) > 48
    assert sorted(np.concatenate([in_lanes, single]).tolist()) == list(range(64))


@njit(error_model="numpy")
def _contact_in_lanes(poses, seg, half_len, half_w, d_out, full_out):
    """``one_segment_contact`` on one pose (x, y, yaw, xp, yp, yaw_p) per lane, every lane
    marked for the exact contact with its cursor and x-extent set as phase 2a would."""
    for j0 in range(0, poses.shape[0], lanes.LANES):
        nl = min(lanes.LANES, poses.shape[0] - j0)
        L = np.zeros((layout.NS, lanes.LANES))
        Q = np.zeros((layout.NP, lanes.LANES))
        X = np.zeros((lanes_contact.NX, lanes.LANES))
        for ln in range(nl):
            x, y, yaw, xp, yp, yaw_p = poses[j0 + ln]
            c, s, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(yaw_p), np.sin(yaw_p)
            L[layout.S_X, ln], L[layout.S_Y, ln] = x, y
            L[layout.S_COS, ln], L[layout.S_SIN, ln] = c, s
            X[lanes_contact.X_XP, ln], X[lanes_contact.X_YP, ln] = xp, yp
            X[lanes_contact.X_CP, ln], X[lanes_contact.X_SP, ln] = cp, sp
            Q[layout.P_HALF_LEN, ln] = half_len
            Q[layout.P_HALF_W, ln] = half_w
            ext = half_len * abs(c) + half_w * abs(s)
            ext_p = half_len * abs(cp) + half_w * abs(sp)
            lo = min(x - ext, xp - ext_p)
            # the body's x-extent over the substep, as phase 2a leaves it
            X[lanes_contact.X_LO, ln] = lo
            X[lanes_contact.X_HI, ln] = max(x + ext, xp + ext_p)
            X[lanes_contact.X_FULL, ln] = 1.0
            X[lanes_contact.X_D_ALL, ln] = -7.0  # what the lanes it leaves must keep
            X[lanes_contact.X_D_GATE, ln] = -7.0
            lanes_contact.cursor(seg, seg.shape[0], lo, X, ln)
        lanes_contact.one_segment_contact(L, Q, X, nl)
        for ln in range(nl):
            d_out[j0 + ln, 0] = X[lanes_contact.X_D_ALL, ln]
            d_out[j0 + ln, 1] = X[lanes_contact.X_D_GATE, ln]
            full_out[j0 + ln] = X[lanes_contact.X_FULL, ln]


@pytest.mark.parametrize("name", ["iso3888-2", "iso3888-1", "overtaking"])
def test_one_segment_contact_in_lanes_is_the_full_contact_bitwise(name):
    """Poses near every segment end (straddling it, approaching, leaving, touching or not):
    where the lanes' select form takes a lane it gives ``boundary_distance_full``'s bits,
    and on ISO 3888-2 it takes nearly all; the others are left to the scalar path untouched."""
    half_len, half_w = 2.3, 0.9
    seg = get_track(name).segments_array
    rng = np.random.default_rng(7)
    n = 4000
    ends = np.concatenate([seg[:, 0], seg[:, 1]])
    x = rng.choice(ends, n) + rng.uniform(-4.0, 4.0, n)
    j = np.minimum(np.searchsorted(seg[:, 1], x), len(seg) - 1)
    yaw = rng.uniform(-0.3, 0.3, n)
    top = half_len * np.abs(np.sin(yaw)) + half_w * np.cos(yaw)
    y = np.where(rng.random(n) < 0.5, seg[j, 3] - top, seg[j, 2] + top) + rng.uniform(-0.3, 0.3,
                                                                                        n)
    dx = rng.uniform(0.0, 0.03, n)
    dx[::50] = 0.0  # resting bodies
    poses = np.column_stack([x, y, yaw, x - dx, y - rng.uniform(-0.02, 0.02, n),
                             yaw - rng.uniform(-1e-3, 1e-3, n)])
    d = np.empty((n, 2))
    full = np.empty(n)
    _contact_in_lanes(poses, seg, half_len, half_w, d, full)
    taken = full == 0.0
    # ISO 3888-2's gates are apart; ISO 3888-1 and the overtaking have adjacent segments
    assert taken.mean() > {"iso3888-2": 0.85, "iso3888-1": 0.6, "overtaking": 0.2}[name]
    assert not taken.all()
    assert np.all(d[~taken] == -7.0)
    ref = np.array([contact.boundary_distance_full(p[0], p[1], np.cos(p[2]), np.sin(p[2]), p[3],
                                                   p[4], np.cos(p[5]), np.sin(p[5]), half_len,
                                                   half_w, seg, seg.shape[0])[:2]
                    for p in poses[taken]])
    np.testing.assert_array_equal(d[taken], ref)
    assert (ref[:, 0] <= 0.0).any() and (ref[:, 0] > 0.0).any()


# --- maths ---------------------------------------------------------------------------------

def _vectorised(fn):
    @njit(error_model="numpy")
    def apply(x, out):
        for i in range(x.shape[0]):
            out[i] = fn(x[i])
    return apply


_X = np.concatenate([
    np.random.default_rng(0).uniform(-10, 10, 200_000),
    np.random.default_rng(1).normal(0, 0.1, 200_000),
    np.random.default_rng(2).uniform(-1e4, 1e4, 100_000),
    np.logspace(-300, 300, 2_000), -np.logspace(-300, 300, 2_000),
    [0.0, 0.66, 2.414213562373095, np.pi / 4, np.pi / 2, np.pi],
])


@pytest.mark.parametrize(("rows", "in_lanes", "ref", "max_ulp"), [
    (maths.atan, maths.atan_lanes, np.arctan, 1.0),
    (maths.sin, maths.sin_lanes, np.sin, 2.0),
    (maths.cos, maths.cos_lanes, np.cos, 2.0),
])
def test_kernel_math_against_numpy_and_its_two_forms_bitwise(rows, in_lanes, ref, max_ulp):
    a = np.empty_like(_X)
    b = np.empty_like(_X)
    _vectorised(rows)(_X, a)
    _vectorised(in_lanes)(_X, b)
    np.testing.assert_array_equal(a.view(np.int64), b.view(np.int64))
    m = np.abs(_X) <= 1e4
    want = ref(_X[m])
    # near the zeros of sin and cos (x close to k pi/2) the three-part reduction leaves an
    # absolute error of ~1e-31, many ulp of a result that small
    err = np.abs(a[m] - want)
    assert np.all(err <= max_ulp * np.spacing(np.abs(want)) + 1e-30)
    assert np.mean(err <= max_ulp * np.spacing(np.abs(want))) > 0.9999


@pytest.mark.parametrize("fn", [maths.atan, maths.atan_lanes, maths.sin, maths.sin_lanes, maths.cos,
                                maths.cos_lanes])
def test_kernel_math_special_values(fn):
    x = np.array([np.nan, np.inf, -np.inf, 1e16, -1e300])
    out = np.empty_like(x)
    _vectorised(fn)(x, out)
    assert np.isnan(out[0])
    if fn in (maths.atan, maths.atan_lanes):
        np.testing.assert_array_equal(out[1:], [np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2])
    else:  # beyond 1e15 rad the reduction has no digits left: NaN, not a wrong number
        assert np.isnan(out[1:]).all()


def test_minimum_and_maximum_are_pythons():
    for a, b in ((1.0, 2.0), (2.0, 1.0), (np.nan, 1.0), (1.0, np.nan), (-0.0, 0.0)):
        assert repr(maths.minimum(a, b)) == repr(min(a, b))
        assert repr(maths.maximum(a, b)) == repr(max(a, b))
