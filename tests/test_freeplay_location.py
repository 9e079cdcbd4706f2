"""Two ablations that the model's equations decide before any optimisation (issue 25).

- Where the freeplay sits (steering column or gear) does not matter in the model of eq.
  (13)-(15): with the column and the gear as two compliances and no mass between them, the
  torque through the chain is ``K luz(psi - p phi, a + b)`` with the series stiffness K and
  the two freeplays summed (eq. 6), wherever each freeplay is; the wheels see psi and phi only
  through that torque. So there is no 'gear vs column' ablation to run.
- ``ratio_x4`` (gear ratio x4 at the same stiffness at the wheels, p^2 K) is the default model
  with a quarter of the freeplay and the signal a quarter as large: the same wheels, car and
  path, the Jw steering term 16 times larger.
"""

from __future__ import annotations

import numpy as np
import pytest

import steer_env as se
from baselines.sinusoid import TwoPulse
from experiments.paper.variants import ABLATIONS, by_name
from steer_env.physics import kernel
from steer_env.signals import DEFAULT_SIGNALS


def _chain_torque(x: float, k_column: float, a: float, k_gear: float, b: float) -> float:
    """The torque through a column (stiffness k_column, freeplay a) and a gear (k_gear,
    freeplay b) in series, with no mass between them, at a total twist x = psi - p phi: the
    intermediate twist y solves k_gear luz(y, b) = k_column luz(x - y, a) (bisection; the
    difference is increasing in y)."""
    lo, hi = -abs(x) - a - b - 1.0, abs(x) + a + b + 1.0
    for _ in range(200):
        y = 0.5 * (lo + hi)
        if k_gear * se.luz(y, b) - k_column * se.luz(x - y, a) > 0.0:
            hi = y
        else:
            lo = y
    return float(k_gear * se.luz(0.5 * (lo + hi), b))


@pytest.mark.parametrize("e0", [0.0, 0.05, 0.1])
def test_the_freeplay_acts_alike_in_the_column_and_in_the_gear(e0):
    rng = np.random.default_rng(0)
    p = 18.0
    for _ in range(200):
        k_column, k_gear = rng.uniform(20.0, 2000.0, size=2)
        k_series = k_column * k_gear / (k_column + k_gear)
        share = rng.uniform(0.0, 1.0)  # any split of the freeplay between the two
        psi, phi = rng.uniform(-1.0, 1.0), rng.uniform(-0.05, 0.05)
        x = psi - p * phi
        in_column = _chain_torque(x, k_column, e0, k_gear, 0.0)
        in_gear = _chain_torque(x, k_column, 0.0, k_gear, e0)
        split = _chain_torque(x, k_column, share * e0, k_gear, (1.0 - share) * e0)
        model = kernel.gear_torque(psi, phi, p, k_series, e0)  # M_psi of eq. (15)
        scale = 1e-9 * k_series * (abs(x) + 1.0)
        assert abs(in_column - in_gear) <= scale
        assert abs(split - model) <= scale and abs(in_column - model) <= scale


def test_the_chain_torque_is_not_the_model_s_without_the_series_stiffness():
    # the check above could fail: the gear's stiffness alone is not the chain's
    x, k_column, k_gear = 0.3, 200.0, 400.0
    assert abs(_chain_torque(x, k_column, 0.05, k_gear, 0.0)
               - kernel.gear_torque(x, 0.0, 18.0, k_gear, 0.05)) > 1.0


@pytest.mark.parametrize("friction_nm", [0.0, 4.05])
def test_ratio_x4_is_the_default_with_a_quarter_of_the_freeplay(friction_nm):
    x4 = by_name(ABLATIONS)["ratio_x4"].base_steering()
    default = se.SteeringParams()
    assert x4.gear_ratio == 4 * default.gear_ratio
    assert x4.wheel_stiffness_nm_per_rad == pytest.approx(default.wheel_stiffness_nm_per_rad)
    assert x4.damping_nms_per_rad == default.damping_nms_per_rad
    sig = TwoPulse(*DEFAULT_SIGNALS["overtaking"])
    big = TwoPulse(**{k: 4 * v if k.startswith("a") else v for k, v in sig.as_dict().items()})
    r4 = se.simulate(big, track="overtaking", signal_dt=0.01,
                     steering=x4.replace(freeplay_rad=0.1, friction_nm=friction_nm,
                                         friction_static_nm=friction_nm))
    r1 = se.simulate(sig, track="overtaking", signal_dt=0.01,
                     steering=default.replace(freeplay_rad=0.025, friction_nm=friction_nm,
                                              friction_static_nm=friction_nm))
    np.testing.assert_allclose(r4.phi, r1.phi, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(r4.y, r1.y, rtol=1e-9, atol=1e-9)
    assert r4.terms["steering"] == pytest.approx(16 * r1.terms["steering"], rel=1e-12)
    assert r4.terms["precision"] == pytest.approx(r1.terms["precision"], rel=1e-6)
    assert r4.terms["comfort"] == pytest.approx(r1.terms["comfort"], rel=1e-9)
    # and not the default model with the whole freeplay
    r_full = se.simulate(sig, track="overtaking", signal_dt=0.01,
                         steering=default.replace(freeplay_rad=0.1))
    n = min(len(r_full.y), len(r1.y))
    assert np.max(np.abs(r_full.y[:n] - r1.y[:n])) > 0.1
