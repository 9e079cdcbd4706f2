"""Invalid parameters raise ValueError naming the field and the allowed range."""

import math

import numpy as np
import pytest

import steer_env as se


@pytest.mark.parametrize(
    "cls, field, value, rng",
    [
        (se.SteeringParams, "freeplay_rad", -0.01, "[0.0, 0.5]"),
        (se.SteeringParams, "freeplay_rad", math.nan, "[0.0, 0.5]"),
        (se.SteeringParams, "friction_nm", 1e4, "[0.0, 500.0]"),
        (se.SteeringParams, "gear_ratio", 0.0, "[1.0, 100.0]"),
        (se.SteeringParams, "inertia_kgm2", math.inf, "[0.01, 100.0]"),
        (se.VehicleParams, "mass_kg", 10.0, "[100.0, 50000.0]"),
        (se.VehicleParams, "width_m", 4.0, "[0.5, 3.0]"),
        (se.VehicleParams, "trail_m", -0.1, "[0.0, 0.5]"),
        (se.CriterionParams, "a_y_limit_mps2", 0.0, "[0.1, 50.0]"),
    ],
)
def test_out_of_range_field(cls, field, value, rng):
    with pytest.raises(ValueError) as exc:
        cls(**{field: value})
    assert field in str(exc.value) and rng in str(exc.value)


def test_static_friction_below_kinetic_is_rejected():
    with pytest.raises(ValueError, match=r"friction_static_nm .*friction_nm"):
        se.SteeringParams(friction_nm=5.0, friction_static_nm=4.0)
    assert se.SteeringParams(friction_nm=5.0).friction_static_nm == 5.0


def test_bad_tyre_and_geometry():
    with pytest.raises(ValueError, match="tyre"):
        se.VehicleParams(tyre="pacejka96")
    with pytest.raises(ValueError, match="length_m"):
        se.VehicleParams(length_m=2.0)


def test_unknown_fields_are_errors():
    with pytest.raises(TypeError, match="freeplay_rad"):
        se.SteeringParams.create(freeplay=0.1)
    with pytest.raises(TypeError, match="unknown"):
        se.VehicleParams().replace(mass=1.0)


def test_frozen_and_derived():
    sp = se.SteeringParams()
    with pytest.raises(AttributeError):
        sp.freeplay_rad = 0.1  # type: ignore[misc]
    assert sp.damping_ratio == pytest.approx(0.5, abs=0.01)
    v = se.VehicleParams()
    assert v.stiffness_factor_front * v.shape_factor * v.peak_force_front_n == pytest.approx(
        v.cornering_stiffness_front_n_per_rad)


def test_simulate_rejects_bad_arguments():
    sig = lambda t: 0.0 * np.asarray(t)  # noqa: E731
    with pytest.raises(ValueError, match=r"speed_kmh .*\[5.0, 200.0\]"):
        se.simulate(sig, speed_kmh=0.0)
    with pytest.raises(ValueError, match="dt"):
        se.simulate(sig, dt=0.1)
    with pytest.raises(ValueError, match="signal_dt"):
        se.simulate(sig, signal_dt=0.0015)
    with pytest.raises(ValueError, match="NaN"):
        se.simulate(lambda t: np.full_like(np.asarray(t, dtype=float), np.nan))
    with pytest.raises(ValueError, match="excitation"):
        se.simulate(sig, excitation="force")
    with pytest.raises(ValueError, match="duration_s"):
        se.simulate(sig, track=None, speed_kmh=40.0)


def test_parameters_beyond_the_integrators_stability_are_refused():
    """A stiff steering system or vehicle that the substep cannot resolve is a clear error,
    not an inf trajectory."""
    sig = lambda t: 0.5 * np.sin(np.asarray(t))  # noqa: E731
    with pytest.raises(ValueError, match=r"inertia_kgm2.*allowed dt <="):
        se.simulate(sig, steering=se.SteeringParams(inertia_kgm2=0.01,
                                                     damping_nms_per_rad=0.0), dt=2e-3)
    with pytest.raises(ValueError, match=r"steering_wheel_inertia_kgm2"):
        se.simulate(sig, excitation="torque", steering=se.SteeringParams(
            steering_wheel_inertia_kgm2=1e-4, stiffness_nm_per_rad=1e4))
    with pytest.raises(ValueError, match=r"lateral modes"):
        se.simulate(sig, speed_kmh=5.0, vehicle=se.VehicleParams(
            mass_kg=100.0, yaw_inertia_kgm2=10.0, cornering_stiffness_front_n_per_rad=2e6,
            cornering_stiffness_rear_n_per_rad=2e6))
    with pytest.raises(ValueError, match="dt"):
        se.simulate_steering(np.zeros(10), 0.0, 2e-3, se.SteeringParams(inertia_kgm2=0.01))
    # the defaults are well inside the limits at the largest allowed substep
    assert se.simulate(sig, dt=2e-3, signal_dt=0.01).failure in (None, "boundary")


def test_open_ground_needs_a_positive_duration():
    with pytest.raises(ValueError, match="duration_s"):
        se.simulate(lambda t: 0.0 * np.asarray(t), track=None, speed_kmh=40.0, duration_s=0.0)


@pytest.mark.parametrize("value", [True, False, np.True_])
def test_a_bool_is_not_a_number(value):
    with pytest.raises(ValueError, match=r"SteeringParams\.freeplay_rad must be a number in "
                                         r"\[0\.0, 0\.5\], got"):
        se.SteeringParams(freeplay_rad=value)


def test_parameter_objects_of_the_wrong_type_name_the_argument():
    sig = np.zeros(10)
    with pytest.raises(TypeError, match=r"^vehicle must be a VehicleParams, got SteeringParams$"):
        se.simulate(sig, vehicle=se.SteeringParams())
    with pytest.raises(TypeError, match=r"^steering must be a SteeringParams, got VehicleParams"):
        se.simulate(sig, steering=se.VehicleParams())
    with pytest.raises(TypeError, match=r"^criterion must be a CriterionParams, got dict$"):
        se.simulate(sig, criterion={"w1": 1.0})


def test_simulate_batch_takes_one_run_spec_per_signal():
    sigs = np.zeros((2, 10))
    spec = se.make_run_spec("iso3888-2", steering=se.SteeringParams(freeplay_rad=0.05))
    with pytest.raises(ValueError, match=r"^specs is empty: give one RunSpec per run$"):
        se.simulate_batch([], [])
    with pytest.raises(TypeError, match=r"specs must be a sequence of RunSpec.*got RunSpec"):
        se.simulate_batch(sigs, spec)
    with pytest.raises(TypeError, match=r"^specs\[1\] must be a RunSpec, got SteeringParams$"):
        se.simulate_batch(sigs, [spec, se.SteeringParams()])
    with pytest.raises(ValueError, match=r"signals has 2 entries; expected one per spec \(3\)"):
        se.simulate_batch(sigs, [spec] * 3)
    with pytest.raises(ValueError, match="2-D"):
        se.simulate_batch(np.zeros(10), [spec])
    br = se.simulate_batch(sigs, [spec, se.make_run_spec("iso3888-2")], record=False)
    assert len(br) == 2 and br.specs[0].steering.freeplay_rad == 0.05


def test_simulate_steering_lengths_must_match():
    with pytest.raises(ValueError, match=r"m_phi has shape \(7,\); expected a scalar or one "
                                         r"sample per psi sample, shape \(10,\)"):
        se.simulate_steering(np.zeros(10), np.zeros(7), 1e-3)
    assert se.simulate_steering(np.zeros(10), 1.5, 1e-3).shape == (10,)
