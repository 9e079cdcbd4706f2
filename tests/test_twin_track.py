"""The twin-track vehicle with roll (issue 11 part 2) against analytic limits, its load
transfer, parity inside batches and its parameter ranges."""

import dataclasses

import numpy as np
import pytest

import steer_env as se
from steer_env.batch import KernelBatch, RunSpec, check_stability
from steer_env.params import GRAVITY_MPS2, VEHICLES
from steer_env.physics import kernel, layout, vehicle
from steer_env.tracks import iso3888_2

TWIN = VEHICLES["twin_track"]


def ramp(amplitude, rise_s=0.5):
    return lambda t: amplitude * np.minimum(np.asarray(t) / rise_s, 1.0)


def steady(vehicle, psi_rad, speed_kmh, duration_s=8.0):
    """A ramp to a held steering-wheel angle on open ground; the final recorded sample."""
    spec = se.make_run_spec(None, speed_kmh, vehicle=vehicle, duration_s=duration_s)
    br = se.simulate_batch([ramp(psi_rad)], [spec])
    return br.rec[0, -1]


@pytest.mark.parametrize("speed_kmh", [40.0, 80.0])
@pytest.mark.parametrize("tyre", ["linear", "magic"])
def test_linear_limit_matches_the_single_track_yaw_rate_gain(speed_kmh, tyre):
    """Small steer: r / phi of the twin-track car -> the bicycle model's V / (L + K_us V^2)
    within 2 % (both models share their axle cornering stiffnesses)."""
    veh = TWIN.replace(tyre=tyre, trail_m=0.0)
    last = steady(veh, 0.02, speed_kmh)
    gain = last[layout.R_R] / last[layout.R_PHI]
    assert gain == pytest.approx(veh.yaw_rate_gain(speed_kmh / 3.6), rel=0.02)
    # tighter in fact: load transfer and Ackermann enter at second order in the steer
    assert gain == pytest.approx(veh.yaw_rate_gain(speed_kmh / 3.6), rel=2e-3)


def test_steady_roll_angle_is_the_analytic_roll_gradient():
    """Steady cornering: roll = m_s h' a_y / (K_phi_f + K_phi_r - m_s g h') within 2 %."""
    last = steady(TWIN, 0.6, 60.0)
    v = TWIN
    ms, h = v.sprung_mass_kg, v.roll_arm_m
    k = v.roll_stiffness_front_nm_per_rad + v.roll_stiffness_rear_nm_per_rad
    expected = ms * h * last[layout.R_AY] / (k - ms * GRAVITY_MPS2 * h)
    assert last[layout.R_AY] > 2.0  # a real corner, not the linear limit
    assert last[layout.R_ROLL] == pytest.approx(expected, rel=0.02)
    assert last[layout.R_ROLL] == pytest.approx(v.roll_gradient_rad_per_mps2 * last[layout.R_AY],
                                                rel=1e-9)
    assert np.degrees(v.roll_gradient_rad_per_mps2 * GRAVITY_MPS2) == pytest.approx(4.1, abs=0.05)


def test_steady_load_transfer_balances_the_overturning_moment():
    """Steady cornering: the wheel-load differences across both axles carry the whole car's
    overturning moment m h a_y plus that of its sprung CG shifted by roll, m_s g h' roll."""
    last = steady(TWIN, 0.6, 60.0)
    v = TWIN
    dfz_f = 0.5 * (last[layout.R_FZ_FR] - last[layout.R_FZ_FL])
    dfz_r = 0.5 * (last[layout.R_FZ_RR] - last[layout.R_FZ_RL])
    moment = dfz_f * v.track_front_m + dfz_r * v.track_rear_m
    expected = (v.mass_kg * v.cg_height_m * last[layout.R_AY]
                + v.roll_gravity_stiffness_nm_per_rad * last[layout.R_ROLL])
    assert dfz_f > 0.0 and dfz_r > 0.0  # a left turn loads the right wheels
    assert moment == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("vehicle", [TWIN, TWIN.replace(cg_height_m=0.9,
                                                         roll_stiffness_front_nm_per_rad=30e3,
                                                         roll_stiffness_rear_nm_per_rad=10e3)])
