"""The shipped agents of ``results/agents/``: one table of runs drives their training, their
evaluation and the report (``python -m agents.shipped train | evaluate | report``).

Each run is an ordinary ``steer-env train`` run directory ``results/agents/<name>/``; training
is resumable (a complete run is skipped, an interrupted one continues), evaluation writes
``eval.*`` into the run directory with the paper's 3x3 grid and random draws from the training
ranges, and the report (``agents.report``) compares them with the optimised open-loop signals
of ``results/paper``.
"""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from steer_env.envs.registry import TORQUE_ID

ROOT = Path(__file__).resolve().parent.parent / "results" / "agents"
NOMINAL = {"freeplay_rad": 0.0, "friction_nm": 0.0}
RESIDUAL = {"residual_signal": "default"}
ISO2_FLOOR = {"d_floor_m": 0.03}
EVAL_DRAWS = 200


@dataclass(frozen=True)
class Run:
    """One shipped training run (the keywords of ``agents.train.train``)."""

    name: str
    algo: str
    env_id: str
    seed: int
    timesteps: int
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    overrides: dict[str, Any] = field(default_factory=dict)
    regime: str = "randomised"  # or "nominal"
    mode: str = "scratch"  # or "residual"
    method: str = ""  # the method the run is a seed of (default: its name less _s<seed>)

    def __post_init__(self) -> None:
        if not self.method:
            object.__setattr__(self, "method", re.sub(r"_s\d+$", "", self.name))

    def command(self) -> str:
        """The equivalent ``steer-env train`` command line."""
        kw = " ".join(f"{k}={v}" for k, v in self.env_kwargs.items())
        hp = " ".join(f"{k}={v}" for k, v in self.overrides.items())
        return (f"steer-env train --algo {self.algo} --env-id {self.env_id} --seed {self.seed} "
                f"--timesteps {self.timesteps} --run-dir results/agents/{self.name}"
                + (f" --env-kwargs {kw}" if kw else "") + (f" --hyperparams {hp}" if hp else ""))


def _seeds(prefix: str, n: int, **kw: Any) -> list[Run]:
    return [Run(name=f"{prefix}_s{s}", seed=s, **kw) for s in range(n)]


# v2 (issue 22): one budget in env steps per id for every method, chosen from the learning
# curves (PPO on Overtaking-v2 succeeds from 50k steps on and keeps improving its Jw to 200k;
# the ISO curricula end near 1M); >= 5 seeds where a run takes under 10 minutes here, 3 above.
# Wall times beside one other training run on 2 cores (train.json's wall_time_s): PPO 200k
# 0.5-2.5 min, PPO 1M 3-18 min, TD3 200k 6 min, RecurrentPPO 200k 3.3 min: 5 seeds each; SAC
# 200k 18-38 min, yet 5 seeds (the goal is every cell in 3 of 5); RecurrentPPO 1M about 17 min
# at its 200k rate: 3. The torque task, at 20 Hz, has the ISO ids' 1M steps: PPO with the
# curriculum finishes every gate from 500k on (seed 0; its Jw still falls after 1M: 183 at 1M,
# 114 at 1.5M)
V2_BUDGET = {"overtaking": 200_000, "iso3888-1": 1_000_000, "iso3888-2": 1_000_000,
             "iso3888-2-torque": 1_000_000}
NO_CURRICULUM = {"curriculum": None}
_V2_IDS = {"overtaking": "steer_env/Overtaking-v2", "iso3888-1": "steer_env/ISO3888-1-v2",
           "iso3888-2": "steer_env/ISO3888-2-v2", "iso3888-2-torque": TORQUE_ID}


def _v2(method: str, task: str, algo: str, n: int, **kw: Any) -> list[Run]:
    """``n`` seeds of one v2 method on one task (a track, or ``iso3888-2-torque``): runs
    ``<method>_<task>_v2_s<seed>``."""
    return [Run(name=f"{method}_{task}_v2_s{s}", algo=algo, env_id=_V2_IDS[task], seed=s,
                timesteps=V2_BUDGET[task], method=method, **kw) for s in range(n)]


V2_RUNS: list[Run] = [
    *_v2("ppo", "overtaking", "ppo", 5),
    *_v2("ppo_nominal", "overtaking", "ppo", 5, env_kwargs=NOMINAL, regime="nominal"),
    *_v2("ppo_residual", "overtaking", "ppo", 5, env_kwargs=RESIDUAL, mode="residual"),
    *_v2("rppo", "overtaking", "recurrent_ppo", 5),
    *_v2("sac", "overtaking", "sac", 5),
    *_v2("td3", "overtaking", "td3", 5),
    *(run for track in ("iso3888-1", "iso3888-2") for run in (
        *_v2("ppo_curriculum", track, "ppo", 5),
        *_v2("ppo", track, "ppo", 5, overrides=NO_CURRICULUM),
        *_v2("ppo_nominal", track, "ppo", 5, env_kwargs=NOMINAL, regime="nominal",
             overrides=NO_CURRICULUM),
        *_v2("ppo_residual", track, "ppo", 5, env_kwargs=RESIDUAL, mode="residual",
             overrides=NO_CURRICULUM),
        *_v2("rppo_curriculum", track, "recurrent_ppo", 3),
    )),
    # torque: no residual variant (its stored signal is a steering-wheel angle)
    *_v2("ppo_curriculum", "iso3888-2-torque", "ppo", 5),
    *_v2("ppo", "iso3888-2-torque", "ppo", 5, overrides=NO_CURRICULUM),
    *_v2("ppo_nominal", "iso3888-2-torque", "ppo", 5, env_kwargs=NOMINAL, regime="nominal",
         overrides=NO_CURRICULUM),
    *_v2("rppo_curriculum", "iso3888-2-torque", "recurrent_ppo", 3),
]

