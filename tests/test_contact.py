"""The boundary distance: the body rectangle against each segment's edges and cones (issue 11),
checked against hand geometry and against the brute-force outline in ``cone_geometry``."""

import numpy as np
import pytest
from cone_geometry import cone_positions, deepest_cone, signed_distance

import steer_env as se
from baselines.sinusoid import TwoPulse
from steer_env.physics import contact
from steer_env.tracks import get_track

HALF_LEN, HALF_W = 2.3, 0.9
GATE = np.array([[10.0, 20.0, -1.0, 1.0, 1.0]])  # one gate: cones at x = 10, 20, y = -1, 1


def static(x, y, yaw, seg=GATE, half_len=HALF_LEN, half_w=HALF_W):
    """The kernel's (d_all, d_gate) of a pose that did not move in the substep."""
    c, s = np.cos(yaw), np.sin(yaw)
    return contact.boundary_distance(x, y, c, s, x, y, c, s, half_len, half_w, seg, len(seg))[:2]


def test_yawed_body_in_a_gate_gives_the_corner_clearance():
    """Yawed body well inside a gate: a corner, not the CG, sets d (10 deg, by hand)."""
    seg = se.tracks.iso3888_2().segments_array
    yaw = np.deg2rad(10.0)
    d_all, d_gate = static(6.0, 0.0, yaw, seg)
    top = 2.3 * np.sin(yaw) + 0.9 * np.cos(yaw)  # the front-left corner is the highest point
    assert d_gate == pytest.approx(min(1.115 - top, top - 1.115 + 2 * 1.115))
    assert d_all == d_gate


@pytest.mark.parametrize("yaw_deg", [-8.0, 0.0, 5.0])
def test_a_constant_yaw_pass_through_a_gate_gives_its_clearance(yaw_deg):
    """Crabbing through a 3 m gate at constant yaw, the highest corner 0.2 m below its left
    edge: the least d over the pass is that clearance. Neither cone, passed by a corner on
    the way in or by a side on the way out, comes nearer."""
    wide = np.array([[10.0, 20.0, -1.5, 1.5, 1.0]])
    yaw = np.deg2rad(yaw_deg)
    top = HALF_LEN * abs(np.sin(yaw)) + HALF_W * np.cos(yaw)
    y = 1.5 - 0.2 - top
    xs = np.arange(0.0, 30.0, 0.005)
    d_gate = np.array([static(x, y, yaw, wide)[1] for x in xs])
    assert np.min(d_gate) == pytest.approx(0.2, abs=1e-12)
    front = xs + HALF_LEN * np.cos(yaw) + HALF_W * abs(np.sin(yaw))
    assert np.all(np.isinf(d_gate[front < 10.0 - contact.CONE_RANGE_M]))  # the cones out of range
    rear = xs - (front - xs)
    reach = contact.CONE_RANGE_M
    near = (front > 10.0 - reach + 1e-9) & (rear < 20.0 + reach - 1e-9)
    assert np.all(np.isfinite(d_gate[near]))


def test_a_side_over_the_entry_cone_is_a_violation():
    """Entering a 2.8 m gate (ISO 3888-2's offset lane) nose down by 13 deg, front corners
    inside, rear corners not yet bounded: the left side passes 2 cm over the gate's first
    cone. Every corner in the gate is clear of its edges (what the corner-only check saw),
    yet the body is 2 cm across."""
    lane = np.array([[10.0, 20.0, -1.8, 1.0, 1.0]])
    yaw = np.deg2rad(-13.0)
    c, s = np.cos(yaw), np.sin(yaw)
    # put the left side's point above x = 10 at y = 1.02: the side runs along (c, s)
    x_fl = 12.0
    y_fl = 1.02 + (x_fl - 10.0) * s / c
    x = x_fl - (HALF_LEN * c - HALF_W * s)
    y = y_fl - (HALF_LEN * s + HALF_W * c)
    corners = [contact._corner(x, y, c, s, k, HALF_LEN, HALF_W) for k in range(4)]
    in_gate = [(cx, cy) for cx, cy in corners if 10.0 <= cx <= 20.0]
    assert len(in_gate) == 2 and all(-1.8 < cy < 1.0 for _, cy in in_gate)
    d_all, d_gate = static(x, y, yaw, lane)
    assert d_all == pytest.approx(-0.02, abs=1e-12) and d_gate == d_all
    assert signed_distance(x, y, yaw, lane, HALF_LEN, HALF_W, contact.CONE_RANGE_M)[0] == (
        pytest.approx(-0.02, abs=1e-3))


