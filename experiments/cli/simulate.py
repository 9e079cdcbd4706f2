"""``steer-env simulate``: run a steering-wheel signal on a track and plot it."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from experiments.cli.common import add_value
from steer_env.quantities import FREEPLAY, FRICTION
from steer_env.signals import DEFAULT_SIGNALS
from steer_env.tracks import TRACK_NAMES

if TYPE_CHECKING:
    from experiments.cli.plot_process import PlotProcess


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="run a two-pulse steering signal on a track and write a PNG",
        description="Simulate a two-pulse sine steering-wheel signal (defaults: a feasible "
        "signal for the track) and write a plot of the path, psi, phi and a_y with the Jw "
        "breakdown.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--track", default="iso3888-2", choices=TRACK_NAMES)
    p.add_argument("--speed-kmh", type=float, default=None,
                   help="forward speed (default: the track's default)")
    add_value(p, FREEPLAY, 0.0)
    add_value(p, FRICTION, 0.0, "fixed value (static = kinetic)")
    p.add_argument("--signal", type=float, nargs=6, default=None,
                   metavar=("T1", "A1", "F1", "T2", "A2", "F2"),
                   help="two-pulse signal: start [s], amplitude [rad], frequency [Hz] of each")
    p.add_argument("--dt", type=float, default=1e-3, help="physics substep [s]")
    p.add_argument("--out", default="simulate.png", help="output PNG")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from experiments.cli.plot_process import PlotProcess

    # the plot's child is forked first, before this process has threads or numba's cache
    with PlotProcess() as plots:
        return _simulate_and_plot(args, plots)


def _simulate_and_plot(args: argparse.Namespace, plots: PlotProcess) -> int:
    from baselines.sinusoid import TwoPulse
    from steer_env import SteeringParams, simulate
    from steer_env.render.figures import plot_runs

    steering = SteeringParams(freeplay_rad=args.freeplay_rad,
                              friction_nm=args.friction_nm)
    sig = TwoPulse(*(args.signal or DEFAULT_SIGNALS[args.track]))
    r = simulate(sig, track=args.track, speed_kmh=args.speed_kmh, steering=steering, dt=args.dt)
    title = (f"{args.track} at {r.spec.speed_kmh:g} km/h, freeplay {args.freeplay_rad:g} rad, "
             f"friction {args.friction_nm:g} Nm")
    out = plots.submit(plot_runs, [r], args.out, labels=["signal"], title=title).result()
    jw = "inf" if r.failure else f"{r.jw:.4f}"
    print(f"{title}: Jw = {jw} (steering {r.terms['steering']:.4f}, precision "
          f"{r.terms['precision']:.4f}, comfort {r.terms['comfort']:.4f}); "
          f"failure: {r.failure}; wrote {out}")
    return 0
