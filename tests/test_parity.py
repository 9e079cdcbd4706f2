"""One kernel: batch rows equal single runs bitwise; serial and parallel paths agree."""

import numpy as np
import pytest

import steer_env as se
from baselines.sinusoid import TwoPulse
from experiments.cli.simulate import DEFAULT_SIGNALS
from steer_env.batch import KernelBatch, RunSpec
from steer_env.physics import kernel, layout
from steer_env.tracks import iso3888_2

FIELDS = ("t", "psi", "psi_dot", "phi", "phi_dot", "x", "y", "yaw", "v_y", "yaw_rate", "a_y",
          "d", "m_phi")


def test_batch_rows_equal_single_runs_bitwise():
    base = np.array(DEFAULT_SIGNALS["iso3888-2"])
    sigs = [TwoPulse(*(base * s)) for s in (1.0, 0.97, 1.03, 0.9)]
    params = [se.SteeringParams(freeplay_rad=f, friction_nm=m)
              for f, m in ((0, 0), (0.05, 4.05), (0.1, 8.1), (0.02, 1.0))]
    speeds = [40.0, 42.0, 38.0, 40.0]
    specs = [se.make_run_spec("iso3888-2", v, steering=p)
             for p, v in zip(params, speeds, strict=True)]
    br = se.simulate_batch(sigs, specs)
    for i in range(len(sigs)):
        one = se.simulate(sigs[i], track="iso3888-2", speed_kmh=speeds[i], steering=params[i])
        row = br.run(i)
        assert row.jw == one.jw or (np.isinf(row.jw) and np.isinf(one.jw))
        assert row.terms == one.terms and row.failure == one.failure
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(row, f), getattr(one, f), err_msg=f)


def test_serial_and_parallel_kernels_agree_bitwise():
    rng = np.random.default_rng(3)
    track = iso3888_2()
    b = 96
    specs = [RunSpec(steering=se.SteeringParams(freeplay_rad=rng.uniform(0, 0.1),
                                                friction_nm=rng.uniform(0, 8.1)),
                     track=track, speed_kmh=rng.uniform(35, 45), stop_on_violation=bool(i % 2))
             for i in range(b)]
    t = np.arange(1, 121) * 0.05
    u = 1.5 * np.sin(np.pi * t)[None, :] * rng.uniform(0.8, 1.2, (b, 1))
    out = []
    for run in (kernel.run_serial, kernel.run_parallel):
        batch = KernelBatch(specs)
        rec = np.zeros((b, u.shape[1] + 1, layout.NREC))
        run(batch.S, batch.P, batch.SEG, batch.NSEG, u, 50, 1e-3, rec, True)
        out.append((batch.S.copy(), rec))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])


def test_stepping_in_pieces_equals_one_call():
    """An env steps one control segment at a time: the same trajectory as one long call."""
    spec = RunSpec(steering=se.SteeringParams(freeplay_rad=0.05, friction_nm=4.05),
                   track=iso3888_2(), speed_kmh=40.0)
    u = 1.4 * np.sin(np.pi * np.arange(1, 101) * 0.05)[None, :]
    whole = KernelBatch([spec])
    whole.step(u, 50)
    pieces = KernelBatch([spec])
    for k in range(u.shape[1]):
        pieces.step(u[:, k : k + 1], 50)
    np.testing.assert_array_equal(whole.S, pieces.S)


def test_reset_with_initial_steering_angle_equals_simulate():
    """``KernelBatch.reset(psi0_rad=...)`` starts the ramp where a sampled signal starts."""
    spec = RunSpec(track=iso3888_2(), speed_kmh=40.0)
    samples = 0.2 + 1.2 * np.sin(np.pi * np.arange(0, 121) * 0.05)
    kb = KernelBatch([spec, spec])
    kb.reset(psi0_rad=np.full(2, samples[0]))
    kb.step(np.tile(samples[1:], (2, 1)), 50)
    ref = se.simulate(samples, track="iso3888-2", speed_kmh=40.0, signal_dt=0.05)
    assert kb.jw_so_far()[0] == ref.jw_raw and kb.S[0, layout.S_PSI] == ref.psi[-1]
    with pytest.raises(ValueError, match="psi0_rad"):
        kb.reset(psi0_rad=np.zeros(3))
