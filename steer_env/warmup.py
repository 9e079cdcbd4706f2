"""Build numba's cache ahead of first use: ``python -m steer_env.warmup`` (``steer-env warmup``).

numba compiles the kernel on first use and caches the machine code on disk, where every later
process loads it (``steer_env.compile_notice``). ``warmup()`` makes each compiled entry point
run once, so a CI job or a Docker image build pays the compile instead of the first user:

- the single env (``kernel.init_serial``, ``step.observe_reset``, ``step.env_step_rows``);
- the vector env and the SB3 adapter from ``lanes.MIN_LANES`` sub-envs
  (``step.actions_to_inputs``, ``lanes.run_lanes_serial``, ``step.post_step``);
- ``simulate`` / ``simulate_batch`` (``kernel.run_serial`` below ``lanes.MIN_LANES`` runs,
  ``lanes.run_lanes_serial`` from there: the optimiser's and the grid's batches);
- with ``threaded=True`` also the threaded kernel's (``lanes.run_lanes_parallel``,
  ``step.post_step_parallel``), which only ``num_threads`` > 1 reaches
  (``steer_env.threads``).

Every model, excitation, track and reward mode runs through these same functions (numba
compiles one version per argument types, and those never change), so nothing else compiles
later. The cache lives in ``__pycache__`` beside the sources, or in ``$NUMBA_CACHE_DIR``.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence


def _single_env() -> None:
    import numpy as np

    from steer_env.envs.lane_change import LaneChangeEnv

    env = LaneChangeEnv()
    env.reset(seed=0)
    env.step(np.zeros(1, dtype=np.float32))


def _vector_env(num_threads: int | None = None) -> None:
    import numpy as np

    from steer_env.envs.vector import LaneChangeVectorEnv

    n = 8
    venv = LaneChangeVectorEnv(num_envs=n, num_threads=num_threads)
    venv.reset(seed=0)
    venv.step(np.zeros((n, 1), dtype=np.float32))


def _batch(rows: int, num_threads: int | None = None) -> None:
    import numpy as np

    from steer_env.simulate import make_run_spec, simulate_batch

    simulate_batch(np.zeros((rows, 3)), [make_run_spec("iso3888-2")] * rows, signal_dt=0.01,
                   record=False, num_threads=num_threads)


def steps(threaded: bool = False) -> list[tuple[str, Callable[[], None]]]:
    """(what, how) of every warm-up step."""
    out: list[tuple[str, Callable[[], None]]] = [
        ("single env (init_serial, observe_reset, env_step_rows)", _single_env),
        ("vector env / SB3 adapter (actions_to_inputs, run_lanes_serial, post_step)",
         _vector_env),
        ("simulate, one run (run_serial)", lambda: _batch(1)),
        ("simulate_batch (run_lanes_serial, shared with the vector env)", lambda: _batch(8)),
    ]
    if threaded:
        out += [("threaded vector env (run_lanes_parallel, post_step_parallel)",
                 lambda: _vector_env(num_threads=2))]
    return out


def warmup(threaded: bool = False, out: Callable[[str], object] | None = print) -> float:
    """Compile (or load from the cache) every entry point; returns the seconds it took.
    ``out``: where the progress lines go (None: nowhere)."""
    from steer_env import threads

    if threaded and threads.resolve("auto") < 2:
        raise ValueError("threaded=True needs numba's pool to have 2 threads or more "
                         "(NUMBA_NUM_THREADS >= 2 on a machine with 2 cores or more)")
    t0 = time.perf_counter()
    for what, run in steps(threaded):
        t = time.perf_counter()
        run()
        if out is not None:
            out(f"steer_env warmup: {what}: {time.perf_counter() - t:.1f} s")
    total = time.perf_counter() - t0
    if out is not None:
        out(f"steer_env warmup: done in {total:.1f} s; numba's cache is built (later processes "
            "load it)")
    return total


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--threaded", action="store_true",
                   help="also compile the threaded kernel (what num_threads > 1 or "
                   "STEER_ENV_NUM_THREADS uses)")


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m steer_env.warmup",
                                description=__doc__.split("\n")[0])
    add_arguments(p)
    args = p.parse_args(argv)
    try:
        warmup(threaded=args.threaded)
    except ValueError as exc:
        print(f"steer_env warmup: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
