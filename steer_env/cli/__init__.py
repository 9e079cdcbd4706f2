"""``steer-env``: the command-line front end (the application layer).

Each module registers its subcommand(s) with ``add_parser(subparsers)``, setting ``func``;
modules are imported only when listed here, and each imports its heavy dependencies
(matplotlib, SB3, the baselines) inside its handler, so ``--help`` stays fast.
This package is the one part of ``steer_env`` allowed to use ``baselines`` and ``agents``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

COMMAND_MODULES = (
    "steer_env.cli.simulate",
    "steer_env.cli.render",
    "steer_env.cli.optimise",
    "steer_env.cli.reproduce",
    "steer_env.cli.rl",
    "steer_env.cli.grid",
)


class CliError(Exception):
    """A bad option value: printed as 'steer-env: error: ...' with exit code 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="steer-env",
        description="Double lane changes with steering freeplay and dry friction.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (CliError, ValueError) as exc:
        parser.exit(2, f"steer-env {args.command}: error: {exc}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
