"""baselines.driver: the preview LQR driver (design model, Riccati solver, observer, episodes)."""

import math

import gymnasium as gym
import numpy as np
import pytest

import steer_env  # noqa: F401  (registers the ids)
from baselines.driver import (
    DriverConfig,
    LinearCar,
    PreviewDriver,
    ReferencePath,
    design_gains,
    expm,
    nominal_path,
    solve_dare,
)
from steer_env.envs.config import failure_name
from steer_env.params import VehicleParams


def test_expm_matches_closed_forms():
    w = 3.0
    rot = expm(np.array([[0.0, -w], [w, 0.0]]))
    assert rot == pytest.approx(np.array([[math.cos(w), -math.sin(w)],
                                          [math.sin(w), math.cos(w)]]), abs=1e-12)
    assert expm(np.diag([1.0, -20.0])) == pytest.approx(np.diag([math.e, math.exp(-20.0)]),
                                                        rel=1e-12)


def test_solve_dare_scalar_closed_form():
    a, b, q, r = 1.2, 0.5, 2.0, 0.3
    p = solve_dare(np.array([[a]]), np.array([[b]]), np.array([[q]]), np.array([[r]]))[0, 0]
    # p = q + a^2 p - a^2 b^2 p^2 / (r + b^2 p)
    assert p == pytest.approx(q + a * a * p - (a * b * p) ** 2 / (r + b * b * p), rel=1e-10)


def test_linear_model_steady_state_matches_the_bicycle_gain():
    """Without the gear compliance the design model's steady yaw-rate gain is the textbook
    V / (l + K_us V^2) per steered-wheel angle."""
    v = 20.0
    veh = VehicleParams(trail_m=0.0)
    car = LinearCar.nominal(v, veh)
    sub = car.a[2:, 2:]  # (v_y, r) subsystem
    x = np.linalg.solve(sub, -car.b[2:, 0])  # steady state per rad of steering wheel
    assert x[1] * 18.0 == pytest.approx(veh.yaw_rate_gain(v), rel=1e-12)


def test_gains_stabilise_the_design_model_and_the_preview_decays():
    cfg = DriverConfig()
    g = design_gains(LinearCar.nominal(80 / 3.6), cfg)
    assert g.closed_loop_radius < 1.0
    assert g.k_preview.size == round(cfg.preview_s * cfg.control_hz) + 1
    k = np.abs(g.k_preview)
    assert k[-1] < 0.1 * k.max()
    # a constant reference offset is tracked: the preview gains balance the Y feedback
    assert abs(g.k_car[0] + g.k_preview.sum()) < 0.1 * abs(g.k_car[0])


def run_episode(env, driver, seed, options):
    """One episode; returns its last info (with ``success`` and ``jw`` added)."""
    obs, info = env.reset(seed=seed, options=options)
    driver.reset(env, info)
    while True:
        obs, _, terminated, truncated, info = env.step(driver.act(obs))
        if terminated or truncated:
            break

    class Ep:
        success = info["is_success"]
        failure = failure_name(info["failure_code"])
        jw = info["jw_so_far"] if success else math.inf

    return Ep


def _episode(track_id, fp=0.0, fr=0.0, driver=None, **kw):
    d = driver or PreviewDriver()
    env = gym.make(f"steer_env/{track_id}", **{**d.env_kwargs, **kw})
    return run_episode(env, d, 0, {"freeplay_rad": fp, "friction_nm": fr})


def test_driver_finishes_nominal_overtaking():
    ep = _episode("Overtaking-Paper-v0")
    assert ep.success, ep.failure
    assert ep.jw < 2.5  # the nominal open-loop optimum is 1.95


def test_driver_finishes_overtaking_with_the_largest_paper_freeplay_and_friction():
    ep = _episode("Overtaking-Paper-v0", 0.1, 8.1)
    assert ep.success, ep.failure


def test_driver_reads_scaled_observations_in_si_units():
    """Observations scaled to O(1) (the -v1 option) drive the same car, up to float32."""
    try:
        env = gym.make("steer_env/ISO3888-1-Paper-v0", action_mode="angle",
                       observation_scaling=True)
    except TypeError:
        pytest.skip("this env has no observation_scaling option")
    assert not np.all(np.asarray(env.unwrapped.observation_scale) == 1.0)
    plain = _episode("ISO3888-1-Paper-v0")
    scaled = run_episode(env, PreviewDriver(), 0, {"freeplay_rad": 0.0, "friction_nm": 0.0})
    assert scaled.success and plain.success
    assert scaled.jw == pytest.approx(plain.jw, rel=1e-3)


def test_driver_ignores_the_hidden_parameters_in_info():
    d = PreviewDriver()
    env = gym.make("steer_env/ISO3888-1-Paper-v0", **d.env_kwargs)
    obs, info = env.reset(seed=0, options={"freeplay_rad": 0.1, "friction_nm": 8.1})
    d.reset(env, info)
    a1 = [d.act(obs)]
    d.reset(env, {"speed_kmh": info["speed_kmh"]})
    a2 = [d.act(obs)]
    assert np.array_equal(a1, a2)


def test_driver_needs_angle_mode_and_designs_for_the_env_rate():
    """Rate mode is refused; at another control rate (the 5 Hz of the -v2 ids) the same costs
    are designed at that rate, and the driver still finishes the nominal overtaking."""
    d = PreviewDriver()
    env = gym.make("steer_env/ISO3888-1-Paper-v0")  # rate mode
    _, info = env.reset(seed=0)
    with pytest.raises(ValueError, match="action_mode"):
        d.reset(env, info)
    env = gym.make("steer_env/Overtaking-v2", freeplay_rad=0.0, friction_nm=0.0)
    obs, info = env.reset(seed=0)
    d.reset(env, info)
    g = d.gains(80 / 3.6, control_hz=5.0)
    assert g.h == pytest.approx(0.2) and g.k_preview.size == round(d.config.preview_s * 5) + 1
    assert d.gains(80 / 3.6).h == pytest.approx(1 / d.config.control_hz)
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(d.act(obs))
        done = term or trunc
    assert info["is_success"], failure_name(info["failure_code"])


@pytest.mark.parametrize("kw", [{"preview_s": 0.0}, {"q_y": -1.0}, {"observer_gain": 2.0},
                                {"q_rate": math.nan}])
def test_bad_driver_config_raises(kw):
    with pytest.raises(ValueError, match="DriverConfig"):
        DriverConfig(**kw)


def test_reference_path():
    ref = nominal_path("overtaking")
    assert ref(0.0) == pytest.approx(0.0, abs=1e-6)
    assert ref(250.0) == pytest.approx(3.5, abs=0.3)  # the left lane's centre
    assert ref(1e4) == pytest.approx(ref.y_m[-1])
    with pytest.raises(ValueError, match="increasing"):
        ReferencePath(np.array([0.0, 0.0]), np.array([1.0, 2.0]))
