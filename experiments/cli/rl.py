"""``steer-env train`` and ``steer-env evaluate``: SB3 agents (needs the ``rl`` extra)."""

from __future__ import annotations

import argparse
import re
import sys
from typing import Any

from experiments.cli.common import CliError
from steer_env.quantities import FREEPLAY, FRICTION

ALGOS = ("ppo", "sac", "td3", "recurrent_ppo")


# PyYAML reads 1e-4 (no dot) as a string, YAML 1.2 and Python as a number
_EXPONENT_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def parse_pairs(pairs: list[str] | None, what: str) -> dict[str, Any]:
    """``key=value`` pairs, values parsed as YAML (numbers, lists, booleans), like rl-zoo3."""
    import yaml

    out: dict[str, Any] = {}
    for item in pairs or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise CliError(f"{what}: expected key=value, got {item!r}")
        try:
            parsed = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
            raise CliError(f"{what} {item!r}: the value is not valid YAML ({problem})"
                           ) from None
        if isinstance(parsed, str) and _EXPONENT_NUMBER.fullmatch(parsed):
            parsed = float(parsed)
        out[key] = parsed
    return out


def add_parser(sub: argparse._SubParsersAction) -> None:
    fmt = argparse.ArgumentDefaultsHelpFormatter
    p = sub.add_parser("train", help="train an SB3 agent (PPO, SAC, TD3, RecurrentPPO)",
                       description="Train a stable-baselines3 agent; resumable, pickle-free run "
                       "directory with params.pt, vecnormalize.npz, train.json, curves.csv.",
                       formatter_class=fmt)
    p.add_argument("--algo", default=None, choices=ALGOS,
                   help="default: ppo (or the run's with --resume)")
    p.add_argument("--env-id", default=None,
                   help="default: steer_env/Overtaking-v2 (or the run's with --resume)")
    p.add_argument("--run-dir", default=None, help="default: runs/<algo>_<track>_s<seed>")
    p.add_argument("--timesteps", type=int, default=None, help="default: the YAML's n_timesteps")
    p.add_argument("--seed", type=int, default=None, help="default: 0 (or the run's)")
    p.add_argument("--env-kwargs", nargs="*", metavar="KEY=VALUE",
                   help="env keywords, e.g. freeplay_rad=0 friction_nm=0 (nominal)")
    p.add_argument("--hyperparams", nargs="*", metavar="KEY=VALUE",
                   help="override the YAML block, e.g. n_envs=8 learning_rate=1e-4")
    p.add_argument("--hyperparams-file", default=None, help="YAML file (default: ours)")
    p.add_argument("--resume", nargs="?", const=True, default=None, metavar="RUN",
                   help="continue a run (RUN, or --run-dir): algo, env id, seed, keywords "
                   "and hyperparameters come from its train.json")
    p.add_argument("--checkpoint-every", type=int, default=50_000)
    p.add_argument("--eval-every", type=int, default=10_000,
                   help="timesteps between evaluations in curves.csv (0: only at the ends)")
    p.add_argument("--eval-episodes", type=int, default=32)
    p.add_argument("--tensorboard", action="store_true", help="TensorBoard logs in RUN/tb")
    p.add_argument("--threads", type=int, default=1,
                   help="torch and numba threads (1 lets two runs share two cores)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run_train)

    e = sub.add_parser("evaluate", help="evaluate a trained agent on a freeplay x friction grid",
                       description="Evaluate a run directory's policy (weights only) on a "
                       "freeplay x friction grid (the paper's 3x3 by default) and random draws; "
                       "write eval.md / eval.csv / eval.json and eval_worst.png.",
                       formatter_class=fmt)
    e.add_argument("run_dir")
    for q in (FREEPLAY, FRICTION):
        e.add_argument(q.flag, type=float, nargs="+", default=list(q.paper_grid),
                       help=q.help("grid values").split(" (default")[0])
    e.add_argument("--episodes", type=int, default=1, help="episodes per cell")
    e.add_argument("--draws", type=int, default=0,
                   help="episodes with freeplay and friction drawn from the training ranges")
    e.add_argument("--seed", type=int, default=10_000)
    e.add_argument("--out-dir", default=None, help="default: the run directory")
    e.add_argument("--no-plot", action="store_true", help="skip eval_worst.png")
    e.set_defaults(func=run_evaluate)


def _require_rl() -> None:
    try:
        import stable_baselines3  # noqa: F401
    except ImportError as exc:
        raise CliError("needs stable-baselines3: pip install 'steer-env[rl]'") from exc


def run_train(args: argparse.Namespace) -> int:
    _require_rl()
    from agents.train import Interrupted, train

    if args.timesteps is not None and args.timesteps < 1:
        raise CliError(f"--timesteps = {args.timesteps} is out of range: allowed [1, 1e9]")
    if args.threads is not None and not 1 <= args.threads <= 256:
        raise CliError(f"--threads = {args.threads} is out of range: allowed [1, 256]")
    resume = args.resume is not None
    if isinstance(args.resume, str):
        if args.run_dir is not None and args.run_dir != args.resume:
            raise CliError("give the run once: --resume RUN or --run-dir RUN --resume")
        args.run_dir = args.resume
    if resume and args.run_dir is None:
        raise CliError("--resume needs the run: --resume RUN (or --run-dir RUN --resume)")
    algo = args.algo if resume else (args.algo or "ppo")
    env_id = args.env_id if resume else (args.env_id or "steer_env/Overtaking-v2")
    from steer_env.io import output_dir

    run_dir = args.run_dir
    if run_dir is None:
        track = env_id.split("/")[-1].lower()
        run_dir = f"runs/{algo}_{track}_s{args.seed or 0}"
    try:  # '' is refused, never the current directory
        output_dir("--resume" if isinstance(args.resume, str) else "--run-dir", run_dir)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    try:
        out = train(algo, env_id, run_dir, timesteps=args.timesteps, seed=args.seed,
                    env_kwargs=parse_pairs(args.env_kwargs, "--env-kwargs") or None,
                    hyperparams=args.hyperparams_file,
                    overrides=parse_pairs(args.hyperparams, "--hyperparams"),
                    resume=resume, checkpoint_every=args.checkpoint_every,
                    eval_every=args.eval_every, eval_episodes=args.eval_episodes,
                    tensorboard=args.tensorboard, threads=args.threads,
                    progress=not args.no_progress)
    except Interrupted as exc:
        print(f"{exc}; resume with: steer-env train --resume {run_dir}", file=sys.stderr)
        return exc.exit_code
    print(f"trained on {env_id or 'the run'}: {out}")
    return 0


def run_evaluate(args: argparse.Namespace) -> int:
    _require_rl()
    from agents.evaluate import evaluate

    cells = evaluate(args.run_dir, episodes=args.episodes, seed=args.seed,
                     freeplay_grid=tuple(args.freeplay_rad), friction_grid=tuple(args.friction_nm),
                     draws=args.draws, out_dir=args.out_dir, plot=not args.no_plot)
    for c in cells:
        print(f"freeplay {c.freeplay_rad:g} rad, friction {c.friction_nm:g} Nm: success "
              f"{c.success_rate:.0%}, mean return {c.mean_return:.3f}")
    return 0
