"""First use: how long numba's compile makes a new install wait, case by case.

Each case runs in a fresh interpreter with an empty numba cache (``NUMBA_CACHE_DIR`` a new
temporary directory, so the user's cache is left alone), then again with the cache that run
left (what every later process pays: loading it):

- a single env's first ``reset`` and ``step`` (``gymnasium.make``, the v2 id);
- the native vector env's (``gymnasium.make_vec``, 16 sub-envs), serial (the default);
- the same with ``num_threads=2`` (the threaded kernel: what 16 sub-envs compiled by default
  before issue 24);
- ``simulate_batch`` of 8 runs (the open-loop API, ``KernelBatch``);
- ``python -m steer_env.warmup`` (every compiled entry point of the default paths; what
  ``steer-env warmup`` runs).

Wall time and the child's CPU time (user + system) of each, so that a loaded machine shows
where the wall time went; the compile message (``steer_env.compile_notice``) is counted on
stderr.

    python benchmarks/bench_first_use.py
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time

SINGLE = ("import gymnasium as gym, numpy as np, steer_env; "
          "env = gym.make('steer_env/ISO3888-2-v2'); env.reset(seed=0); "
          "env.step(np.zeros(1, np.float32))")
VECTOR = ("import gymnasium as gym, numpy as np, steer_env; "
          "env = gym.make_vec('steer_env/ISO3888-2-v2', num_envs=16{}); env.reset(seed=0); "
          "env.step(np.zeros((16, 1), np.float32))")
BATCH = ("import numpy as np, steer_env as se; "
         "se.simulate_batch(np.zeros((8, 700)), [se.make_run_spec('iso3888-2')] * 8, "
         "signal_dt=0.01, record=False)")
CASES = {
    "single env: first reset + step": ["-c", SINGLE],
    "make_vec(16): first reset + step (serial)": ["-c", VECTOR.format("")],
    "make_vec(16, num_threads=2): first reset + step": ["-c", VECTOR.format(", num_threads=2")],
    "simulate_batch(8 runs)": ["-c", BATCH],
    "python -m steer_env.warmup": ["-m", "steer_env.warmup"],
}


def run(args: list[str], cache: str | None) -> tuple[float, float, int]:
    """(wall s, child CPU s, lines of the compile message) of one fresh interpreter, with
    ``cache`` as numba's cache directory (None: numba's own, beside the sources)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    env = {**os.environ, **({"NUMBA_CACHE_DIR": cache} if cache is not None else {})}
    res = subprocess.run([sys.executable, *args], capture_output=True, text=True, check=True,
                         env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    notices = sum("compiling" in line for line in res.stderr.splitlines())
    return wall, cpu, notices


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--cases", nargs="+", default=None, metavar="N",
                   help="indices of the cases to run (0-based; default: all)")
    p.add_argument("--user-cache", action="store_true",
                   help="no empty-cache run: each case once with numba's own cache (quick)")
    args = p.parse_args(argv)
    names = list(CASES)
    chosen = names if args.cases is None else [names[int(i)] for i in args.cases]
    load = os.getloadavg()[0]
    print(f"# first use from an empty numba cache, then from the cache it left; "
          f"{os.cpu_count()} cores, load average {load:.2f} at the start")
    print("| case | empty cache: wall [s] | CPU [s] | compile messages | cached: wall [s] |"
          " CPU [s] |")
    print("|---|---:|---:|---:|---:|---:|")
    for name in chosen:
        if args.user_cache:
            warm = run(CASES[name], None)
            print(f"| {name} | - | - | - | {warm[0]:.2f} | {warm[1]:.2f} |", flush=True)
            continue
        with tempfile.TemporaryDirectory() as cache:
            cold = run(CASES[name], cache)
            warm = run(CASES[name], cache)
        print(f"| {name} | {cold[0]:.1f} | {cold[1]:.1f} | {cold[2]} | {warm[0]:.2f} | "
              f"{warm[1]:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
