"""``steer-env warmup``: build numba's cache of the kernel ahead of first use (CI jobs, Docker
images), so no later process waits for a compile (``steer_env.warmup``)."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "warmup",
        help="compile the numba kernel once and cache it (CI, Docker)",
        description="Run every compiled entry point of the kernel and the envs once, so that "
        "numba compiles them now and caches the machine code (in __pycache__ beside the "
        "sources, or $NUMBA_CACHE_DIR); later processes load it in a fraction of a second. "
        "From an empty cache this takes a few minutes on 2 cores; with a built cache, "
        "seconds.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    from steer_env.warmup import add_arguments

    add_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from steer_env.warmup import warmup

    warmup(threaded=args.threaded)
    return 0
