"""Learnability against the control rate: PPO (the shipped Overtaking-v1 settings) at 5, 10 and
20 Hz, the same number of env steps per run, a few seeds each.

Printed per rate and seed: the first timestep at which the periodic evaluation (32 episodes,
deterministic policy, random freeplay and friction) finished every episode, the final success
rate and mean Jw of the successes, and the wall time. With ``--out FILE`` the table is written
as Markdown too (``results/agents/control_rate.md``).

    python benchmarks/bench_control_rate.py --timesteps 200000 --seeds 0 1 \
        --out results/agents/control_rate.md
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

from agents.train import read_curves, train
from steer_env.io import atomic_write_text
from steer_env.provenance import provenance

RATES_HZ = (5.0, 10.0, 20.0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env-id", default="steer_env/Overtaking-v1")
    p.add_argument("--timesteps", type=int, default=200_000)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    p.add_argument("--out", default=None)
    args = p.parse_args()
    head = ("| control rate [Hz] | seed | first step with 100 % eval success | final eval "
            "success | final mean Jw (successes) | wall [s] |")
    rows = [head, "|---:|---:|---:|---:|---:|---:|"]
    print(head)
    with tempfile.TemporaryDirectory() as tmp:
        for hz in RATES_HZ:
            for seed in args.seeds:
                run = Path(tmp) / f"r{hz:g}_{seed}"
                train("ppo", args.env_id, run, timesteps=args.timesteps, seed=seed,
                      env_kwargs={"control_hz": hz}, progress=False,
                      command="python benchmarks/bench_control_rate.py")
                curves = read_curves(run)
                first = next((int(r["timesteps"]) for r in curves
                              if r["eval_success_rate"] == 1.0), None)
                last = curves[-1]
                jw = last["eval_mean_jw_success"]
                row = (f"| {hz:g} | {seed} | {first if first is not None else 'never':} | "
                       f"{last['eval_success_rate']:.0%} | "
                       f"{jw:.3g} | {last['wall_s']:.0f} |" if math.isfinite(jw) else
                       f"| {hz:g} | {seed} | {first if first is not None else 'never'} | "
                       f"{last['eval_success_rate']:.0%} | ∞ | {last['wall_s']:.0f} |")
                rows.append(row)
                print(row, flush=True)
    if args.out:
        prov = provenance(command="python benchmarks/bench_control_rate.py " + " ".join(
            f"--{k.replace('_', '-')} {' '.join(map(str, v)) if isinstance(v, list) else v}"
            for k, v in vars(args).items() if v is not None), seed=args.seeds[0])
        text = (f"<!-- made by: {prov['command']}; commit {prov['commit']}; "
                f"{prov['created_utc']} -->\n\nPPO on {args.env_id}, {args.timesteps:,} env "
                "steps per run, shipped hyperparameters; control rate via "
                "`--env-kwargs control_hz=...`.\n\n" + "\n".join(rows) + "\n")
        atomic_write_text(args.out, text)


if __name__ == "__main__":
    main()
