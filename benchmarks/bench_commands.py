"""Command latency, side by side in one run: wall time of fresh interpreters.

- ``import steer_env`` against a bare interpreter (``pass``) and ``import gymnasium`` (which
  registering the ids needs), so its own share shows;
- ``steer-env optimise --track iso3888-2`` (warm numba cache), whole process, and net of the
  bare interpreter;
- a single env's first ``reset`` and ``step`` with an empty numba cache (``NUMBA_CACHE_DIR`` a
  new temporary directory each time, so the user's cache is left alone): what a new install
  waits for once (``--cold-repeat`` runs).

Each figure is the median and range over ``--repeat`` runs, interleaved.

    python benchmarks/bench_commands.py
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable

import numpy as np

CASES = {
    "python -c pass": [sys.executable, "-c", "pass"],
    "import gymnasium": [sys.executable, "-c", "import gymnasium"],
    "import steer_env": [sys.executable, "-c", "import steer_env"],
}


FIRST_STEP = ("import gymnasium as gym, numpy as np, steer_env; "
              "env = gym.make('steer_env/ISO3888-2-v1'); env.reset(seed=0); "
              "env.step(np.zeros(1, np.float32))")


def wall(cmd: list[str], env: dict[str, str] | None = None) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    return time.perf_counter() - t0


def cold_wall() -> float:
    """A single env's first reset and step in a fresh process with an empty numba cache."""
    with tempfile.TemporaryDirectory() as cache:
        return wall([sys.executable, "-c", FIRST_STEP], {**os.environ, "NUMBA_CACHE_DIR": cache})


def count(lowest: int) -> Callable[[str], int]:
    """An argparse type: an integer >= ``lowest``."""
    def parse(text: str) -> int:
        n = int(text)
        if n < lowest:
            raise argparse.ArgumentTypeError(f"{n} is below {lowest}")
        return n
    return parse


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--repeat", type=count(1), default=7)
    p.add_argument("--optimise-repeat", type=count(1), default=3)
    p.add_argument("--cold-repeat", type=count(0), default=1, help="0: leave the case out")
    args = p.parse_args()
    out = tempfile.mkdtemp()
    cases = dict(CASES)
    cases["steer-env optimise --track iso3888-2"] = [
        sys.executable, "-m", "experiments.cli", "optimise", "--track", "iso3888-2",
        "--no-progress", "--out-dir", out]
    wall(cases["steer-env optimise --track iso3888-2"])  # warm the numba cache
    times: dict[str, list[float]] = {k: [] for k in cases}
    for rep in range(args.repeat):
        for name, cmd in cases.items():
            if name.startswith("steer-env") and rep >= args.optimise_repeat:
                continue
            times[name].append(wall(cmd))
    cold = "single env's first reset + step, empty numba cache"
    if args.cold_repeat:
        times[cold] = [cold_wall() for _ in range(args.cold_repeat)]
    base = float(np.median(times["python -c pass"]))
    print(f"# wall time of a fresh process [s], median (range) of the repeats; bare interpreter "
          f"{base:.3f} s")
    print("| command | wall [s] | net of the interpreter [s] |")
    print("|---|---:|---:|")
    for name, v in times.items():
        med = float(np.median(v))
        print(f"| {name} | {med:.3f} ({min(v):.3f}-{max(v):.3f}) | {med - base:.3f} |")


if __name__ == "__main__":
    main()
