"""The env's share of an SB3 learner's wall time: the shipped PPO (and SAC) settings on a v1 id,
one torch and one numba thread, with the time spent inside the VecEnv's ``step`` / ``reset``
measured around the adapter (everything else is the learner: rollout bookkeeping, the policy's
forward passes and the gradient updates), and of it the time in ``LaneChangeCore.step`` (the
one compiled call of a step: actions, kernel, reward, observation), which any env layer pays,
so its share is the floor of the env's. A throwaway VecEnv is stepped first, so that numba's
compiling (or loading its cache) stays out of the timing.

    python benchmarks/bench_training.py --timesteps 50000
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

from agents.config import load_config


def _clocked(fn: Callable[..., Any], clock: list[float], k: int) -> Callable[..., Any]:
    """``fn``, its wall time added to ``clock[k]`` at every call."""
    def timed(*args: Any, **kwargs: Any) -> Any:
        t = time.perf_counter()
        out = fn(*args, **kwargs)
        clock[k] += time.perf_counter() - t
        return out
    return timed


def _timed_env(venv: Any, clock: list[float]) -> Any:
    """Wrap the adapter's step_wait / reset so that their wall time adds up in ``clock[0]``,
    and its batch's compiled step so that its time adds up in ``clock[1]``."""
    venv.step_wait = _clocked(venv.step_wait, clock, 0)
    venv.reset = _clocked(venv.reset, clock, 0)
    venv.core.step = _clocked(venv.core.step, clock, 1)
    return venv


def measure(algo: str, env_id: str, timesteps: int) -> dict[str, float]:
    import numba
    import numpy as np
    import torch
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from agents.config import algo_class
    from steer_env.adapters.sb3 import make_sb3_vec_env

    torch.set_num_threads(1)
    numba.set_num_threads(1)
    cfg = load_config(algo, env_id)
    warm = make_sb3_vec_env(env_id, n_envs=cfg.n_envs, seed=0)  # numba compiles or loads here
    warm.reset()
    warm.step(np.zeros((cfg.n_envs, *warm.action_space.shape), warm.action_space.dtype))
    warm.close()
    clock = [0.0, 0.0]
    raw = _timed_env(make_sb3_vec_env(env_id, n_envs=cfg.n_envs, seed=0), clock)
    venv = VecNormalize(VecMonitor(raw), norm_obs=cfg.normalize in (True, "obs"),
                        norm_reward=cfg.normalize in (True, "reward"))
    model = algo_class(algo)(cfg.policy, venv, seed=0, device="cpu", **cfg.algo_kwargs)
    t0 = time.perf_counter()
    model.learn(total_timesteps=timesteps)
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "env_s": clock[0], "steps_per_s": model.num_timesteps / wall,
            "env_share": clock[0] / wall, "step_share": clock[1] / wall,
            "learner_us": (wall - clock[0]) / model.num_timesteps * 1e6}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env-id", default="steer_env/Overtaking-v2")
    p.add_argument("--timesteps", type=int, default=50_000)
    p.add_argument("--algos", nargs="+", default=["ppo", "sac"])
    args = p.parse_args()
    print(f"{args.env_id}, {args.timesteps:,} timesteps, shipped hyperparameters, 1 thread")
    print("| algo | wall [s] | env steps/s | env time [s] | env share | of which the compiled "
          "step | learner [us per env step] |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for algo in args.algos:
        m = measure(algo, args.env_id, args.timesteps)
        print(f"| {algo} | {m['wall_s']:.1f} | {m['steps_per_s']:,.0f} | {m['env_s']:.2f} | "
              f"{m['env_share']:.1%} | {m['step_share']:.1%} | {m['learner_us']:.0f} |",
              flush=True)


if __name__ == "__main__":
    main()
