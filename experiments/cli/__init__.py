"""``steer-env``: the command-line front end (the application layer).

Each module registers its subcommand(s) with ``add_parser(subparsers)``, setting ``func``;
``COMMANDS`` says which module registers which command, and a command line naming one imports
that module only (the others' option lists import parts of the baselines and the env config,
a quarter of a second). Each module imports its heavy dependencies (matplotlib, SB3, the
baselines' runners) inside its handler, so ``--help`` stays fast; the baselines' option lists
(default controllers, parts) come from light modules at the top.
The command line is the composition root: it builds the controllers of ``baselines`` and
``agents`` and hands them to the benchmark protocol (``experiments``).
"""

from __future__ import annotations

import argparse
import gc
import importlib
import sys
from collections.abc import Sequence

from experiments.cli.common import CliError, HelpFormatter, command_line
from experiments.errors import SweepStopped

# command -> the module that registers it, in the order ``--help`` lists them
COMMANDS = {
    "simulate": "experiments.cli.simulate",
    "render": "experiments.cli.render",
    "optimise": "experiments.cli.optimise",
    "reproduce": "experiments.cli.reproduce",
    "reproduce-paper": "experiments.cli.reproduce",
    "train": "experiments.cli.rl",
    "evaluate": "experiments.cli.rl",
    "grid": "experiments.cli.grid",
    "score": "experiments.cli.score",
    "reference": "experiments.cli.score",
    "leaderboard": "experiments.cli.score",
    "warmup": "experiments.cli.warmup",
}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or of ``command`` only (a key of ``COMMANDS``)."""
    parser = argparse.ArgumentParser(
        prog="steer-env",
        description="Double lane changes with steering freeplay and dry friction.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    modules = dict.fromkeys(COMMANDS.values() if command is None else [COMMANDS[command]])
    for name in modules:
        importlib.import_module(name).add_parser(sub)
    for p in sub.choices.values():  # no "(default: None)" after a help that names its default
        if p.formatter_class is argparse.ArgumentDefaultsHelpFormatter:
            p.formatter_class = HelpFormatter
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line ``argv`` (None: this process's arguments; the process is then the
    command, and it ends soon after this returns)."""
    process = argv is None
    argv = sys.argv[1:] if argv is None else list(argv)
    # a known command first: only its module is imported (anything else, --help included,
    # gets every command's parser and argparse's own messages)
    parser = build_parser(argv[0] if argv and argv[0] in COMMANDS else None)
    args = parser.parse_args(argv)
    from steer_env.provenance import set_command

    # what every file this command writes records as its maker (figures included)
    set_command(command_line(args.command))
    try:
        return int(args.func(args) or 0)
    except (CliError, ValueError) as exc:
        parser.exit(2, f"steer-env {args.command}: error: {exc}\n")
    except SweepStopped as exc:
        parser.exit(exc.exit_code, f"steer-env {args.command}: {exc}\n")
    except KeyboardInterrupt:
        # a command without a resumable state of its own: every file it wrote is whole
        parser.exit(130, f"steer-env {args.command}: interrupted; the files written so far are "
                    "whole (written atomically); rerun the same command to continue where it "
                    "caches its work\n")
    finally:
        set_command(None)
        if process:
            # the interpreter's last garbage collections walk every object numba and
            # matplotlib made (0.16 s of a 2 s command); frozen objects are skipped, and the
            # process is ending
            gc.freeze()
    return 0


if __name__ == "__main__":
    sys.exit(main())