def test_gate_entry_is_taken_at_the_crossing_point():
    """A corner that enters a gate during a substep is checked where it crosses the gate's
    start, not only at the next sample."""
    seg = np.array([[10.0, 20.0, -1.0, 1.0, 1.0]])
    # body moving diagonally: front corners go from x = 9.9 to 10.1, y from 0.6 to 0.8
    half_len, half_w = 2.0, 0.1
    xp, yp, x, y = 7.9, 0.6, 8.1, 0.8
    _, d_gate, _ = contact.boundary_distance(x, y, 1.0, 0.0, xp, yp, 1.0, 0.0, half_len, half_w,
                                           seg, 1)
    # at the crossing the front-left corner is at y = 0.7 + 0.1: d = 1.0 - 0.8 = 0.2
    # (at the sample it is at 0.9: d = 0.1, the smaller one)
    assert d_gate == pytest.approx(0.1)
    _, d_gate, _ = contact.boundary_distance(xp, yp, 1.0, 0.0, x, y, 1.0, 0.0, half_len, half_w,
                                           seg, 1)
    # moving back out: the exit crossing (0.2) and no sample inside
    assert d_gate == pytest.approx(0.2)


def test_a_contact_between_two_samples_is_found():
    """A corner sweeps over the gate's first cone within one substep (moving right and
    across fast): clear of every bound at both samples, across the edge in between."""
    prev_corner, corner = (9.998, 1.008), (10.008, 0.992)  # the front-left corner, yaw 0

    def pose(p):
        return p[0] - HALF_LEN, p[1] - HALF_W

    (xp, yp), (x, y) = pose(prev_corner), pose(corner)
    assert static(xp, yp, 0.0)[0] > 0.0 and static(x, y, 0.0)[0] > 0.0
    d_all, _, _ = contact.boundary_distance(x, y, 1.0, 0.0, xp, yp, 1.0, 0.0, HALF_LEN, HALF_W,
                                            GATE, 1)
    # it crosses x = 10 a fifth of the way along, at y = 1.008 - 0.2 * 0.016
    assert d_all == pytest.approx(1.0 - 1.0048, abs=1e-12)
    lam = 0.2
    mid = signed_distance(xp + lam * (x - xp), yp + lam * (y - yp), 0.0, GATE, HALF_LEN,
                          HALF_W, contact.CONE_RANGE_M)[0]
    assert mid < 0.0


def test_the_distance_matches_a_brute_force_outline():
    """Random poses on every track: the kernel's d_all and d_gate equal the brute-force
    distance of the sampled body outline (to its 2 mm sampling)."""
    rng = np.random.default_rng(0)
    for name in ("iso3888-1", "iso3888-2", "overtaking"):
        seg = get_track(name).segments_array
        ends = np.concatenate([seg[:, 0], seg[:, 1]])
        for _ in range(150):
            # near a segment end half of the time, where the cones matter
            x = rng.choice(ends) + rng.uniform(-4.0, 4.0) if rng.random() < 0.5 else (
                rng.uniform(-5.0, seg[-1, 1] + 5.0))
            y, yaw = rng.uniform(-3.0, 6.0), rng.uniform(-0.4, 0.4)
            got = static(x, y, yaw, seg)
            ref = signed_distance(x, y, yaw, seg, HALF_LEN, HALF_W, contact.CONE_RANGE_M)
            for g, r in zip(got, ref, strict=True):
                assert (np.isinf(g) and np.isinf(r)) or abs(g - r) < 2.5e-3, (name, x, y, yaw)


def test_the_fast_path_equals_the_full_distance():
    """boundary_distance's shortcut (body well inside one segment) agrees with the full one."""
    rng = np.random.default_rng(0)
    for name in ("iso3888-1", "iso3888-2", "overtaking"):
        seg = get_track(name).segments_array
        for _ in range(3000):
            x = rng.uniform(-5, seg[-1, 1] + 5)
            y = rng.uniform(-3, 6)
            yaw = rng.uniform(-0.4, 0.4)
            dx, dyaw = rng.uniform(0.005, 0.04), rng.uniform(-1e-3, 1e-3)
            args = (x, y, np.cos(yaw), np.sin(yaw), x - dx, y - 0.01, np.cos(yaw - dyaw),
                    np.sin(yaw - dyaw), HALF_LEN, HALF_W, seg, seg.shape[0])
            fast = contact.boundary_distance(*args)
            full = contact.boundary_distance_full(*args)
            np.testing.assert_allclose(fast, full, rtol=0, atol=1e-12)