def test_axle_wheel_loads_sum_to_the_static_axle_load_at_every_substep(vehicle):
    """The ISO 3888-2 manoeuvre, recorded every substep: left + right = the static axle load,
    including a tall, soft car whose inner wheels lift (loads clamp at 0)."""
    dt = 1e-3
    t = np.arange(0, 6001) * dt
    psi = 2.5 * np.sin(np.pi * t / 1.2) * (t < 2.4)
    br = se.simulate_batch(psi[None, :], [se.make_run_spec("iso3888-2", 40.0, vehicle=vehicle)],
                           signal_dt=dt)
    rec = br.rec[0]
    front = rec[:, layout.R_FZ_FL] + rec[:, layout.R_FZ_FR]
    rear = rec[:, layout.R_FZ_RL] + rec[:, layout.R_FZ_RR]
    np.testing.assert_allclose(front, vehicle.load_front_n, rtol=1e-12)
    np.testing.assert_allclose(rear, vehicle.load_rear_n, rtol=1e-12)
    loads = rec[:, layout.R_FZ_FL:layout.R_FZ_RR + 1]
    assert loads.min() >= 0.0
    assert np.ptp(rec[:, layout.R_FZ_FL]) > 1000.0  # the loads do move
    if vehicle.cg_height_m > 0.6:
        assert np.count_nonzero(loads == 0.0) > 0  # a wheel lifted


def _specs():
    track = iso3888_2()
    return [RunSpec(steering=se.SteeringParams(freeplay_rad=fp, friction_nm=fr),
                    vehicle=veh, track=track, speed_kmh=speed)
            for fp, fr, veh, speed in ((0.05, 4.05, TWIN, 40.0),
                                       (0.0, 0.0, VEHICLES["single_track"], 40.0),
                                       (0.1, 8.1, TWIN.replace(tyre="linear"), 42.0),
                                       (0.02, 1.0, TWIN.replace(cg_height_m=0.7), 38.0))]


def test_twin_track_row_alone_equals_it_inside_a_batch_bitwise():
    specs = _specs() * 3  # 12 rows: the threaded kernel
    t = np.arange(1, 121) * 0.05
    u = 1.5 * np.sin(np.pi * t)[None, :] * np.linspace(0.9, 1.1, len(specs))[:, None]
    batch = KernelBatch(specs)
    rec = np.zeros((len(specs), u.shape[1] + 1, layout.NREC))
    batch.step(u, 50, rec)
    for i in (0, 2, 7):
        one = KernelBatch([specs[i]])
        rec1 = np.zeros((1, u.shape[1] + 1, layout.NREC))
        one.step(u[i:i + 1], 50, rec1)
        np.testing.assert_array_equal(one.S[0], batch.S[i])
        np.testing.assert_array_equal(rec1[0], rec[i])
    # the single-track row carries no roll or wheel loads
    assert not np.any(rec[1, :, layout.R_ROLL:])
    assert np.any(rec[0, :, layout.R_ROLL] != 0.0)


def test_serial_and_parallel_agree_bitwise_with_twin_track_rows():
    specs = _specs() * 4
    t = np.arange(1, 81) * 0.05
    u = np.tile(1.4 * np.sin(np.pi * t), (len(specs), 1))
    out = []
    for run in (kernel.run_serial, kernel.run_parallel):
        batch = KernelBatch(specs)
        run(batch.S, batch.P, batch.SEG, batch.NSEG, u, 50, 1e-3, np.zeros((1, 1, 1)), False)
        out.append(batch.S.copy())
    np.testing.assert_array_equal(out[0], out[1])


def test_halving_dt_converges_at_second_order():
    """The roll, the load transfer (a_y extrapolated) and the rest keep the integrator's order:
    against dt = 0.25 ms, the error of 2 ms is about 4 times that of 1 ms (a_y lagged by one
    substep instead of extrapolated, it is 2.3 times: first order)."""
    sig = lambda t: 0.8 * np.sin(np.pi * np.asarray(t))  # noqa: E731
    rec = {}
    for dt in (2e-3, 1e-3, 2.5e-4):
        br = se.simulate_batch([sig], [se.make_run_spec(None, 60.0, vehicle=TWIN,
                                                        duration_s=2.0)],
                               dt=dt, signal_dt=0.01)
        rec[dt] = br.rec[0]
    for col in (layout.R_FZ_FL, layout.R_ROLL, layout.R_Y):
        e2, e1 = (np.max(np.abs(rec[dt][:, col] - rec[2.5e-4][:, col])) for dt in (2e-3, 1e-3))
        assert 3.4 < e2 / e1 < 6.0, (col, e2, e1)


RANGED = [f.name for f in dataclasses.fields(se.VehicleParams) if "range" in f.metadata]


