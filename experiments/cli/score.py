"""``steer-env score`` (methods on every split of the protocol), ``steer-env reference`` (the
best open-loop Jw per cell that scores are normalised by) and ``steer-env leaderboard``
(``results/leaderboard.md`` from the shipped methods' scorecards)."""

from __future__ import annotations

import argparse

from experiments.cli.common import CliError, command_line
from experiments.protocol import SPLITS, TASKS
from steer_env.tracks import TRACK_NAMES


def add_parser(sub: argparse._SubParsersAction) -> None:
    fmt = argparse.ArgumentDefaultsHelpFormatter
    p = sub.add_parser(
        "score", help="score methods on the benchmark's four splits (scorecard)",
        description="Run each method on every cell of the protocol's splits (results/"
        "PROTOCOL.md: train draws, the paper's grid, held-out cells, the out-of-range "
        "frontier) and write score.json and score.md: success, margin success (>= 5 cm of "
        "clearance), the normalised score Jw_ref / Jw with its IQM and 95 % bootstrap "
        "interval over cells x seeds, median clearance and a_ymax. A METHOD is "
        "[NAME=]SOURCE[,SOURCE...]: run directories (grouped by name less _s<seed> when no "
        "NAME is given), zip:PATH (an SB3 .zip; needs --trust-pickle), module:function (obs "
        "-> action) or a named controller (optimum-nominal, robust-worst, driver, ...). "
        "Finished units are cached in OUT_DIR/units under a key of everything they depend "
        "on: rerunning resumes, a changed input recomputes.", formatter_class=fmt)
    p.add_argument("methods", nargs="+", metavar="METHOD")
    p.add_argument("--task", required=True, choices=list(TASKS),
                   help="a track's -v2 id, or iso3888-2-torque (results/PROTOCOL.md)")
    p.add_argument("--splits", nargs="+", default=list(SPLITS), choices=SPLITS)
    p.add_argument("--seeds", type=int, nargs="+", default=[0],
                   help="episode seeds per cell (a deterministic method runs the first only)")
    p.add_argument("--env-id", default=None,
                   help="the env of zip: and module:function methods (default: the task's id)")
    p.add_argument("--trust-pickle", action="store_true",
                   help="allow zip: methods (SB3's loader unpickles them)")
    p.add_argument("--algo", default=None, choices=("ppo", "sac", "td3", "recurrent_ppo"),
                   help="the SB3 class of zip: methods (default: try each)")
    p.add_argument("--backend", default="local", choices=("local", "ray"))
    p.add_argument("--ray-address", default=None)
    p.add_argument("--out-dir", default=None,
                   help="default: results/scores/<task>")
    p.set_defaults(func=run_score)

    r = sub.add_parser(
        "reference", help="the best open-loop Jw per cell of every split (score reference)",
        description="For each track: every optimised two-pulse signal held (per-cell optima "
        "of steer-env grid, Fig. 12, robust signals, the stored default) plus an optimum for "
        "every cell without one, played on every cell of every split; a cell's reference is "
        "the best feasible Jw of any of them, polished locally where it is infeasible or "
        "beaten by a neighbour's. Writes results/reference/<track>.json.", formatter_class=fmt)
    r.add_argument("--tracks", nargs="+", default=list(TRACK_NAMES), choices=TRACK_NAMES)
    r.add_argument("--no-polish", action="store_true")
    r.set_defaults(func=run_reference)

    b = sub.add_parser(
        "leaderboard", help="results/leaderboard.md from the shipped methods' scorecards",
        description="Score the shipped methods of every task (experiments.leaderboard, "
        "resumable) unless --no-score, then write results/leaderboard.md (one row per method "
        "and task), leaderboard.png and results/PROTOCOL.md.", formatter_class=fmt)
    b.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    b.add_argument("--no-score", action="store_true",
                   help="read the existing results/scores/<task>/score.json only")
    b.add_argument("--out", default="results", help="the results folder")
    b.set_defaults(func=run_leaderboard)


def run_score(args: argparse.Namespace) -> int:
    from experiments.score import parse_methods, write_outputs
    from experiments.score import run_score as score

    if args.ray_address is not None and args.backend != "ray":
        raise CliError("--ray-address needs --backend ray")
    if len(set(args.seeds)) != len(args.seeds) or any(s < 0 for s in args.seeds):
        raise CliError(f"--seeds = {args.seeds}: allowed distinct integers >= 0")
    from steer_env.io import output_dir

    out = output_dir("--out-dir", f"results/scores/{args.task}" if args.out_dir is None
                     else args.out_dir)
    try:
        methods = parse_methods(args.methods, args.task, args.env_id, args.trust_pickle,
                                args.algo)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    res = score(args.task, methods, out, splits=args.splits, seeds=args.seeds,
                backend=args.backend,
                backend_options={"address": args.ray_address} if args.backend == "ray"
                else None)
    paths = write_outputs(res, out, command_line("score"))
    print(f"{args.task}: {len(methods)} methods; {res.computed} units computed, {res.cached} "
          f"from the cache; {res.wall_s:.1f} s; wrote {paths['json']} and {paths['md']}")
    for name, splits in res.aggregates.items():
        print(f"  {name}: " + ", ".join(f"{s} success {a.success:.0%} IQM {a.iqm:.3f}"
                                        for s, a in splits.items()))
    return 0


def run_reference(args: argparse.Namespace) -> int:
    from experiments.reference import build

    for track in dict.fromkeys(args.tracks):
        build(track, polish=not args.no_polish, command=command_line("reference"))
    return 0


def run_leaderboard(args: argparse.Namespace) -> int:
    from experiments.leaderboard import write_leaderboard
    from steer_env.io import output_dir

    paths = write_leaderboard(output_dir("--out", args.out),
                              tasks=list(dict.fromkeys(args.tasks)),
                              score=not args.no_score, command=command_line("leaderboard"))
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0
