"""Environment throughput, side by side in one run: env steps per second.

- ``steer_env/ISO3888-2-Paper-v0`` through ``gymnasium.make`` (one env, default randomisation, rate
  actions; 20 Hz control = 50 substeps of 1 ms per step);
- highway-env ``lane-keeping-v0`` and Gymnasium ``Pendulum-v1`` through ``gymnasium.make``;
- the native vector env (``gymnasium.make_vec``, ``--num-envs`` sub-envs, the threaded kernel
  on ``--threads``: every core by default, for an idle machine; the library's default is
  serial, ``steer_env.threads``) and the stable-baselines3 adapter over the same kernel;
- the ceilings: the same workloads through ``LaneChangeCore`` alone (the one compiled call of
  a step, and the resets of the rows whose episodes ended; no env layer), which every front
  end runs, so no env layer can be faster than it.

Every env gets uniform random actions drawn in advance (before the clock starts) and is reset
whenever an episode ends (the resets are inside the timing). Each env is warmed up first (the
numba kernel compiles or loads its cache), then the measurements are interleaved over
``--rounds`` rounds; each figure is the median over the rounds with their range, and each ratio
the ratio of the medians.

    python benchmarks/bench_env.py
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

import steer_env  # noqa: F401  (registers the steer_env ids)

STEER_ID = "steer_env/ISO3888-2-Paper-v0"
CEILING_SINGLE = "ceiling: the single env's LaneChangeCore alone"
CEILING_VECTOR = "ceiling: the vector env's LaneChangeCore alone"


def single_runner(make: Callable[[], gym.Env], n: int, seed: int) -> Callable[[], float]:
    env = make()
    space = env.action_space
    lo, hi = space.low, space.high
    actions = np.random.default_rng(seed).uniform(lo, hi, (n, *space.shape)).astype(space.dtype)
    env.reset(seed=seed)
    for a in actions[: min(n, 200)]:  # warm-up
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()

    def run() -> float:
        env.reset(seed=seed)
        t0 = time.perf_counter()
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        return n / (time.perf_counter() - t0)

    return run


THREADS: int | str = "auto"  # --threads


def vector_runner(num_envs: int, n: int, seed: int) -> Callable[[], float]:
    venv = gym.make_vec(STEER_ID, num_envs=num_envs, num_threads=THREADS)
    actions = np.random.default_rng(seed).uniform(-1, 1, (n, num_envs, 1)).astype(np.float32)
    venv.reset(seed=seed)
    for a in actions[:5]:
        venv.step(a)

    def run() -> float:
        venv.reset(seed=seed)
        t0 = time.perf_counter()
        for a in actions:
            venv.step(a)
        return n * num_envs / (time.perf_counter() - t0)

    return run


def batch_runner(num_envs: int, n: int, seed: int) -> Callable[[], float]:
    """The env's (``num_envs`` = 1) or the vector env's workload through its
    ``LaneChangeCore`` alone: actions stored, the compiled step, ended rows reset."""
    env = gym.make(STEER_ID) if num_envs == 1 else gym.make_vec(STEER_ID, num_envs=num_envs,
                                                                num_threads=THREADS)
    core = env.unwrapped.core
    space = env.unwrapped.single_action_space if num_envs > 1 else env.action_space
    actions = np.random.default_rng(seed).uniform(space.low, space.high, (
        n, num_envs, *space.shape)).astype(space.dtype).reshape(n, num_envs)
    out = core.out
    one = np.ones(1, dtype=np.bool_)

    def run() -> float:
        env.reset(seed=seed)
        t0 = time.perf_counter()
        if num_envs == 1:  # scalar checks: numpy's per-call cost would dominate
            for a in actions:
                core.set_actions(a)
                core.step()
                if out[0, 1] or out[0, 2]:  # terminated or truncated
                    core.reset_rows(one)
        else:
            for a in actions:
                core.set_actions(a)
                core.step()
                ended = (out[:, 1] != 0.0) | (out[:, 2] != 0.0)
                if ended.any():
                    core.reset_rows(ended)
        return n * num_envs / (time.perf_counter() - t0)

    run()  # warm-up
    return run


def sb3_runner(num_envs: int, n: int, seed: int) -> Callable[[], float]:
    from steer_env.adapters.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(STEER_ID, n_envs=num_envs, seed=seed, num_threads=THREADS)
    actions = np.random.default_rng(seed).uniform(-1, 1, (n, num_envs, 1)).astype(np.float32)
    venv.reset()
    for a in actions[:5]:
        venv.step(a)

    def run() -> float:
        venv.seed(seed)
        venv.reset()
        t0 = time.perf_counter()
        for a in actions:
            venv.step(a)
        return n * num_envs / (time.perf_counter() - t0)

    return run


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--steps", type=int, default=50_000, help="steps of each single env")
    p.add_argument("--lane-keeping-steps", type=int, default=5_000,
                   help="steps of lane-keeping-v0 (about 100x slower)")
    p.add_argument("--num-envs", type=int, default=1024, help="sub-envs of the vector envs")
    p.add_argument("--vec-steps", type=int, default=100, help="steps of the vector envs")
    p.add_argument("--rounds", type=int, default=5, help="interleaved rounds (median reported)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-highway", action="store_true", help="skip lane-keeping-v0")
    p.add_argument("--no-sb3", action="store_true", help="skip the SB3 adapter")
    p.add_argument("--threads", default="auto",
                   help="num_threads of the vector envs: an integer or 'auto' (every core)")
    args = p.parse_args(argv)
    global THREADS
    THREADS = args.threads if args.threads == "auto" else int(args.threads)

    runners: dict[str, tuple[Callable[[], float], int]] = {}
    runners[f"{STEER_ID} (gymnasium.make)"] = (single_runner(
        lambda: gym.make(STEER_ID), args.steps, args.seed), 1)
    if not args.no_highway:
        import highway_env

        gym.register_envs(highway_env)
        runners["highway-env lane-keeping-v0 (gymnasium.make)"] = (single_runner(
            lambda: gym.make("lane-keeping-v0"), args.lane_keeping_steps, args.seed), 1)
    runners["Pendulum-v1 (gymnasium.make)"] = (single_runner(
        lambda: gym.make("Pendulum-v1"), args.steps, args.seed), 1)
    runners[f"{STEER_ID} native VectorEnv (make_vec)"] = (vector_runner(
        args.num_envs, args.vec_steps, args.seed), args.num_envs)
    runners[CEILING_SINGLE] = (batch_runner(1, args.steps, args.seed), 1)
    runners[CEILING_VECTOR] = (batch_runner(args.num_envs, args.vec_steps, args.seed),
                               args.num_envs)
    if not args.no_sb3:
        runners[f"{STEER_ID} SB3 VecEnv adapter"] = (sb3_runner(
            args.num_envs, args.vec_steps, args.seed), args.num_envs)

    rates: dict[str, list[float]] = {name: [] for name in runners}
    for _ in range(args.rounds):
        for name, (run, _) in runners.items():
            rates[name].append(run())
    med = {name: float(np.median(v)) for name, v in rates.items()}
    lk = med.get("highway-env lane-keeping-v0 (gymnasium.make)")
    pend = med["Pendulum-v1 (gymnasium.make)"]
    print(f"# env steps/s, median (range) of {args.rounds} interleaved rounds; "
          f"{os.cpu_count()} cores, vector envs' num_threads {THREADS}, "
          f"{platform.processor() or platform.machine()}")
    print("| env | envs | env steps/s | x lane-keeping-v0 | x Pendulum-v1 |")
    print("|-----|-----:|------------:|------------------:|--------------:|")
    for name, (_, n) in runners.items():
        v = med[name]
        x_lk = f"{v / lk:.1f}" if lk else "-"
        print(f"| {name} | {n} | {v:,.0f} ({min(rates[name]):,.0f}-{max(rates[name]):,.0f}) | "
              f"{x_lk} | {v / pend:.2f} |")
    single = med[f"{STEER_ID} (gymnasium.make)"]
    vec = med[f"{STEER_ID} native VectorEnv (make_vec)"]
    print()
    if lk:
        print(f"target single >= 20x lane-keeping-v0: {single / lk:.1f}x "
              f"({'met' if single >= 20 * lk else 'NOT met'})")
    print(f"target single >= 1.5x Pendulum-v1: {single / pend:.2f}x "
          f"({'met' if single >= 1.5 * pend else 'NOT met'})")
    print(f"target vector >= 1M env steps/s at {args.num_envs} envs: {vec:,.0f} "
          f"({'met' if vec >= 1e6 else 'NOT met'})")
    top, top_vec = med[CEILING_SINGLE], med[CEILING_VECTOR]
    print(f"\nceilings (no env layer): single {top:,.0f} steps/s = "
          + (f"{top / lk:.1f}x lane-keeping-v0, " if lk else "")
          + f"{top / pend:.2f}x Pendulum-v1; vector {top_vec:,.0f} steps/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
