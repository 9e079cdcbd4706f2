"""Two training-like processes side by side: each one's env steps/s against one process alone.

The normal multi-seed case: two trainings on a machine's cores at once. Each process is a
training loop's env side, with the library's defaults: ``gymnasium.make_vec`` of the
benchmark's id with ``--num-envs`` sub-envs (16, the shipped PPO's), stepped with actions from
a small policy (a 64x64 tanh MLP in NumPy on the observations, no torch: the env's threads are
what is measured). ``--workload sb3`` runs SB3 PPO with the README's settings instead (torch
at its own defaults). Each configuration (``--configs``: ``default``, the library's defaults;
``threaded``, ``num_threads="auto"``, what the vector env did by default before issue 24)
runs rounds of: one process alone for ``--seconds``, then two at once; a round's ratio is each
of the two's steps/s over the lone one's. Rounds of the configurations alternate, so that
other load on the machine (reported: the load average) hits all alike; each figure is the
median over ``--rounds``.

    python benchmarks/bench_two_processes.py
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

ENV_ID = "steer_env/Overtaking-v2"
CONFIGS = {"default": {}, "threaded": {"num_threads": "auto"}}


def _wait(start_at: float) -> None:
    late = time.time() - start_at
    if late > 0:  # the runs of a pair would not overlap fully: say so
        print(f"worker started {late:.1f} s late (raise --warmup-s)", file=sys.stderr)
    time.sleep(max(0.0, -late))


def worker(args: argparse.Namespace) -> None:
    """One process: warm up, wait for ``--start-at``, step for ``--seconds``; print steps/s."""
    import gymnasium as gym

    import steer_env  # noqa: F401

    kwargs = json.loads(args.kwargs)
    if args.workload == "sb3":
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

        from steer_env.adapters.sb3 import make_sb3_vec_env

        venv = VecNormalize(VecMonitor(make_sb3_vec_env(ENV_ID, n_envs=args.num_envs, seed=0,
                                                        **kwargs)), norm_obs=False)
        model = PPO("MlpPolicy", venv, n_steps=64, batch_size=512, n_epochs=1,
                    policy_kwargs={"net_arch": [64, 64]}, seed=0)
        model.learn(args.num_envs * 64)  # warm-up: one rollout and update
        _wait(args.start_at)
        t0 = time.perf_counter()
        start = model.num_timesteps
        while time.perf_counter() - t0 < args.seconds:
            model.learn(args.num_envs * 64, reset_num_timesteps=False)
        print((model.num_timesteps - start) / (time.perf_counter() - t0))
        return
    venv = gym.make_vec(ENV_ID, num_envs=args.num_envs, **kwargs)
    rng = np.random.default_rng(0)
    n_obs = venv.single_observation_space.shape[0]
    w1, w2, w3 = (rng.normal(0, 0.3, s) for s in ((n_obs, 64), (64, 64), (64, 1)))
    obs, _ = venv.reset(seed=0)

    def act(o: np.ndarray) -> np.ndarray:
        return np.clip(np.tanh(np.tanh(np.tanh(o @ w1) @ w2) @ w3), -1, 1).astype(np.float32)

    for _ in range(50):  # warm-up (the numba cache loads here)
        obs, *_ = venv.step(act(obs))
    _wait(args.start_at)
    t0 = time.perf_counter()
    steps = 0
    while time.perf_counter() - t0 < args.seconds:
        for _ in range(20):
            obs, *_ = venv.step(act(obs))
        steps += 20 * args.num_envs
    print(steps / (time.perf_counter() - t0))


def launch(n: int, args: argparse.Namespace, kwargs: dict[str, object]) -> list[float]:
    """Steps/s of ``n`` processes started together."""
    start = time.time() + args.warmup_s
    cmd = [sys.executable, __file__, "--worker", "--seconds", str(args.seconds), "--start-at",
           str(start), "--num-envs", str(args.num_envs), "--workload", args.workload,
           "--kwargs", json.dumps(kwargs)]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(n)]
    out = []
    for p in procs:
        text, _ = p.communicate()
        if p.returncode != 0:
            raise RuntimeError(f"a worker failed (exit {p.returncode})")
        out.append(float(text.strip().splitlines()[-1]))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    p.add_argument("--workload", default="env", choices=("env", "sb3"))
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--seconds", type=float, default=10.0, help="measured time of each run")
    p.add_argument("--warmup-s", type=float, default=15.0,
                   help="start delay: every process warms up before the clock starts")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--threshold", type=float, default=0.8,
                   help="the target: each of two at >= this share of one alone")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--start-at", type=float, default=0.0, help=argparse.SUPPRESS)
    p.add_argument("--kwargs", default="{}", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        worker(args)
        return 0
    load0 = os.getloadavg()
    lone: dict[str, list[float]] = {c: [] for c in args.configs}
    pair: dict[str, list[float]] = {c: [] for c in args.configs}
    ratio: dict[str, list[float]] = {c: [] for c in args.configs}
    for _ in range(args.rounds):
        for c in args.configs:
            (one,) = launch(1, args, CONFIGS[c])
            two = launch(2, args, CONFIGS[c])
            lone[c].append(one)
            pair[c] += two
            ratio[c] += [t / one for t in two]
    load1 = os.getloadavg()
    print(f"# {args.workload} workload: {ENV_ID}, {args.num_envs} sub-envs per process; "
          f"{os.cpu_count()} cores; {args.rounds} rounds of {args.seconds:g} s per run; load "
          f"average (1/5/15 min) {load0[0]:.2f}/{load0[1]:.2f}/{load0[2]:.2f} at the start, "
          f"{load1[0]:.2f}/{load1[1]:.2f}/{load1[2]:.2f} at the end")
    print("| config | one alone: env steps/s | each of two: env steps/s | each of two / one "
          "alone, median (range) | target |")
    print("|---|---:|---:|---:|---|")
    for c in args.configs:
        r = np.array(ratio[c])
        met = bool(np.median(r) >= args.threshold)
        print(f"| {c} ({CONFIGS[c] or 'no keyword'}) | {np.median(lone[c]):,.0f} | "
              f"{np.median(pair[c]):,.0f} | {np.median(r):.2f} ({r.min():.2f}-{r.max():.2f}) | "
              f">= {args.threshold:.2f}: {'met' if met else 'NOT met'} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
