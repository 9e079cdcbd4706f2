"""The Jw criterion (eq. 16, Table 1), its constraints, and numerical convergence."""

import numpy as np
import pytest

import steer_env as se
from baselines.sinusoid import TwoPulse
from experiments.cli.simulate import DEFAULT_SIGNALS
from steer_env.tracks import Segment, Track


def test_table1_weights():
    assert [se.table1_w3(v) for v in (40, 60, 80, 100, 120)] == [0.30, 0.40, 0.50, 0.75, 1.00]
    assert se.table1_w3(50) == pytest.approx(0.35)
    assert se.table1_w3(110) == pytest.approx(0.875)
    assert se.table1_w3(20) == 0.30 and se.table1_w3(150) == 1.00


def straight_track() -> Track:
    return Track("straight", (Segment(0.0, 20.0, -1.0, 1.2), Segment(30.0, 40.0, -1.2, 1.1)),
                 width_m=1.8, default_speed_kmh=40.0)


def test_jw_by_hand_on_a_constructed_case():
    """A steering-wheel triangle inside the freeplay: the wheels never move, the car runs
    straight, so every term is known in closed form."""
    sp = se.SteeringParams(freeplay_rad=0.1)
    track = straight_track()
    speed_kmh = 50.0
    amp, t_up = 0.08, 1.0

    def psi(t):
        t = np.asarray(t, dtype=float)
        return np.clip(amp * np.minimum(t / t_up, 2.0 - t / t_up), 0.0, None)

    r = se.simulate(psi, track=track, speed_kmh=speed_kmh, steering=sp)
    assert r.feasible and r.failure is None
    assert np.all(r.phi == 0.0) and np.all(r.a_y == 0.0)
    big_t = 40.0 / (speed_kmh / 3.6)  # nominal time: rear at 0 -> rear leaves x = 40
    w3 = se.table1_w3(speed_kmh)
    steering = 0.8 / big_t * (2 * (amp / t_up) ** 2 * t_up)
    # the car runs at y = 0.1 (centred in the first gate): its left side is 0.1 m from the
    # second gate's left edge, the tightest clearance of the run
    precision = 1.0 / (1.1 - 0.1 - 0.9) ** 2
    assert r.terms["steering"] == pytest.approx(steering, rel=1e-9)
    assert r.terms["precision"] == pytest.approx(precision, rel=1e-9)
    assert r.terms["comfort"] == 0.0 * w3
    assert r.jw == pytest.approx(steering + precision, rel=1e-9)
    assert r.nominal_time_s == pytest.approx(big_t)
    # the run ends when the whole body is past the last gate
    assert r.x[-1] - 4.6 / 2 > 40.0 and r.x[-2] - 4.6 / 2 <= 40.0 + 1e-9


def test_terms_match_the_recorded_trajectory():
    sig = TwoPulse(*DEFAULT_SIGNALS["iso3888-2"])
    r = se.simulate(sig, track="iso3888-2", speed_kmh=40.0)
    w3 = se.table1_w3(40.0)
    assert r.terms["comfort"] == pytest.approx(w3 * np.max(np.abs(r.a_y)) ** 2, rel=1e-12)
    # d is recorded at the substeps; the kernel also takes it where a corner crosses a gate end
    kappa2_recorded = 1.0 / np.min(r.d) ** 2
    assert kappa2_recorded <= r.terms["precision"] <= 1.02 * kappa2_recorded
    psid = np.diff(r.psi) / np.diff(r.t)
    steering = 0.8 / r.nominal_time_s * np.sum(psid**2 * np.diff(r.t))
    assert r.terms["steering"] == pytest.approx(steering, rel=1e-6)


def test_constraints_make_jw_infinite():
    sig = TwoPulse(*DEFAULT_SIGNALS["iso3888-2"])
    r = se.simulate(sig, criterion=se.CriterionParams(a_y_limit_mps2=2.0))
    assert r.failure == "lateral_acceleration" and r.jw == np.inf and not r.feasible
    assert np.isfinite(r.jw_raw) and r.a_y_excess_mps > 0
    straight = se.simulate(lambda t: 0.0 * np.asarray(t), track="iso3888-2")
    assert straight.failure == "boundary" and straight.jw == np.inf
    assert straight.penetration_ms > 0 and straight.violation >= straight.penetration_ms


def test_violation_measure_is_continuous_in_the_miss():
    base = np.array(DEFAULT_SIGNALS["iso3888-2"])
    viol = []
    for scale in (0.55, 0.6, 0.65):
        x = base.copy()
        x[1] *= scale
        x[4] *= scale
        viol.append(se.simulate(TwoPulse(*x)).violation)
    assert viol[0] > viol[1] > viol[2] > 0


# two-pulse signals (t1, A1, f1, t2, A2, f2) that are feasible with a margin on these models
CONVERGENCE_CASES = [
    ("iso3888-2", 0.0, 0.0, (0.456, 1.85, 0.415, 2.409, 1.33, 0.351)),
    ("iso3888-2", 0.02, 4.05, (0.456, 1.90, 0.415, 2.42, 1.45, 0.36)),
    ("iso3888-2", 0.0, 8.1, (0.456, 1.85, 0.415, 2.409, 1.33, 0.351)),
    ("iso3888-1", 0.02, 4.05, (0.500, 0.903, 0.408, 3.414, 0.700, 0.360)),
    ("overtaking", 0.0, 8.1, (0.453, 0.135, 0.197, 12.931, 0.133, 0.195)),
]


@pytest.mark.parametrize("track, freeplay, friction, signal", CONVERGENCE_CASES)
def test_substep_convergence(track, freeplay, friction, signal):
    """Halving the physics substep changes Jw by less than 0.5 %."""
    sp = se.SteeringParams(freeplay_rad=freeplay, friction_nm=friction)
    runs = [se.simulate(TwoPulse(*signal), track=track, steering=sp, dt=dt, signal_dt=0.01)
            for dt in (1e-3, 5e-4)]
    assert all(r.feasible for r in runs)
    a, b = (r.jw for r in runs)
    assert abs(a - b) / b < 0.005
    for key in ("steering", "precision", "comfort"):
        assert abs(runs[0].terms[key] - runs[1].terms[key]) <= 0.005 * b


def test_failure_time_is_the_first_violation():
    straight = se.simulate(lambda t: 0.0 * np.asarray(t), track="iso3888-2", speed_kmh=40.0)
    # the car runs straight at y = 0: its left corners hit gate 3 (right edge 2.115 m) at once
    assert straight.failure == "boundary"
    assert straight.failure_time_s == pytest.approx((25.5 - 4.6) / (40 / 3.6), abs=2e-3)
    assert straight.t[-1] > straight.failure_time_s  # simulated on after the breach
    assert straight.failure_progress == pytest.approx(20.9 / 61.0, abs=1e-3)


def test_oversized_records_are_refused():
    with pytest.raises(ValueError, match="record=False"):
        se.simulate_batch(np.zeros((20000, 10)), [se.make_run_spec("overtaking")] * 20000,
                          record=True)
