"""Where an env step's time goes: ``steer_env/ISO3888-2-Paper-v0`` (20 Hz, 50 substeps a step).

- the wrapped step (``gymnasium.make``) and the bare env's;
- ``LaneChangeCore.step`` while the episode runs (kernel, reward, observation: one compiled
  call), and after it ended (the kernel does nothing: the call's own cost);
- the action check, the info dict, the observation copy and a reset;
- numba's cost per array argument of a compiled call (a trivial function of 22 arrays, the
  env step's count, against one of 4).

Each figure is the median of ``--repeat`` timings [us per call]. Then the native vector env
(``--num-envs`` sub-envs, uniform random actions drawn in advance, ``--vector-steps`` steps
from a seeded reset): its step's time in ``LaneChangeCore.step`` (actions, kernel, reward and
observation), in ``LaneChangeCore.reset_rows`` (the sub-envs whose episodes ended) and the
rest, clocked around those two calls [ms per step], median of the repeats.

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

ENV_ID = "steer_env/ISO3888-2-Paper-v0"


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
    """Mean wall time of ``LaneChangeCore.step`` over whole episodes (zero actions)."""
    core = env.unwrapped.core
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


def vector_breakdown(num_envs: int, steps: int, seed: int = 0) -> dict[str, float]:
    """ms per vector step in the batch's step, in its resets and elsewhere, and the resets per
    step (sub-envs). The threaded kernel on every core (``num_threads="auto"``: the idle
    machine's figure; the library's default is serial)."""
    venv = gym.make_vec(ENV_ID, num_envs=num_envs, num_threads="auto")
    core = venv.unwrapped.core
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, num_envs, 1)).astype(
        np.float32)
    clock = {"step": 0.0, "reset_rows": 0.0, "rows": 0.0}
    step, reset_rows = core.step, core.reset_rows

    def timed_step() -> None:
        t = time.perf_counter()
        step()
        clock["step"] += time.perf_counter() - t

    def timed_reset(mask, options=None) -> None:
        t = time.perf_counter()
        reset_rows(mask, options)
        clock["reset_rows"] += time.perf_counter() - t
        clock["rows"] += float(np.count_nonzero(mask))

    core.step, core.reset_rows = timed_step, timed_reset
    venv.reset(seed=seed)
    for a in actions[:5]:  # warm-up
        venv.step(a)
    venv.reset(seed=seed)
    for k in clock:
        clock[k] = 0.0
    t0 = time.perf_counter()
    for a in actions:
        venv.step(a)
    total = time.perf_counter() - t0
    ms = 1e3 / steps
    return {"step": clock["step"] * ms, "reset_rows": clock["reset_rows"] * ms,
            "rest": (total - clock["step"] - clock["reset_rows"]) * ms, "total": total * ms,
            "resets per step": clock["rows"] / steps}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--calls", type=int, default=20_000)
    p.add_argument("--num-envs", type=int, default=1024)
    p.add_argument("--vector-steps", type=int, default=300)
    args = p.parse_args()
    wrapped = gym.make(ENV_ID)
    bare = wrapped.unwrapped
    core = bare.core
    a = np.zeros(1, np.float32)

    def step(env: gym.Env) -> Callable[[], None]:
        def run() -> None:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        return run

    arrays = [np.zeros(3) for _ in range(22)]
    rows: dict[str, list[float]] = {k: [] for k in (
        "step through gymnasium.make", "bare env step", "LaneChangeCore.step, episode running",
        "LaneChangeCore.step, episode ended (no substeps)", "set_actions", "info dict",
        "observation copy", "reset",
        "compiled call of 22 arrays", "compiled call of 4 arrays")}
    for _ in range(args.repeat):
        wrapped.reset(seed=0)
        rows["step through gymnasium.make"].append(per_call_us(step(wrapped), args.calls))
        bare.reset(seed=0)
        rows["bare env step"].append(per_call_us(step(bare), args.calls))
        rows["LaneChangeCore.step, episode running"].append(live_step_us(wrapped, 100))
        for _ in range(400):  # run the episode out: the kernel then skips the row
            core.set_actions(a)
            core.step()
        rows["LaneChangeCore.step, episode ended (no substeps)"].append(
            per_call_us(core.step, args.calls))
        rows["set_actions"].append(per_call_us(lambda: core.set_actions(a), args.calls))
        rows["reset"].append(per_call_us(lambda: bare.reset(), args.calls // 20))
        rows["info dict"].append(per_call_us(lambda: core.info_row(0), args.calls))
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
    parts = [vector_breakdown(args.num_envs, args.vector_steps) for _ in range(args.repeat)]
    print(f"\n# native vector env, {args.num_envs} sub-envs, random actions: ms per step, "
          f"median (range) of {args.repeat} runs of {args.vector_steps} steps")
    print("| part | ms per step | range | share |")
    print("|---|---:|---:|---:|")
    total = np.median([q["total"] for q in parts])
    for name, label in (("step", "LaneChangeCore.step (actions, kernel, reward, observation)"),
                        ("reset_rows", "LaneChangeCore.reset_rows (ended sub-envs)"),
                        ("rest", "the rest (autoreset bookkeeping, infos, copies)"),
                        ("total", "the whole step")):
        v = [q[name] for q in parts]
        print(f"| {label} | {np.median(v):.3f} | {min(v):.3f}-{max(v):.3f} | "
              f"{np.median(v) / total:.0%} |")
    rows = np.median([q["resets per step"] for q in parts])
    if all(q["resets per step"] > 0 for q in parts):
        per_row = np.median([q["reset_rows"] / q["resets per step"] * 1e3 for q in parts])
        print(f"\nsub-envs reset per step: {rows:.1f}, {per_row:.1f} us each")
    else:
        print(f"\nsub-envs reset per step: {rows:.1f} (too few for a time per sub-env)")


if __name__ == "__main__":
    main()
