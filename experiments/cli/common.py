"""What every command module shares: the error that becomes a one-line message with exit code
2, the command line a result file records, and the options of the randomised quantities (their
flags and help texts from ``steer_env.quantities``)."""

from __future__ import annotations

import argparse
import shlex
import sys
from typing import Any

from steer_env.quantities import Quantity


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """``ArgumentDefaultsHelpFormatter`` without a second default: an option whose help names
    its default already ("default: the paper's ...") or whose default is None (not set) gets
    no "(default: None)" appended."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if action.default is None or "default" in text:
            return text
        return super()._get_help_string(action)


class CliError(Exception):
    """A bad option value: printed as 'steer-env: error: ...' with exit code 2."""


def command_line(name: str) -> str:
    """The command that result files record as their provenance: ``steer-env`` and this
    process's arguments when the process runs subcommand ``name``; else (``main`` called with
    its own arguments, as the tests do) that ``name`` was called from Python."""
    if sys.argv[1:2] == [name]:
        return "steer-env " + shlex.join(sys.argv[1:])
    return f"steer-env {name} (called from Python)"


def controller_names() -> str:
    """The named controllers as help texts list them (imports ``baselines.named``: call it
    only where a command's options need it)."""
    from baselines.named import ALIASES, DEFAULT_CONTROLLERS

    return ", ".join(DEFAULT_CONTROLLERS) + "".join(
        f" (alias {a} = {n})" for a, n in ALIASES.items())


def add_value(parser: argparse.ArgumentParser, q: Quantity, default: float | None,
              what: str = "fixed value", **kwargs: Any) -> None:
    """The option of one value of ``q`` (``--freeplay-rad 0.05``)."""
    parser.add_argument(q.flag, type=float, default=default,
                        help=kwargs.pop("help", q.help(what).split(" (default")[0]), **kwargs)


def add_axis(parser: argparse.ArgumentParser, q: Quantity) -> None:
    """The option of a grid axis of ``q``: numbers or ``start:stop:num`` ranges, the paper's
    grid by default."""
    parser.add_argument(q.flag, nargs="+", default=None, metavar="V",
                        help=q.help("numbers").replace(" (default", " or start:stop:num ranges "
                                                                     "(default"))


__all__ = ["CliError", "add_axis", "add_value", "command_line", "controller_names"]