# v1: the agents of issues 13-19, kept as history (results/agents, their eval.* and report)
RUNS: list[Run] = [
    *_seeds("ppo_overtaking_rand", 5, algo="ppo", env_id="steer_env/Overtaking-v1",
            timesteps=200_000),
    Run("ppo_overtaking_nominal_s0", "ppo", "steer_env/Overtaking-v1", 0, 200_000,
        env_kwargs=NOMINAL, regime="nominal"),
    Run("sac_overtaking_rand_s0", "sac", "steer_env/Overtaking-v1", 0, 100_000),
    Run("sac_overtaking_residual_s0", "sac", "steer_env/Overtaking-v1", 0, 100_000,
        env_kwargs=RESIDUAL, mode="residual"),
    Run("rppo_overtaking_rand_s0", "recurrent_ppo", "steer_env/Overtaking-v1", 0, 200_000),
    *_seeds("ppo_iso3888-1_residual", 3, algo="ppo", env_id="steer_env/ISO3888-1-v1",
            timesteps=600_000, env_kwargs=RESIDUAL, mode="residual",
            overrides={"curriculum": None}),
    *_seeds("ppo_iso3888-1_curriculum", 3, algo="ppo", env_id="steer_env/ISO3888-1-v1",
            timesteps=1_000_000),
    # ISO 3888-2 from scratch: kappa capped at 1/0.03 m, not v1's 1/0.1 m; at 0.1 m the agent
    # passed the cones millimetres apart (the cap pays nothing for keeping clear below it). The
    # residual agent keeps 0.1 m: at 0.03 m it found no success in 1M steps.
    Run("ppo_iso3888-2_curriculum_s0", "ppo", "steer_env/ISO3888-2-v1", 0, 1_000_000,
        env_kwargs=ISO2_FLOOR),
    Run("ppo_iso3888-2_residual_s0", "ppo", "steer_env/ISO3888-2-v1", 0, 1_000_000,
        env_kwargs=RESIDUAL, mode="residual",
        overrides={"curriculum": None, "policy_kwargs": {"net_arch": [64, 64],
                                                         "log_std_init": -1.5}}),
]


RUNS += V2_RUNS


def _select(names: list[str] | None) -> list[Run]:
    if not names:
        return RUNS
    by_name = {r.name: r for r in RUNS}
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise SystemExit(f"unknown run(s) {unknown}; known: {sorted(by_name)}")
    return [by_name[n] for n in names]


def train_all(runs: list[Run], root: Path = ROOT) -> None:
    """Train every run not complete yet (resuming interrupted ones), one after another."""
    import json

    from agents.train import train

    for r in runs:
        run_dir = root / r.name
        meta = run_dir / "train.json"
        if meta.is_file() and json.loads(meta.read_text()).get("complete"):
            print(f"{r.name}: complete", flush=True)
            continue
        print(f"{r.name}: {r.command()}", flush=True)
        train(r.algo, r.env_id, run_dir, timesteps=r.timesteps, seed=r.seed,
              env_kwargs=r.env_kwargs or None, overrides=r.overrides or None,
              resume=meta.is_file(), progress=False,
              command=f"python -m agents.shipped train {r.name} (= {r.command()})")


def evaluate_all(runs: list[Run], root: Path = ROOT) -> None:
    from agents.evaluate import evaluate

    for r in runs:
        run_dir = root / r.name
        if not (run_dir / "train.json").is_file():
            print(f"{r.name}: not trained yet", flush=True)
            continue
        cells = evaluate(run_dir, draws=EVAL_DRAWS)
        ok = sum(c.success_rate == 1.0 for c in cells)
        print(f"{r.name}: {ok}/{len(cells)} cells", flush=True)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.shipped", description=__doc__)
    p.add_argument("action", choices=("train", "evaluate", "report", "list"))
    p.add_argument("runs", nargs="*", help="run names (default: all)")
    args = p.parse_args(argv)
    runs = _select(args.runs)
    if args.action == "list":
        for r in runs:
            print(r.command())
    elif args.action == "train":
        train_all(runs)
    elif args.action == "evaluate":
        evaluate_all(runs)
    else:
        from agents.report import write_report

        print(write_report(RUNS, ROOT))
    return 0


if __name__ == "__main__":
    sys.exit(main())
