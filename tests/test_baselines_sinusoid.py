"""The signal families: shapes, bounds, encode/decode, sequences."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines.optimise import make_spec
from baselines.sinusoid import (
    Hold,
    Lobe,
    PulseSequence,
    SequenceFamily,
    SignalBounds,
    TwoPulse,
    TwoPulseFamily,
    sequence_samples,
    two_pulse_samples,
)

BOUNDS = {name: SignalBounds.for_spec(make_spec(name)) for name in
          ("iso3888-2", "iso3888-1", "overtaking")}
unit6 = st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6)


def test_two_pulse_shape() -> None:
    sig = TwoPulse(0.5, 1.5, 0.4, 4.0, 1.0, 0.5)
    # zero before, between and after the pulses
    assert np.all(sig(np.array([0.0, 0.49, 3.01, 3.99, 6.01, 20.0])) == 0.0)
    # first pulse: left lobe of amplitude A1 peaking a quarter period in, then right lobe
    assert sig(0.5 + 0.25 / 0.4) == pytest.approx(1.5)
    assert sig(0.5 + 0.75 / 0.4) == pytest.approx(-1.5)
    # second pulse is of opposite sign: right first
    assert sig(4.0 + 0.25 / 0.5) == pytest.approx(-1.0)
    assert sig(4.0 + 0.75 / 0.5) == pytest.approx(1.0)
    # each full-period pulse has zero mean: the wheel returns, the heading change cancels
    t = np.linspace(0.0, 8.0, 800001)
    assert float(np.sum(sig(t)) * (t[1] - t[0])) == pytest.approx(0.0, abs=1e-6)
    assert sig.end_s == pytest.approx(6.0)
    assert sig.hold_s == pytest.approx(1.0)


def test_two_pulse_vectorised_matches_scalar() -> None:
    x = np.array([[0.5, 1.5, 0.4, 4.0, 1.0, 0.5], [0.1, 0.2, 1.0, 0.6, 0.3, 2.0]])
    t = np.linspace(0.0, 7.0, 301)
    batch = two_pulse_samples(x, t)
    assert batch.shape == (2, 301)
    for i in range(2):
        np.testing.assert_array_equal(batch[i], TwoPulse.from_array(x[i])(t))
        assert float(TwoPulse.from_array(x[i])(float(t[7]))) == batch[i, 7]


def test_two_pulse_rejects_bad_values() -> None:
    with pytest.raises(ValueError, match="f1_hz"):
        TwoPulse(0.5, 1.0, 0.0, 3.0, 1.0, 0.5)
    with pytest.raises(ValueError, match="6 parameters"):
        TwoPulse.from_array([1.0, 2.0])


@settings(max_examples=200, deadline=None)
@given(u=unit6, name=st.sampled_from(sorted(BOUNDS)))
def test_two_pulse_family_respects_bounds(u: list[float], name: str) -> None:
    b = BOUNDS[name]
    fam = TwoPulseFamily(b)
    t1, a1, f1, t2, a2, f2 = fam.decode(np.array(u))[0]
    eps = 1e-9
    assert -eps <= t1 <= b.t_start_max_s + eps
    for a in (a1, a2):
        assert b.amplitude_min_rad - eps <= a <= b.amplitude_max_rad + eps
    for f in (f1, f2):
        assert b.freq_min_hz * (1 - eps) <= f <= b.freq_max_hz * (1 + eps)
    # the second pulse never starts before the first's positive lobe has ended, nor after a
    # hold of hold_max
    assert t2 >= t1 + 0.5 / f1 - eps
    assert t2 <= t1 + 1.0 / f1 + b.hold_max_s + eps
    # encode inverts decode
    np.testing.assert_allclose(fam.encode([[t1, a1, f1, t2, a2, f2]])[0], u, atol=1e-9)
    # the signal is bounded by the amplitudes (they add only where the pulses overlap)
    t = np.linspace(0.0, t2 + 1.0 / f2 + 1.0, 4001)
    psi = fam.samples([[t1, a1, f1, t2, a2, f2]], t)[0]
    assert np.max(np.abs(psi)) <= a1 + a2 + eps
    if t2 >= t1 + 1.0 / f1:
        assert np.max(np.abs(psi)) <= max(a1, a2) + eps


def test_family_clips_outside_the_cube() -> None:
    fam = TwoPulseFamily(BOUNDS["iso3888-2"])
    np.testing.assert_array_equal(fam.decode([[-1.0, 2.0, -3.0, 5.0, 1.5, -0.5]]),
                                  fam.decode([[0.0, 1.0, 0.0, 1.0, 1.0, 0.0]]))


def test_bounds_grow_with_dead_zone_and_shrink_with_speed() -> None:
    from steer_env import SteeringParams

    nominal = SignalBounds.for_spec(make_spec("iso3888-2"))
    loose = SignalBounds.for_spec(make_spec("iso3888-2", steering=SteeringParams(
        freeplay_rad=0.1, friction_nm=8.1)))
    fast = SignalBounds.for_spec(make_spec("iso3888-2", 80.0))
    assert loose.amplitude_max_rad > nominal.amplitude_max_rad
    assert fast.amplitude_max_rad < nominal.amplitude_max_rad
    # a pulse as long as the whole manoeuvre is the slowest allowed
    assert nominal.freq_min_hz == pytest.approx(1.0 / make_spec("iso3888-2").nominal_time_s)


def test_sequence_equals_two_pulse() -> None:
    tp = TwoPulse(0.4, 1.2, 0.45, 3.5, 0.9, 0.6)
    seq = tp.as_sequence()
    assert seq.pattern == "LLHLL"
    t = np.linspace(0.0, 8.0, 8001)
    np.testing.assert_allclose(seq(t), tp(t), atol=1e-12)
    assert seq.end_s == pytest.approx(tp.end_s)
    back = PulseSequence.from_array(seq.pattern, seq.as_array())
    np.testing.assert_array_equal(back(t), seq(t))


def test_overlapping_two_pulse_is_not_a_sequence() -> None:
    with pytest.raises(ValueError, match="overlap"):
        TwoPulse(0.4, 1.2, 0.45, 1.0, 0.9, 0.6).as_sequence()


def test_sequence_pieces_and_continuity() -> None:
    seq = PulseSequence(1.0, (Lobe(0.5, 2.0), Hold(1.0), Lobe(0.25, -1.0), Lobe(0.25, 1.0)))
    assert seq(0.99) == 0.0
    assert seq(1.25) == pytest.approx(2.0)          # peak of the first lobe
    assert seq(np.array([1.6, 2.4])).tolist() == [0.0, 0.0]   # the hold
    assert seq(2.625) == pytest.approx(-1.0)
    assert seq(2.875) == pytest.approx(1.0)
    assert seq(3.01) == 0.0
    t = np.arange(0.0, 4.0, 1e-4)
    psi = seq(t)
    # continuous: a step of 1e-4 s never jumps by more than max slope * step
    max_slope = np.pi * 2.0 / 0.5
    assert np.max(np.abs(np.diff(psi))) <= max_slope * 1e-4 * 1.001
    with pytest.raises(TypeError):
        PulseSequence(0.0, (1.0,))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="pattern"):
        sequence_samples("LXH", np.zeros((1, 4)), t)


@settings(max_examples=100, deadline=None)
@given(u=st.lists(st.floats(0.0, 1.0), min_size=8, max_size=8))
def test_sequence_family_bounds_and_signs(u: list[float]) -> None:
    b = BOUNDS["iso3888-1"]
    fam = SequenceFamily(b, "LLHL", signs=(1, -1, 1))
    assert fam.dim == 8
    x = fam.decode(np.array(u))[0]
    d_lo, d_hi = 0.5 / b.freq_max_hz, 0.5 / b.freq_min_hz
    assert 0.0 <= x[0] <= b.t_start_max_s
    for k, sign in ((1, 1), (3, -1), (6, 1)):
        assert d_lo * (1 - 1e-9) <= x[k] <= d_hi * (1 + 1e-9)
        assert np.sign(x[k + 1]) == sign
        assert b.amplitude_min_rad * (1 - 1e-9) <= abs(x[k + 1]) <= b.amplitude_max_rad * (
            1 + 1e-9)
    assert 0.0 <= x[5] <= b.hold_max_s
    seq = fam.signal(x)
    assert seq.pattern == "LLHL"
    t = np.linspace(0.0, seq.end_s + 1.0, 2001)
    assert np.max(np.abs(seq(t))) <= b.amplitude_max_rad * (1 + 1e-9)
    free = SequenceFamily(b, "LL")
    xs = free.decode(np.array([[0.5, 0.5, 0.0, 0.5, 1.0]]))[0]
    assert xs[2] == pytest.approx(-b.amplitude_max_rad) and xs[4] == pytest.approx(
        b.amplitude_max_rad)
    with pytest.raises(ValueError, match="signs"):
        SequenceFamily(b, "LL", signs=(1,))
