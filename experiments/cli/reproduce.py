"""``steer-env reproduce`` (the main job: paper, grid benchmark on every track, results/README.md)
and ``steer-env reproduce-paper`` (the paper's Fig. 12 protocol, Fig. 10 and the speed check)."""

from __future__ import annotations

import argparse

from baselines.named import DEFAULT_CONTROLLERS
from experiments.cli.common import add_axis, command_line
from experiments.paper.cells import MANOEUVRES
from experiments.reproduce import EXTRA_PARTS, PAPER_PARTS
from steer_env.params import VEHICLES
from steer_env.quantities import FREEPLAY, FRICTION
from steer_env.tracks import TRACK_NAMES


def add_parser(sub: argparse._SubParsersAction) -> None:
    _add_reproduce(sub)
    p = sub.add_parser(
        "reproduce-paper",
        help="Fig. 12 sensitivity tables (9 optimal signals x 9 models), Fig. 10, speeds",
        description="For avoiding (ISO 3888-2) and overtaking: optimise the two-pulse signal on "
        "each of the 9 models of the grid freeplay {0, 0.05, 0.10} rad x friction {0, 4.05, "
        "8.10} Nm, apply each optimum to all 9 models and write Fig. 12's tables (markdown, "
        "CSV), the nine signals (Fig. 11 style) and paths; Fig. 10 (optimal amplitude and "
        "frequency against corridor length and speed, overtaking); the speed check of the "
        "avoiding manoeuvre; and a README setting the pattern beside the paper's (with "
        "fig12_vs_paper.md: our tables beside the paper's transcribed ones). The --parts "
        "ablations / torque / preset / recommendation test why our tables differ (issue 25). "
        "Resumable: finished stages are cached under OUT/cache (a variant's under its folder) "
        "and reused when the settings match.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", default=None,
                   help="output directory (default: results/paper for the single_track car, "
                        "results/paper_<vehicle> for another)")
    p.add_argument("--vehicle", default="single_track", choices=sorted(VEHICLES),
                   help="the car (steer_env.params.VEHICLES); another than single_track also "
                        "writes OUT/COMPARISON.md: its Fig. 12 cells beside results/paper's")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--parts", nargs="+", default=list(PAPER_PARTS),
                   choices=PAPER_PARTS + EXTRA_PARTS,
                   help="what to run: the reproduction (fig12, fig10, speeds: the default, "
                   "which steer-env reproduce replays; together they write OUT/README.md, "
                   "reading the other parts' pages from OUT) and, only when named (issue 25; "
                   "each resumable, cached in its folders): ablations (the Fig. 12 protocol "
                   "of each ablation, OUT/ablations/<name>/ and OUT/ablations.md), torque "
                   "(torque excitation on both cars, OUT/torque/ and OUT/torque.md), preset "
                   "(the preset of experiments.paper.preset, OUT/preset/ and OUT/preset.md), "
                   "recommendation (the paper's advice tested on the default car and the "
                   "preset, OUT/recommendation.md; after preset). The README is written when "
                   "fig12, fig10 and speeds run, after the other parts named with them, and "
                   "its discussion reads every part's results found in OUT. From scratch: "
                   "ablations ~20 min, torque ~8, preset ~3, recommendation ~11 on 2 cores; "
                   "--vehicle other than single_track only with fig12/fig10/speeds")
    p.add_argument("--manoeuvres", nargs="+", default=list(MANOEUVRES), choices=list(MANOEUVRES))
    p.add_argument("--force", action="store_true", help="ignore the cache and recompute")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run_paper)


