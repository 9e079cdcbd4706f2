"""Vehicle model against analytic limits, and the steering-vehicle coupling."""

import numpy as np
import pytest

import steer_env as se


@pytest.mark.parametrize("speed_kmh", [40.0, 80.0, 120.0])
def test_linear_limit_yaw_rate_gain(speed_kmh):
    """No freeplay/friction/trail, linear tyres: r/phi -> V / (L + K_us V^2) within 1 %."""
    veh = se.VehicleParams(tyre="linear", trail_m=0.0)
    psi_ss = 0.02
    r = se.simulate(lambda t: psi_ss * np.minimum(np.asarray(t) / 0.5, 1.0), track=None,
                    speed_kmh=speed_kmh, vehicle=veh, duration_s=8.0)
    p = se.SteeringParams().gear_ratio
    assert r.phi[-1] == pytest.approx(psi_ss / p, rel=1e-6)  # no trail: gear at rest
    gain = r.yaw_rate[-1] / r.phi[-1]
    assert gain == pytest.approx(veh.yaw_rate_gain(speed_kmh / 3.6), rel=0.01)
    # steady state reached: a_y = V r
    assert r.a_y[-1] == pytest.approx(speed_kmh / 3.6 * r.yaw_rate[-1], rel=1e-3)


def test_aligning_moment_opens_the_gear_by_trail_force_over_stiffness():
    """Steady cornering: p K luz(psi - p phi, e0) balances trail * F_yf (wheel side)."""
    sp = se.SteeringParams(freeplay_rad=0.03)
    veh = se.VehicleParams(tyre="linear", trail_m=0.05)
    speed = 60.0 / 3.6
    r = se.simulate(lambda t: 0.5 * np.minimum(np.asarray(t) / 0.5, 1.0), track=None,
                    speed_kmh=60.0, steering=sp, vehicle=veh, duration_s=8.0)
    # front axle force from the steady balances lf Ff cos(phi) = lr Fr, Ff cos(phi) + Fr = m a_y
    ff = veh.mass_kg * r.a_y[-1] * veh.l_rear_m / (veh.wheelbase_m * np.cos(r.phi[-1]))
    gap = r.psi[-1] - sp.gear_ratio * r.phi[-1]
    expected = sp.freeplay_rad + veh.trail_m * ff / (sp.gear_ratio * sp.stiffness_nm_per_rad)
    assert gap == pytest.approx(expected, rel=1e-3)
    assert r.m_phi[-1] == pytest.approx(-veh.trail_m * ff, rel=1e-3)
    assert speed * r.yaw_rate[-1] == pytest.approx(r.a_y[-1], rel=1e-3)


def test_torque_excitation_steady_state():
    """Driver torque M_d held: the gear carries M_d and the aligning moment p*M_d."""
    sp = se.SteeringParams(freeplay_rad=0.02)
    md = 3.0
    r = se.simulate(lambda t: md * np.ones_like(np.asarray(t)), track=None, speed_kmh=60.0,
                    steering=sp, excitation="torque", duration_s=10.0)
    k, p = sp.stiffness_nm_per_rad, sp.gear_ratio
    assert k * se.luz(r.psi[-1] - p * r.phi[-1], sp.freeplay_rad) == pytest.approx(md, rel=1e-4)
    assert -r.m_phi[-1] == pytest.approx(p * md, rel=1e-4)
    assert np.all(r.m_d[1:] == md)


def test_free_steering_wheel_in_torque_mode_returns_to_centre():
    """Torque pulse, then hands off: the aligning moment brings the wheels back (no friction)."""
    r = se.simulate(lambda t: np.where(np.asarray(t) < 1.0, 3.0, 0.0), track=None,
                    speed_kmh=60.0, excitation="torque", duration_s=12.0)
    assert abs(r.phi[-1]) < 0.02 * np.max(np.abs(r.phi))
    assert np.all(np.isfinite(r.psi))


def test_static_friction_leaves_a_residual_angle():
    """DESIGN.md 2.2: with static friction and no centring torque the wheels can stick off-centre
    after the steering wheel returns to zero; a self-centring torque removes it."""
    sig = lambda t: 1.0 * np.sin(np.pi * np.clip(np.asarray(t), 0, 1.0))  # noqa: E731
    stuck = se.simulate(sig, track=None, speed_kmh=40.0, duration_s=4.0,
                        steering=se.SteeringParams(freeplay_rad=0.05, friction_nm=8.1),
                        vehicle=se.VehicleParams(trail_m=0.0))
    assert stuck.phi_dot[-1] == 0.0 and stuck.phi[-1] != 0.0
    assert abs(stuck.phi[-1]) <= (0.05 + 8.1 / (18 * 115)) / 18 + 1e-12
    centred = se.simulate(sig, track=None, speed_kmh=40.0, duration_s=4.0,
                          steering=se.SteeringParams(centring_stiffness_nm_per_rad=2000.0),
                          vehicle=se.VehicleParams(trail_m=0.0))
    assert abs(centred.phi[-1]) < 1e-6


