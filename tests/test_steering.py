"""Stick-slip physics of the steering system (eq. 13-15), through the kernel's wheel law."""

import numpy as np
import pytest

import steer_env as se
from steer_env.simulate import simulate_steering_full

DT = 1e-3


def ramp_hold(target: float, ramp_s: float, hold_s: float) -> np.ndarray:
    n1, n2 = int(ramp_s / DT), int(hold_s / DT)
    return np.concatenate([np.linspace(0.0, target, n1 + 1), np.full(n2, target)])


@pytest.mark.parametrize("freeplay, friction", [(0.0, 4.05), (0.05, 8.1), (0.1, 8.1)])
def test_stuck_wheel_stays_exactly_stuck_inside_effective_dead_zone(freeplay, friction):
    sp = se.SteeringParams(freeplay_rad=freeplay, friction_nm=friction)
    edge = sp.effective_dead_zone_rad  # freeplay + M_T0S / (p K)
    phi, w = simulate_steering_full(ramp_hold(0.999 * edge, 2.0, 2.0), 0.0, DT, sp)
    assert np.all(phi == 0.0) and np.all(w == 0.0)
    phi, _ = simulate_steering_full(ramp_hold(1.01 * edge, 2.0, 2.0), 0.0, DT, sp)
    assert phi[-1] > 0.0


def test_stuck_under_aligning_moment_until_static_friction():
    sp = se.SteeringParams(friction_nm=3.0, friction_static_nm=6.0)
    psi = np.zeros(3000)
    phi, w = simulate_steering_full(psi, np.full_like(psi, 5.99), DT, sp)
    assert np.all(phi == 0.0) and np.all(w == 0.0)
    phi, w = simulate_steering_full(psi, np.full_like(psi, 6.01), DT, sp)
    k = sp.wheel_stiffness_nm_per_rad
    # after breakaway the wheel slips towards the kinetic balance (6.01 - M_T0K) / k, overshoots
    # it by at most as much again (energy: no gain), and sticks where the net torque is within
    # static friction; then it stays exactly there
    assert w[-1] == 0.0 and np.all(phi[-500:] == phi[-1])
    assert 0.0 < phi[-1] <= 2 * (6.01 - 3.0) / k
    assert abs(6.01 - k * phi[-1]) <= 6.0
    assert phi.max() <= 2 * (6.01 - 3.0) / k


def test_hysteresis_width_matches_effective_dead_zone():
    """Slow triangle psi, M_phi = 0: on each quasi-static slip branch the gear gap psi - p*phi
    equals +/-(e0 + (M_T0K + mu_phi*phi')/(p K)) (eq. 12 plus the viscous term)."""
    sp = se.SteeringParams(freeplay_rad=0.05, friction_nm=8.1)
    rate = 0.02  # rad/s at the steering wheel
    amp = 0.5
    quarter = int(amp / rate / DT)
    up = np.linspace(-amp, amp, 2 * quarter + 1)
    psi = np.concatenate([np.linspace(0, -amp, quarter + 1), up[1:], up[::-1][1:], up[1:]])
    phi = se.simulate_steering(psi, 0.0, DT, sp)
    p, k = sp.gear_ratio, sp.stiffness_nm_per_rad
    half = sp.freeplay_rad + (sp.friction_nm + sp.damping_nms_per_rad * rate / p) / (p * k)
    gap = psi - p * phi
    # mid-branch samples (well away from the reversals)
    n_up = slice(quarter + quarter // 2, quarter + 3 * quarter // 2)
    n_down = slice(3 * quarter + quarter // 2, 3 * quarter + 3 * quarter // 2)
    np.testing.assert_allclose(gap[n_up], half, rtol=2e-3)
    np.testing.assert_allclose(gap[n_down], -half, rtol=2e-3)
    # loop width in psi at equal phi: 2 * half
    width = np.interp(0.0, p * phi[n_up], psi[n_up]) - np.interp(0.0, (p * phi[n_down])[::-1],
                                                                 psi[n_down][::-1])
    assert width == pytest.approx(2 * half, rel=2e-3)


def _energy(psi: float, phi: np.ndarray, w: np.ndarray, sp: se.SteeringParams) -> np.ndarray:
    gap = se.luz(psi - sp.gear_ratio * phi, sp.freeplay_rad)
    return 0.5 * sp.inertia_kgm2 * w**2 + 0.5 * sp.stiffness_nm_per_rad * gap**2


@pytest.mark.parametrize("damping, friction", [(0.0, 0.0), (0.0, 2.0), (30.0, 1.0)])
def test_no_energy_gain_in_free_oscillation(damping, friction):
    """Steering wheel steps to 0.3 rad and holds: the wheels oscillate freely about the gear."""
    sp = se.SteeringParams(freeplay_rad=0.05, friction_nm=friction,
                           damping_nms_per_rad=damping)
    psi0 = 0.3
    psi = np.full(20000, psi0)
    phi, w = simulate_steering_full(psi, 0.0, DT, sp)
    e = _energy(psi0, phi, w, sp)
    e0 = 0.5 * sp.stiffness_nm_per_rad * se.luz(psi0, sp.freeplay_rad) ** 2
    # symplectic Euler: a bounded energy error of O(omega*dt), never a gain beyond it
    assert e.max() <= e0 * (1 + sp.natural_frequency_rad_s * DT)
    # the envelope (max over successive 0.2 s windows) never grows
    env = e.reshape(-1, 200).max(axis=1)
    if damping == 0 and friction == 0:
        # conservative: no secular drift over 20 s (~60 periods)
        assert env[-10:].mean() <= env[:10].mean() * (1 + 1e-3)
    else:
        assert np.all(np.diff(env) <= 1e-12 * e0)
        assert e[-1] < 0.01 * e0


@pytest.mark.parametrize("freeplay", [0.0, 0.05])
def test_no_chatter_at_velocity_reversals(freeplay):
    """Slow sine psi with friction: exactly one stick phase per reversal of psi."""
    sp = se.SteeringParams(freeplay_rad=freeplay, friction_nm=8.1)
    t = np.arange(0, 6.0, DT)
    psi = 0.3 * np.sin(2 * np.pi * 0.5 * t)  # 6 reversals
    _, w = simulate_steering_full(psi, 0.0, DT, sp)
    stuck = w == 0.0
    starts = np.count_nonzero(stuck[1:] & ~stuck[:-1])
    reversals = np.count_nonzero(np.diff(np.sign(np.diff(psi))) != 0)
    assert reversals == 6
    assert starts == reversals


def test_stribeck_breakaway_needs_static_level():
    sp = se.SteeringParams(friction_nm=2.0, friction_static_nm=6.0,
                           stribeck_velocity_rad_s=0.01)
    psi = np.zeros(2000)
    phi, _ = simulate_steering_full(psi, np.full_like(psi, 5.9), DT, sp)
    assert np.all(phi == 0.0)
    phi, _ = simulate_steering_full(psi, np.full_like(psi, 6.1), DT, sp)
    assert phi[-1] > 0.0


def test_simulate_steering_validates_input():
    with pytest.raises(ValueError, match="finite"):
        se.simulate_steering(np.array([0.0, np.nan]), 0.0, DT)
    with pytest.raises(ValueError, match="dt"):
        se.simulate_steering(np.zeros(10), 0.0, 0.5)