def _add_reproduce(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce",
        help="the main job: the paper, every controller on every track's grid, "
        "results/README.md",
        description="The main job, on defaults: (1) the paper reproduction (steer-env "
        "reproduce-paper into OUT/paper, cached in OUT/paper/cache); (2) per track, the "
        "robustness benchmark (steer-env grid into OUT/grid/<track>) on the paper's 3x3 "
        "freeplay x friction grid with the open-loop optimum (nominal and per cell), the "
        "robust open-loop signals, the preview driver and the shipped RL agents of "
        "results/agents that fit the track (needs the rl extra; skipped with a note without "
        "it); (3) OUT/README.md and OUT/headline.png: which controllers stay feasible where "
        "the open-loop optimum breaks, at what Jw cost, in words generated from the numbers. "
        "Every stage is cached (a rerun or a killed run continues); files are written "
        "atomically.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", default="results",
                   help="results folder: OUT/paper, OUT/grid/<track>, OUT/README.md (a new "
                   "folder has no caches: the paper and the signals are then optimised, "
                   "several minutes)")
    p.add_argument("--tracks", nargs="+", default=list(TRACK_NAMES), choices=TRACK_NAMES)
    p.add_argument("--controllers", nargs="+", default=None, metavar="NAME",
                   help=f"named controllers (default: {' '.join(DEFAULT_CONTROLLERS)})")
    p.add_argument("--agents", nargs="*", default=None, metavar="RUN",
                   help="shipped run names in --agents-dir (default: one per track and mode; "
                   "give none to skip agents)")
    p.add_argument("--agents-dir", default=None,
                   help="the run directories (default: OUT/agents if it exists, else this "
                   "checkout's results/agents)")
    add_axis(p, FREEPLAY)
    add_axis(p, FRICTION)
    p.add_argument("--skip-paper", action="store_true",
                   help="no paper stage: use OUT/paper if there, else results/paper")
    p.add_argument("--backend", default="local", choices=["local", "ray"],
                   help="where the grid units run (ray: the dist extra)")
    p.add_argument("--ray-address", default=None,
                   help="with --backend ray: the cluster (default: ray.init()'s own choice)")
    p.add_argument("--force", action="store_true",
                   help="recompute the paper's stages and every grid cell")
    p.add_argument("--force-signals", action="store_true",
                   help="also re-optimise the robust and per-cell signals (minutes per track)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run_main)


def run_main(args: argparse.Namespace) -> int:
    import time

    from experiments.cli.common import CliError
    from experiments.grid import parse_axis
    from experiments.reproduce import REPRESENTATIVE_AGENTS, run_reproduce

    if args.ray_address is not None and args.backend != "ray":
        raise CliError("--ray-address needs --backend ray")
    try:
        fp = parse_axis(FREEPLAY.flag, args.freeplay_rad or list(FREEPLAY.paper_grid),
                        *FREEPLAY.limits)
        fr = parse_axis(FRICTION.flag, args.friction_nm or list(FRICTION.paper_grid),
                        *FRICTION.limits)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    t0 = time.perf_counter()
    res = run_reproduce(
        args.out, tracks=args.tracks,
        controllers=args.controllers or list(DEFAULT_CONTROLLERS),
        agents=REPRESENTATIVE_AGENTS if args.agents is None else args.agents,
        agents_dir=args.agents_dir, freeplay_rad=fp, friction_nm=fr,
        paper=not args.skip_paper, force=args.force, force_signals=args.force_signals,
        progress=not args.no_progress, backend=args.backend,
        backend_options={"address": args.ray_address} if args.backend == "ray" else None,
        command=command_line("reproduce"))
    from experiments.results_readme import finding_sentences

    print("\n".join(finding_sentences(res.finding)))
    print(f"steer-env reproduce: {time.perf_counter() - t0:.1f} s; stages [s]: "
          + ", ".join(f"{k} {v:.1f}" for k, v in res.walls.items()))
    return 0


def run_paper(args: argparse.Namespace) -> int:
    from experiments.cli.common import CliError
    from experiments.reproduce import reproduce_paper
    from steer_env.io import dir_lock, output_dir

    default_car = args.vehicle == "single_track"
    extra = [p for p in args.parts if p in EXTRA_PARTS]
    if extra and not default_car:
        raise CliError(f"--parts {' '.join(extra)} runs only with --vehicle single_track "
                       "(the variants name their own cars)")
    # the default only when --out is absent: '' is refused, never redirected to results/paper
    out = output_dir("--out", ("results/paper" if default_car else
                               f"results/paper_{args.vehicle}") if args.out is None else args.out)
    command = command_line("reproduce-paper")
    for name, values in (("--parts", args.parts), ("--manoeuvres", args.manoeuvres)):
        if len(set(values)) != len(values):
            raise CliError(f"{name}: {sorted({v for v in values if values.count(v) > 1})} "
                           "given twice")
    with dir_lock(out, "--out", "another reproduce-paper"):
        walls = reproduce_paper(out, seed=args.seed, parts=args.parts,
                                manoeuvres=args.manoeuvres, force=args.force,
                                progress=not args.no_progress, command=command,
                                vehicle=args.vehicle)
    if not default_car:
        from experiments.paper.vehicles import write_vehicle_comparison

        path = write_vehicle_comparison(args.vehicle, out, "results/paper", args.manoeuvres,
                                        command)
        if path is not None:
            print(f"wrote {path}")
    print("wall times [s]: " + ", ".join(f"{k} {v:.1f}" for k, v in walls.items()))
    return 0