def test_a_substep_misses_no_contact_of_its_straight_motion():
    """Random substeps near segment ends: the kernel's d lies between the brute-force minimum
    over the straight motion from the previous pose (21 poses along it) and the current
    pose's own d; and it or the previous pose's d (checked at its own substep) is <= 0
    whenever the body touches a bound anywhere along the motion."""
    rng = np.random.default_rng(1)
    lam = np.linspace(0.0, 1.0, 21)
    touched = 0
    for name in ("iso3888-2", "overtaking"):
        seg = get_track(name).segments_array
        ends = np.concatenate([seg[:, 0], seg[:, 1]])
        for _ in range(150):
            x = rng.choice(ends) + rng.uniform(-3.0, 3.0)
            yaw = rng.uniform(-0.3, 0.3)
            # the body's top or bottom near an edge of the segment in force at x
            j = min(np.searchsorted(seg[:, 1], x), len(seg) - 1)
            top = HALF_LEN * abs(np.sin(yaw)) + HALF_W * np.cos(yaw)
            y = (seg[j, 3] - top if rng.random() < 0.5 else seg[j, 2] + top) + rng.uniform(
                -0.03, 0.03)
            dx, dy, dyaw = rng.uniform(0.0, 0.03), rng.uniform(-0.02, 0.02), 0.0
            xp, yp, yawp = x - dx, y - dy, yaw - dyaw
            d_sw = contact.boundary_distance(x, y, np.cos(yaw), np.sin(yaw), xp, yp, np.cos(yawp),
                                             np.sin(yawp), HALF_LEN, HALF_W, seg, len(seg))[0]
            along = min(signed_distance(xp + t * dx, yp + t * dy, yaw, seg, HALF_LEN, HALF_W,
                                        contact.CONE_RANGE_M, spacing_m=0.004)[0] for t in lam)
            assert d_sw <= static(x, y, yaw, seg)[0] + 1e-12
            # 4 mm outline sampling, and the 20 intervals along the motion
            assert d_sw >= along - 6e-3, (name, x, y, yaw, d_sw, along)
            if along < -6e-3:
                # the previous pose was checked at its own substep
                touched += 1
                assert min(d_sw, static(xp, yp, yawp, seg)[0]) <= 0.0, (name, x, y, yaw)
    assert touched > 20  # the cases do probe contacts


def test_no_run_reported_feasible_has_a_cone_inside_the_body():
    """Issue 11's case: the nominal optimum of the avoiding manoeuvre (Fig. 12 model No 1) on
    freeplay 0.05 rad. Its right side overlapped gate 2's first cone by about 1 cm while every
    corner stayed inside: it is a boundary violation now. And over the 3x3 grid, a run the
    kernel calls feasible has every cone (sampled every 0.25 m on each gate edge) clear of
    the body at every recorded substep."""
    sig = TwoPulse(0.45378, 1.88861, 0.41504, 2.45497, 1.52468, 0.37939)
    track = get_track("iso3888-2")
    cones = cone_positions(track)
    r = se.simulate(sig, track=track, steering=se.SteeringParams(freeplay_rad=0.05),
                    signal_dt=1e-3)
    assert not r.feasible and r.failure == "boundary"
    assert deepest_cone(r.x, r.y, r.yaw, cones, HALF_LEN, HALF_W) > 0.005
    feasible = 0
    for freeplay in (0.0, 0.05, 0.1):
        for friction in (0.0, 4.05, 8.1):
            sp = se.SteeringParams(freeplay_rad=freeplay, friction_nm=friction)
            run = se.simulate(sig, track=track, steering=sp, signal_dt=1e-3)
            if run.feasible:
                feasible += 1
                assert deepest_cone(run.x, run.y, run.yaw, cones, HALF_LEN, HALF_W) < 0.0
    assert feasible == 3  # the frictions at zero freeplay
