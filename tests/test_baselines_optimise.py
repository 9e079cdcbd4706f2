"""The CMA-ES baseline: feasibility, exact re-simulation, ranking of misses, determinism."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from baselines.optimise import (
    MISS_OFFSET,
    OptimiseConfig,
    Problem,
    default_family,
    evaluate,
    make_spec,
    optimise,
    optimise_many,
    sample_rows,
)
from baselines.sinusoid import TwoPulse
from steer_env import CriterionParams, SteeringParams, simulate
from steer_env.batch import control_segments

TINY = OptimiseConfig(popsize=6, n_starts=2, max_generations=4, n_screen=12, patience=3,
                      min_restart_generations=2)


@pytest.fixture(scope="module")
def iso_opt():
    """One optimisation of the nominal ISO 3888-2 at its default speed (default budget)."""
    return optimise("iso3888-2")


def test_finds_feasible_signal_on_iso3888_2(iso_opt) -> None:
    r = iso_opt
    spec = make_spec("iso3888-2")
    assert r.spec.speed_kmh == spec.speed_kmh == 40.0
    assert r.feasible and r.failure is None and math.isfinite(r.jw)
    assert r.a_y_max <= spec.criterion.a_y_limit_mps2
    assert r.d_min > 0.0
    assert r.jw == pytest.approx(sum(r.terms.values()), rel=1e-12)
    # the precision term dominates (DESIGN.md 4: already ~21.6 centred in the first gate)
    assert r.terms["precision"] > 21.0
    assert r.miss == 0.0
    fam = default_family(spec)
    u = fam.encode(r.params[None, :])[0]
    assert np.all(u >= -1e-9) and np.all(u <= 1 + 1e-9)
    s = r.summary()
    json.dumps(s)  # JSON-able
    assert s["model"]["track"] == "iso3888-2"


def test_resimulation_reproduces_jw_exactly(iso_opt) -> None:
    r = iso_opt
    again = simulate(TwoPulse.from_array(r.params), track="iso3888-2", speed_kmh=40.0,
                     signal_dt=r.signal_dt, dt=r.dt)
    assert again.jw == r.jw
    assert again.terms == r.terms
    assert r.run is not None and r.run.jw == r.jw
    # and the same signal as sampled arrays through the batched evaluation
    spec = r.spec
    sig = sample_rows(default_family(spec), r.params[None, :],
                      control_segments([spec], r.signal_dt), r.signal_dt)
    assert evaluate(sig, [spec], r.signal_dt, r.dt).jw[0] == r.jw


def test_infeasible_ranked_by_how_far_they_miss(iso_opt) -> None:
    spec = iso_opt.spec
    fam = default_family(spec)
    x = np.repeat(iso_opt.params[None, :], 4, axis=0)
    x[:, 1] *= [1.0, 0.9, 0.6, 0.3]  # less and less first-pulse amplitude: into the obstacle
    x[:, 4] *= [1.0, 0.9, 0.6, 0.3]
    ev = evaluate(sample_rows(fam, x, control_segments([spec], 0.01), 0.01), [spec] * 4)
    assert ev.feasible[0] and not ev.feasible[1:].any()
    assert np.all(np.isinf(ev.jw[1:]))
    assert np.all(np.isfinite(ev.terms))
    rank = ev.rank_value
    assert rank[0] == ev.jw[0] < MISS_OFFSET < rank[1] < rank[2] < rank[3]
    assert np.all(np.diff(ev.miss[1:]) > 0)


def test_deterministic_and_independent_of_other_problems() -> None:
    spec_a = make_spec("iso3888-2")
    spec_b = make_spec("iso3888-2", steering=SteeringParams(freeplay_rad=0.05))
    pa = Problem(spec=spec_a, family=default_family(spec_a), seed=3)
    pb = Problem(spec=spec_b, family=default_family(spec_a), seed=4)
    alone = optimise_many([pa], TINY, resimulate=False)[0]
    again = optimise_many([pa], TINY, resimulate=False)[0]
    together = optimise_many([pb, pa], TINY, resimulate=False)[1]
    np.testing.assert_array_equal(alone.params, again.params)
    np.testing.assert_array_equal(alone.params, together.params)
    assert alone.evaluations == 12 + 2 * 6 * 4
    other_seed = optimise_many([Problem(spec=spec_a, family=pa.family, seed=5)], TINY,
                               resimulate=False)[0]
    assert not np.array_equal(other_seed.params, alone.params)


def test_leaves_numpy_global_rng_as_it_was_and_is_not_swayed_by_it() -> None:
    spec = make_spec("iso3888-2")
    pr = Problem(spec=spec, family=default_family(spec), seed=3)
    results = []
    for outer_seed in (1, 2):
        np.random.seed(outer_seed)  # noqa: NPY002 (the legacy global RNG cma draws from)
        expected = np.random.rand(3)  # noqa: NPY002
        np.random.seed(outer_seed)  # noqa: NPY002
        results.append(optimise_many([pr], TINY, resimulate=False)[0].params)
        np.testing.assert_array_equal(np.random.rand(3), expected)  # noqa: NPY002
    np.testing.assert_array_equal(results[0], results[1])


def test_given_start_is_never_lost(iso_opt) -> None:
    spec = iso_opt.spec
    fam = default_family(spec)
    u0 = fam.encode(iso_opt.params[None, :])
    r = optimise_many([Problem(spec=spec, family=fam, seed=1, x0=u0, sigma0=0.3)],
                      OptimiseConfig(popsize=6, n_starts=1, max_generations=2, n_screen=0),
                      resimulate=False)[0]
    assert r.feasible
    assert r.jw <= iso_opt.jw * (1 + 1e-9)


def test_nothing_feasible_is_reported_as_inf() -> None:
    # a_y <= 0.5 m/s^2 cannot carry the car 2.8 m sideways within ISO 3888-2's 20 m
    r = optimise("iso3888-2", criterion=CriterionParams(a_y_limit_mps2=0.5),
                 config=OptimiseConfig(popsize=4, n_starts=1, max_generations=2, n_screen=8))
    assert not r.feasible
    assert r.jw == math.inf and r.miss > 0.0 and r.failure is not None
    assert r.summary()["jw"] == "inf"
    assert all(math.isfinite(v) for v in r.terms.values())
    assert r.run is not None and r.run.jw == math.inf


def test_config_validation() -> None:
    with pytest.raises(ValueError, match="popsize"):
        OptimiseConfig(popsize=2)
    with pytest.raises(ValueError, match="multiple"):
        OptimiseConfig(signal_dt=0.0105)
    with pytest.raises(ValueError, match="integer"):
        OptimiseConfig(n_starts=1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="seed"):
        OptimiseConfig(seed=-1)


def test_cma_loads_without_matplotlib_and_scipy_stats_which_stay_importable() -> None:
    import subprocess
    import sys

    code = ("import sys\n"
            "from baselines.cma_instances import import_cma\n"
            "cma = import_cma()\n"
            "print(sorted(m for m in ('matplotlib', 'matplotlib.pyplot', 'scipy.stats')\n"
            "             if m in sys.modules))\n"
            "es = cma.CMAEvolutionStrategy([0.5, 0.5], 0.2, {'verbose': -9, 'seed': 3})\n"
            "es.tell(es.ask(), [1.0] * es.popsize)\n"
            "import matplotlib.figure\n"
            "print(type(sys.modules['matplotlib']).__name__)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split("\n")
    assert out[0] == "[]" and out[1] == "module"
