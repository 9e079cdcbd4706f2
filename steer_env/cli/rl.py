"""``steer-env train`` and ``steer-env evaluate``: SB3 agents (needs the ``rl`` extra)."""

from __future__ import annotations

import argparse
from typing import Any

from steer_env.cli import CliError


def parse_pairs(pairs: list[str] | None, what: str) -> dict[str, Any]:
    """``key=value`` pairs, values parsed as YAML (numbers, lists, booleans), like rl-zoo3."""
    import yaml

    out: dict[str, Any] = {}
    for item in pairs or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise CliError(f"{what}: expected key=value, got {item!r}")
        out[key] = yaml.safe_load(value)
    return out


def add_parser(sub: argparse._SubParsersAction) -> None:
    fmt = argparse.ArgumentDefaultsHelpFormatter
    p = sub.add_parser("train", help="train an SB3 agent (PPO, SAC, TD3) on an env id",
                       description="Train a stable-baselines3 agent; resumable run directory "
                       "with model.zip, vecnormalize.pkl, train.json.", formatter_class=fmt)
    p.add_argument("--algo", default="ppo", choices=("ppo", "sac", "td3"))
    p.add_argument("--env-id", default="steer_env/ISO3888-2-v0")
    p.add_argument("--run-dir", default=None, help="default: runs/<algo>_<track>_s<seed>")
    p.add_argument("--timesteps", type=int, default=None, help="default: the YAML's n_timesteps")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--env-kwargs", nargs="*", metavar="KEY=VALUE",
                   help="env keywords, e.g. freeplay_rad=0 friction_nm=0 (nominal)")
    p.add_argument("--hyperparams", nargs="*", metavar="KEY=VALUE",
                   help="override the YAML block, e.g. n_envs=8 learning_rate=1e-4")
    p.add_argument("--hyperparams-file", default=None, help="YAML file (default: ours)")
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir")
    p.add_argument("--checkpoint-every", type=int, default=50_000)
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run_train)

    e = sub.add_parser("evaluate", help="evaluate a trained agent on the freeplay x friction grid",
                       description="Evaluate a run directory's model on the paper's 3x3 grid "
                       "and write eval.md / eval.csv / eval.json.", formatter_class=fmt)
    e.add_argument("run_dir")
    e.add_argument("--episodes", type=int, default=1)
    e.add_argument("--seed", type=int, default=10_000)
    e.add_argument("--out-dir", default=None, help="default: the run directory")
    e.set_defaults(func=run_evaluate)


def _require_rl() -> None:
    try:
        import stable_baselines3  # noqa: F401
    except ImportError as exc:
        raise CliError("needs stable-baselines3: pip install 'steer-env[rl]'") from exc


def run_train(args: argparse.Namespace) -> int:
    _require_rl()
    from agents.train import train

    if args.timesteps is not None and args.timesteps < 1:
        raise CliError(f"--timesteps = {args.timesteps} is out of range: allowed [1, 1e9]")
    track = args.env_id.split("/")[-1].split("-v")[0].lower()
    run_dir = args.run_dir or f"runs/{args.algo}_{track}_s{args.seed}"
    out = train(args.algo, args.env_id, run_dir, timesteps=args.timesteps, seed=args.seed,
                env_kwargs=parse_pairs(args.env_kwargs, "--env-kwargs") or None,
                hyperparams=args.hyperparams_file,
                overrides=parse_pairs(args.hyperparams, "--hyperparams"),
                resume=args.resume, checkpoint_every=args.checkpoint_every,
                progress=not args.no_progress)
    print(f"trained {args.algo} on {args.env_id}: {out}")
    return 0


def run_evaluate(args: argparse.Namespace) -> int:
    _require_rl()
    from agents.evaluate import evaluate

    cells = evaluate(args.run_dir, episodes=args.episodes, seed=args.seed, out_dir=args.out_dir)
    for c in cells:
        print(f"freeplay {c.freeplay_rad:g} rad, friction {c.friction_nm:g} Nm: success "
              f"{c.success_rate:.0%}, mean return {c.mean_return:.3f}")
    return 0