@pytest.mark.parametrize("freeplay, friction, trail", [(0.05, 8.1, 0.04), (0.0, 8.1, 0.04),
                                                       (0.1, 4.05, 0.04), (0.05, 8.1, 0.0)])
def test_no_chatter_with_the_aligning_moment(freeplay, friction, trail):
    """Full model, sine steer: one stick phase at the start and one per reversal of psi,
    none of them a single substep long."""
    sp = se.SteeringParams(freeplay_rad=freeplay, friction_nm=friction)
    r = se.simulate(lambda t: np.sin(np.pi * np.asarray(t)), track=None, speed_kmh=60.0,
                    steering=sp, vehicle=se.VehicleParams(trail_m=trail), duration_s=6.0)
    stuck = (r.phi_dot == 0.0).astype(int)
    edges = np.flatnonzero(np.diff(np.r_[0, stuck, 0]))
    lengths = edges[1::2] - edges[::2]
    assert len(lengths) == 1 + 6
    assert lengths.min() > 1


def test_torque_mode_steering_lock_is_an_end_stop():
    """A large driver torque drives the steering wheel onto the lock, which holds it there."""
    from steer_env.batch import KernelBatch, RunSpec
    from steer_env.physics import layout

    spec = RunSpec(track=None, speed_kmh=40.0, duration_s=2.0, excitation="torque",
                   psi_max_rad=1.0)
    kb = KernelBatch([spec])
    rec = np.zeros((1, 41, layout.NREC))
    kb.step(np.full((1, 40), 15.0), 50, rec)
    psi = rec[0, :, layout.R_PSI]
    assert psi.max() == 1.0 and np.all(psi <= 1.0)
    assert np.count_nonzero(psi == 1.0) > 10  # held at the stop, not bouncing
    with pytest.raises(ValueError, match="psi_max_rad"):
        RunSpec(track=None, speed_kmh=40.0, duration_s=1.0, psi_max_rad=0.0)


def test_recorded_a_y_belongs_to_the_recorded_state():
    """a_y (criterion and record) is the lateral acceleration of the state it is stored with."""
    from steer_env.batch import RunSpec, pack_params
    from steer_env.physics import layout, vehicle

    r = se.simulate(lambda t: 1.5 * np.sin(np.pi * np.asarray(t)), track=None, speed_kmh=50.0,
                    duration_s=3.0)
    pr = pack_params(RunSpec(track=None, speed_kmh=50.0, duration_s=3.0))
    v = pr[layout.P_V]
    car = [pr[getattr(layout, f"P_{k}")] for k in ("LF", "LR", "CF", "CR", "BF", "BR", "CSHAPE",
                                                    "CURVATURE", "DF", "DR")]
    ay = np.array([vehicle.vehicle_forces(ph, vy, yr, v, 1 / v, *car, False,
                                          1 / pr[layout.P_MASS], 1 / pr[layout.P_IZ],
                                          pr[layout.P_TRAIL])[0]
                   for ph, vy, yr in zip(r.phi, r.v_y, r.yaw_rate, strict=True)])
    np.testing.assert_allclose(r.a_y, ay, rtol=0, atol=1e-12)
    assert r.a_y_max == pytest.approx(np.max(np.abs(r.a_y)), rel=1e-15)


def test_a_blow_up_ends_the_run_as_diverged():
    """Called past the stability limit (which KernelBatch refuses), the kernel stops the run
    with failure 'diverged' instead of integrating on to inf or NaN."""
    from steer_env.batch import KernelBatch, RunSpec
    from steer_env.physics import kernel, layout

    kb = KernelBatch([RunSpec(track=None, speed_kmh=40.0, duration_s=2.0,
                              steering=se.SteeringParams(inertia_kgm2=0.05,
                                                         damping_nms_per_rad=0.0))], dt=1e-3)
    rec = np.zeros((1, 2, layout.NREC))
    kernel.run_serial(kb.S, kb.P, kb.SEG, kb.NSEG, np.full((1, 1), 1.0), 2000, 5e-2, rec, False)
    assert kb.failures() == ["diverged"] and kb.done[0]
    assert np.all(np.isfinite(kb.S[0, [layout.S_PHI, layout.S_AY, layout.S_X, layout.S_Y]]))
