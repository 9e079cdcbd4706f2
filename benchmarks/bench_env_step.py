"""Where one single-env step's time goes: ``steer_env/ISO3888-2-v0`` (20 Hz, 50 substeps a step).

- the wrapped step (``gymnasium.make``) and the bare env's;
- ``LaneChangeBatch.step`` while the episode runs (kernel, reward, observation: one compiled
  call), and after it ended (the kernel does nothing: the call's own cost);
- the action check, the info dict, the observation copy and a reset;
- numba's cost per array argument of a compiled call (a trivial function of 22 arrays, the
  env step's count, against one of 4).

Each figure is the median of ``--repeat`` timings [us per call].

    python benchmarks/bench_env_step.py
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np
from numba import njit

import steer_env  # noqa: F401  (registers the ids)

ENV_ID = "steer_env/ISO3888-2-v0"


@njit
def _args22(a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14, a15, a16, a17,
            a18, a19, a20, a21):
    return a0[0]


@njit
def _args4(a0, a1, a2, a3):
    return a0[0]


def per_call_us(f: Callable[[], object], n: int) -> float:
    f()
    t0 = time.perf_counter()
    for _ in range(n):
        f()
    return (time.perf_counter() - t0) / n * 1e6


def live_step_us(env: gym.Env, episodes: int) -> float:
    """Mean wall time of ``LaneChangeBatch.step`` over whole episodes (zero actions)."""
    core = env.unwrapped._core
    a = np.zeros(1, np.float32)
    total, n = 0.0, 0
    for ep in range(episodes):
        env.reset(seed=ep)
        while True:
            core.set_actions(a)
            t0 = time.perf_counter()
            core.step()
            total += time.perf_counter() - t0
            n += 1
            if core.out[0, 1] or core.out[0, 2]:  # terminated or truncated
                break
    return total / n * 1e6


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--calls", type=int, default=20_000)
    args = p.parse_args()
    wrapped = gym.make(ENV_ID)
    bare = wrapped.unwrapped
    core = bare._core
    a = np.zeros(1, np.float32)

    def step(env: gym.Env) -> Callable[[], None]:
        def run() -> None:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        return run

    arrays = [np.zeros(3) for _ in range(22)]
    rows: dict[str, list[float]] = {k: [] for k in (
        "step through gymnasium.make", "bare env step", "LaneChangeBatch.step, episode running",
        "LaneChangeBatch.step, episode ended (no substeps)", "set_actions", "info dict",
        "observation copy", "reset",
        "compiled call of 22 arrays", "compiled call of 4 arrays")}
    for _ in range(args.repeat):
        wrapped.reset(seed=0)
        rows["step through gymnasium.make"].append(per_call_us(step(wrapped), args.calls))
        bare.reset(seed=0)
        rows["bare env step"].append(per_call_us(step(bare), args.calls))
        rows["LaneChangeBatch.step, episode running"].append(live_step_us(wrapped, 100))
        for _ in range(400):  # run the episode out: the kernel then skips the row
            core.set_actions(a)
            core.step()
        rows["LaneChangeBatch.step, episode ended (no substeps)"].append(
            per_call_us(core.step, args.calls))
        rows["set_actions"].append(per_call_us(lambda: core.set_actions(a), args.calls))
        rows["reset"].append(per_call_us(lambda: bare.reset(), args.calls // 20))
        v = core.out[0].tolist()
        rows["info dict"].append(per_call_us(lambda v=v: core.info_row(0, v), args.calls))
        rows["observation copy"].append(per_call_us(lambda: core.obs[0].copy(), args.calls))
        rows["compiled call of 22 arrays"].append(per_call_us(lambda: _args22(*arrays),
                                                              args.calls))
        rows["compiled call of 4 arrays"].append(per_call_us(lambda: _args4(*arrays[:4]),
                                                             args.calls))
    print(f"# {ENV_ID}: us per call, median (range) of {args.repeat} repeats")
    print("| part | us | range |")
    print("|---|---:|---:|")
    for name, v in rows.items():
        print(f"| {name} | {np.median(v):.2f} | {min(v):.2f}-{max(v):.2f} |")
    per_arg = (np.median(rows["compiled call of 22 arrays"])
               - np.median(rows["compiled call of 4 arrays"])) / 18 * 1e3
    print(f"\nnumba's cost per array argument: {per_arg:.0f} ns")


if __name__ == "__main__":
    main()
