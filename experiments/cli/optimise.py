"""``steer-env optimise``: CMA-ES over the two-pulse steering signal on one model."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from experiments.cli.common import add_value
from steer_env.quantities import FREEPLAY, FRICTION, FRICTION_STATIC
from steer_env.tracks import TRACK_NAMES

if TYPE_CHECKING:
    from experiments.cli.plot_process import PlotProcess


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "optimise",
        help="optimise a two-pulse steering signal for minimal Jw (CMA-ES)",
        description="Minimise Jw over the two-pulse steering-wheel signal (t1, A1, f1, t2, A2, "
        "f2) under the constraints (no gate or road edge touched, a_ymax <= limit) with CMA-ES, "
        "the whole population simulated in one batched kernel call. Writes a JSON of the "
        "result (parameters, Jw and its three terms, provenance) and a plot of the optimal "
        "signal and path.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--track", default="iso3888-2", choices=TRACK_NAMES)
    p.add_argument("--speed-kmh", type=float, default=None,
                   help="forward speed (default: the track's default)")
    p.add_argument("--corridor-m", type=float, default=None,
                   help="overtaking only: corridor length L (default: 200 m)")
    add_value(p, FREEPLAY, 0.0)
    add_value(p, FRICTION, 0.0)
    add_value(p, FRICTION_STATIC, None, "value (default: = kinetic)")
    p.add_argument("--a-y-limit", type=float, default=4.0, help="a_ymax constraint [m/s^2]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--popsize", type=int, default=None, help="CMA-ES population per instance")
    p.add_argument("--starts", type=int, default=None,
                   help="concurrent CMA-ES instances (restarted when they stagnate)")
    p.add_argument("--generations", type=int, default=None, help="generation budget")
    p.add_argument("--screen", type=int, default=None,
                   help="random points screened for the starting points")
    p.add_argument("--out-dir", default="results/optimise")
    p.add_argument("--name", default=None,
                   help="file stem (default: track_speed_freeplay_friction)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from experiments.cli.common import CliError
    from experiments.cli.plot_process import PlotProcess

    if args.corridor_m is not None and args.track != "overtaking":
        raise CliError(f"--corridor-m is for --track overtaking only, not {args.track!r}")
    check_outputs(args)
    # the plot's child is forked first, before this process has threads or numba's cache
    with PlotProcess() as plots:
        return _optimise_and_write(args, plots)


def check_outputs(args: argparse.Namespace) -> None:
    """The output-path rule (``steer_env.io``) before any work: ``--out-dir`` a folder (not
    empty, not a file), ``--name`` a plain file stem inside it (not empty, no folders, no
    ``..``)."""
    from experiments.cli.common import CliError
    from steer_env.io import name_inside, output_dir

    try:
        out = output_dir("--out-dir", args.out_dir)
        if args.name is not None:
            name_inside("--name", args.name, out)  # not empty, no '..', no absolute path
            if "/" in args.name or "\\" in args.name:
                raise ValueError(f"--name {args.name!r} must be a file stem, not a path: the "
                                 "files go to --out-dir")
    except ValueError as exc:
        raise CliError(str(exc)) from None


def _optimise_and_write(args: argparse.Namespace, plots: PlotProcess) -> int:
    from pathlib import Path

    from baselines.optimise import OptimiseConfig, optimise
    from experiments.cli.common import command_line
    from steer_env import CriterionParams, SteeringParams
    from steer_env.io import atomic_write_json
    from steer_env.provenance import provenance
    from steer_env.render.figures import plot_runs
    from steer_env.tracks import get_track, overtaking

    command = command_line("optimise")
    base = OptimiseConfig()
    over = {k: v for k, v in (("popsize", args.popsize), ("n_starts", args.starts),
                              ("max_generations", args.generations),
                              ("n_screen", args.screen)) if v is not None}
    cfg = OptimiseConfig(**{**base.as_dict(), **over, "seed": args.seed})
    steering = SteeringParams(freeplay_rad=args.freeplay_rad,
                              friction_nm=args.friction_nm,
                              friction_static_nm=args.friction_static_nm)
    track = get_track(args.track) if args.corridor_m is None \
        else overtaking(corridor_m=args.corridor_m)
    r = optimise(track, args.speed_kmh, steering=steering,
                 criterion=CriterionParams(a_y_limit_mps2=args.a_y_limit), config=cfg,
                 progress=False if args.no_progress else f"optimise {args.track}")
    assert r.run is not None
    speed = r.spec.speed_kmh
    stem = args.name or (f"{args.track}_{speed:g}kmh_fp{args.freeplay_rad:g}_"
                         f"fr{args.friction_nm:g}")
    out = Path(args.out_dir)
    run = r.run
    data = {
        "provenance": provenance(command, args.seed),
        "result": r.summary(),
        "config": cfg.as_dict(),
        "trajectory": {"t_s": run.t, "psi_rad": run.psi, "phi_rad": run.phi, "x_m": run.x,
                       "y_m": run.y, "a_y_mps2": run.a_y},
    }
    title = (f"{command}\noptimal two-pulse signal: {args.track} at {speed:g} km/h, freeplay "
             f"{args.freeplay_rad:g} rad, friction {args.friction_nm:g} Nm")
    plot = plots.submit(plot_runs, [run], out / f"{stem}.png", labels=["optimal"], title=title)
    jpath = atomic_write_json(out / f"{stem}.json", data)
    ppath = plot.result()
    jw = "inf (nothing feasible found)" if not r.feasible else f"{r.jw:.4f}"
    params = ", ".join(f"{k} {v:.4f}" for k, v in r.param_dict.items())
    print(f"{args.track} at {speed:g} km/h, freeplay {args.freeplay_rad:g} rad, friction "
          f"{args.friction_nm:g} Nm: Jw = {jw} (steering {r.terms['steering']:.4f}, precision "
          f"{r.terms['precision']:.4f}, comfort {r.terms['comfort']:.4f}); a_ymax "
          f"{r.a_y_max:.3f} m/s^2; {params}; {r.evaluations} simulations in {r.wall_s:.2f} s; "
          f"wrote {jpath} and {ppath}")
    return 0
