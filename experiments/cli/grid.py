"""``steer-env grid``: controllers x a freeplay x friction grid (x speeds x static ratios) x seeds.

A thin front end over ``experiments.grid`` (the runner, its cache and outputs) and
``experiments.controllers`` (the named controllers and run directories).
"""

from __future__ import annotations

import argparse

from baselines.named import DEFAULT_CONTROLLERS
from experiments.cli.common import add_axis, command_line, controller_names
from steer_env.quantities import FREEPLAY, FRICTION, SPEED, STATIC_RATIO_LIMITS
from steer_env.tracks import TRACK_NAMES

# The extended sweep of the robustness frontier: up to 0.3 rad of freeplay and 30 Nm of
# friction (SteeringParams allows 0.5 rad and 500 Nm; the env's defaults randomise 0.1 / 8.1).
FRONTIER_FREEPLAY = "0:0.3:13"
FRONTIER_FRICTION = "0:30:11"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "grid",
        help="benchmark controllers on a freeplay x friction grid (resumable)",
        description="Run every controller on every cell of a freeplay x friction grid (optional "
        "speed and static/kinetic friction axes) with fixed parameters per cell, and write "
        "grid.json / grid.csv (long form), grid.md, heatmaps per controller and metric, an "
        "overview figure and (for more than one freeplay) the robustness frontier. Axis values "
        "are numbers or start:stop:num ranges (inclusive). Finished cells are cached in "
        "OUT_DIR/cells: rerunning the command resumes a killed sweep.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--track", default="overtaking",
                   choices=TRACK_NAMES)
    p.add_argument("--controllers", nargs="+", default=list(DEFAULT_CONTROLLERS),
                   metavar="NAME_OR_RUN_DIR",
                   help=f"{controller_names()}, or a path to an SB3 run directory")
    add_axis(p, FREEPLAY)
    add_axis(p, FRICTION)
    p.add_argument(SPEED.flag, nargs="+", default=None, metavar="V",
                   help=SPEED.help("values") + " (default: the track's default speed)")
    lo, hi = STATIC_RATIO_LIMITS
    p.add_argument("--static-ratio", nargs="+", default=["1"], metavar="V",
                   help=f"static / kinetic friction ratios in [{lo:g}, {hi:g}]")
    p.add_argument("--seeds", type=int, nargs="+", default=[0],
                   help="episode seeds (deterministic controllers run the first only)")
    p.add_argument("--frontier", action="store_true",
                   help=f"the extended frontier sweep: freeplay {FRONTIER_FREEPLAY} rad, "
                   f"friction {FRONTIER_FRICTION} Nm (unless given)")
    p.add_argument("--backend", default="local",
                   help="where units run: local (this process, one after another) or ray (Ray "
                   "tasks; the dist extra): the same numbers")
    p.add_argument("--ray-address", default=None,
                   help="with --backend ray: the cluster to use (default: ray.init()'s own "
                   "choice: $RAY_ADDRESS, else a cluster that 'ray start' started here, else a "
                   "new local Ray with one worker per core)")
    p.add_argument("--out-dir", default=None,
                   help="output directory (default: results/grid/<track>)")
    p.add_argument("--signals-dir", default=None,
                   help="cache of optimised signals (robust, per-cell; default OUT_DIR/signals)")
    p.add_argument("--force", action="store_true", help="recompute cached cells")
    p.add_argument("--no-plots", action="store_true", help="tables only, no figures")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from experiments.cli.common import CliError
    from experiments.grid import BACKENDS, GridSpec, parse_axis, run_grid, write_outputs
    from experiments.grid.runner import summary
    from experiments.grid.spec import STATIC_RATIO_FLAG, friction_limits

    if args.ray_address is not None and args.backend != "ray":
        raise CliError("--ray-address needs --backend ray")
    if args.backend not in BACKENDS:
        raise CliError(f"--backend = {args.backend!r} is not available: allowed "
                       f"{sorted(BACKENDS)}")
    fp = args.freeplay_rad or ([FRONTIER_FREEPLAY] if args.frontier
                               else [str(v) for v in FREEPLAY.paper_grid])
    fr = args.friction_nm or ([FRONTIER_FRICTION] if args.frontier
                              else [str(v) for v in FRICTION.paper_grid])
    try:
        ratio = parse_axis(STATIC_RATIO_FLAG, args.static_ratio, *STATIC_RATIO_LIMITS)
        spec = GridSpec(
            track=args.track,
            freeplay_rad=parse_axis(FREEPLAY.flag, fp, *FREEPLAY.limits),
            friction_nm=parse_axis(FRICTION.flag, fr, *friction_limits(ratio)),
            speed_kmh=None if args.speed_kmh is None
            else parse_axis(SPEED.flag, args.speed_kmh, *SPEED.limits),
            static_ratio=ratio,
            seeds=tuple(args.seeds),
        )
    except ValueError as exc:
        raise CliError(str(exc)) from None
    from steer_env.io import dir_lock, output_dir

    try:  # the default only when the option is absent: '' is refused, never redirected
        out = output_dir("--out-dir", f"results/grid/{spec.track}" if args.out_dir is None
                         else args.out_dir)
        signals = None if args.signals_dir is None else output_dir("--signals-dir",
                                                                    args.signals_dir)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    command = command_line("grid")
    with dir_lock(out, "--out-dir", "another sweep"):  # the sweep and its files: one process
        result = run_grid(spec, args.controllers, out, backend=args.backend,
                          progress=not args.no_progress, force=args.force,
                          signals_dir=signals,
                          backend_options={"address": args.ray_address}
                          if args.backend == "ray" else None)
        paths = write_outputs(result, out, command=command, plots=not args.no_plots)
    n_cells = len(spec.cells)
    n_figures = len(paths) - 4
    print(f"{spec.track}: {len(result.controllers)} controllers x {n_cells} cells; "
          f"{summary(result)}; {result.wall_s:.1f} s (preparation {result.prepare_s:.1f} s); "
          f"wrote {paths['json']}, {paths['csv']}, {paths['md']}"
          + ("" if args.no_plots else f" and {n_figures} figures"))
    if result.removed_stale:
        print(f"  removed {len(result.removed_stale)} figures of controllers no longer in this "
              f"sweep: {', '.join(result.removed_stale)}")
    for name in result.controllers:
        rows = [r for r in result.rows if r["controller"] == name]
        ok = sum(r["success_rate"] >= 1.0 for r in rows)
        print(f"  {name}: {ok} of {len(rows)} cells always successful")
    return 0