@pytest.mark.parametrize("name", RANGED)
def test_no_nan_at_the_ends_of_the_parameter_ranges(name):
    """Each vehicle field at either end of its range: the twin-track car is either refused
    with a ValueError naming the reason (construction or the stability check) or runs the
    ISO 3888-2 manoeuvre to finite numbers."""
    f = next(g for g in dataclasses.fields(se.VehicleParams) if g.name == name)
    ran = 0
    for value in f.metadata["range"]:
        try:
            veh = TWIN.replace(**{name: value})
            spec = RunSpec(vehicle=veh, track=iso3888_2(), speed_kmh=40.0,
                           steering=se.SteeringParams(freeplay_rad=0.05,
                                                      friction_nm=4.05))
            check_stability(spec, 1e-3)
        except ValueError as err:
            assert "out of range" in str(err) or "too large" in str(err)
            continue
        kb = KernelBatch([spec])
        t = np.arange(1, 141) * 0.05
        rec = np.zeros((1, t.size + 1, layout.NREC))
        kb.step((2.0 * np.sin(np.pi * t / 1.2) * (t < 2.4))[None, :], 50, rec)
        assert kb.failures()[0] != "diverged"
        cols = [c for c in range(layout.NREC) if c != layout.R_D]
        assert np.all(np.isfinite(rec[0][:, cols])), name
        ran += 1
    # a 100 kg car has no sprung mass left, a 50 t one falls over on these roll springs
    assert ran >= (0 if name == "mass_kg" else 1)


def test_stability_check_refuses_a_too_stiff_roll_and_a_runaway_load_loop():
    stiff = TWIN.replace(roll_stiffness_front_nm_per_rad=5e6, roll_inertia_kgm2=1.0,
                         roll_damping_front_nms_per_rad=0.0, roll_damping_rear_nms_per_rad=0.0)
    with pytest.raises(ValueError, match="roll mode"):
        KernelBatch([RunSpec(vehicle=stiff, track=None, duration_s=1.0)])
    high = TWIN.replace(roll_centre_height_front_m=0.5, roll_centre_height_rear_m=0.5,
                        cg_height_m=0.6, friction_coefficient=2.0)
    with pytest.raises(ValueError, match="loop gain"):
        KernelBatch([RunSpec(vehicle=high, track=None, duration_s=1.0)])
    with pytest.raises(ValueError, match="fall over"):
        TWIN.replace(roll_stiffness_front_nm_per_rad=1000.0, roll_stiffness_rear_nm_per_rad=0.0)


def test_presets_by_name():
    assert se.VehicleParams.preset("single_track") == se.VehicleParams()
    assert se.VehicleParams.preset("twin_track").model == "twin_track"
    with pytest.raises(ValueError, match="allowed"):
        se.VehicleParams.preset("truck")
    with pytest.raises(ValueError, match="model"):
        se.VehicleParams(model="three_wheeler")


def test_kernel_gravity_matches_params():
    assert layout.GRAVITY_MPS2 == GRAVITY_MPS2


def test_sim_result_carries_roll_and_wheel_loads_for_the_twin_track_only():
    sig = lambda t: np.sin(np.pi * np.asarray(t))  # noqa: E731
    twin = se.simulate(sig, track=None, speed_kmh=60.0, vehicle=TWIN, duration_s=2.0)
    assert twin.roll.shape == twin.t.shape and twin.wheel_loads_n.shape == (twin.t.size, 4)
    np.testing.assert_allclose(twin.wheel_loads_n.sum(axis=1), TWIN.mass_kg * GRAVITY_MPS2,
                               rtol=1e-12)
    single = se.simulate(sig, track=None, speed_kmh=60.0, duration_s=2.0)
    assert single.roll is None and single.wheel_loads_n is None


@pytest.mark.parametrize("phi", [-0.6, -0.1, 1e-3, 0.2, 0.6])
def test_ackermann_wheel_angles(phi):
    """Both front wheels turn about one point on the rear axle's line: cot(delta_right) -
    cot(delta_left) = t_f / L; the virtual centre wheel's angle phi sits between them."""
    k = 0.5 * TWIN.track_front_m / TWIN.wheelbase_m
    dl, cl, sl, dr, cr, sr = vehicle.ackermann(phi, k)
    assert 1.0 / np.tan(dr) - 1.0 / np.tan(dl) == pytest.approx(2.0 * k, rel=1e-9)
    assert abs(dl) > abs(phi) > abs(dr) if phi > 0 else abs(dr) > abs(phi) > abs(dl)
    np.testing.assert_allclose([cl, sl, cr, sr], [np.cos(dl), np.sin(dl), np.cos(dr), np.sin(dr)],
                               rtol=1e-12)
