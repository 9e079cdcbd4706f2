"""luz/tar identities (3)-(6) and (12) of the paper, property-based."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import steer_env as se

x_ = st.floats(-1e3, 1e3, allow_nan=False)
a_ = st.floats(0.0, 1e2, allow_nan=False)
k_ = st.floats(1e-3, 1e3, allow_nan=False)
TOL = 1e-9


def close(u: float, v: float, scale: float = 1.0) -> bool:
    return abs(u - v) <= TOL * max(1.0, abs(u), abs(v), scale)


@given(x_, a_)
def test_definition_is_a_dead_zone(x: float, a: float) -> None:
    expected = 0.0 if abs(x) <= a else x - a * np.sign(x)
    assert close(se.luz(x, a), expected)


@given(x_, a_)
def test_odd_eq3(x: float, a: float) -> None:
    assert se.luz(-x, a) == -se.luz(x, a)


@given(x_, a_, k_)
def test_homogeneous_eq4(x: float, a: float, k: float) -> None:
    assert close(k * se.luz(x, a), se.luz(k * x, k * a), scale=k * (abs(x) + a))


@given(x_, a_, a_)
def test_composition_eq5(x: float, a: float, b: float) -> None:
    assert close(se.luz(se.luz(x, a), b), se.luz(x, a + b), scale=abs(x) + a + b)


def _solve_y(x: float, a: float, b: float, k: float) -> float:
    """The y with luz(y, b) = k luz(x - y, a): f(y) = luz(y,b) - k luz(x-y,a) is increasing."""
    lo, hi = -abs(x) - a - b - 1.0, abs(x) + a + b + 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if se.luz(mid, b) - k * se.luz(x - mid, a) > 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


@settings(max_examples=200)
@given(x_, a_, a_, st.floats(1e-2, 1e2))
def test_series_connection_eq6(x: float, a: float, b: float, k: float) -> None:
    y = _solve_y(x, a, b, k)
    lhs = se.luz(y, b)
    assert abs(lhs - k / (k + 1.0) * se.luz(x, a + b)) <= 1e-7 * (1 + abs(x) + a + b) * (1 + k)


@given(x_, a_, k_, a_)
def test_friction_through_stiffness_eq12(z: float, z0: float, k: float, f: float) -> None:
    lhs = se.luz(k * se.luz(z, z0), f)
    mid = k * se.luz(se.luz(z, z0), f / k)
    rhs = k * se.luz(z, z0 + f / k)
    scale = k * (abs(z) + z0) + f
    assert close(lhs, mid, scale) and close(lhs, rhs, scale)


@given(x_, a_)
def test_tar_inverts_luz(x: float, a: float) -> None:
    assert close(se.luz(se.tar(x, a), a), x, scale=abs(x) + a)
    if abs(x) > a:
        assert close(se.tar(se.luz(x, a), a), x, scale=abs(x) + a)


def test_tar_at_zero_and_broadcasting() -> None:
    assert se.tar(0.0, 0.3) == 0.0
    out = se.luz(np.array([[-2.0], [0.5], [2.0]]), np.array([0.0, 1.0]))
    assert out.shape == (3, 2)
    np.testing.assert_array_equal(out, [[-2.0, -1.0], [0.5, 0.0], [2.0, 1.0]])


def test_negative_half_width_is_rejected() -> None:

    with pytest.raises(ValueError, match="a must be"):
        se.luz(1.0, -0.1)


def test_nan_passes_through_luz_and_tar_alike():
    x = np.array([np.nan, 0.05, 1.0, -1.0])
    np.testing.assert_array_equal(se.luz(x, 0.1), [np.nan, 0.0, 0.9, -0.9])
    np.testing.assert_allclose(se.tar(x, 0.1), [np.nan, 0.15, 1.1, -1.1], rtol=1e-15)
    assert np.isnan(se.luz(float("nan"), 0.1)) and np.isnan(se.tar(float("nan"), 0.1))


def test_kernel_luz_agrees_on_nan():
    from steer_env.physics import kernel

    assert np.isnan(kernel.luz_scalar(float("nan"), 0.1))
