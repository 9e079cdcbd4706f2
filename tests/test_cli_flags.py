"""Every command and flag of ``steer-env`` (``tests/data/cli_flags.json``: dest, nargs, choices
and default of each option; the commands of issue 20's move as they were before it, ``score``,
``reference`` and ``leaderboard`` added by issue 21): a change to the command line is a
deliberate edit of that file, never a side effect."""

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest

from experiments.cli import COMMANDS, build_parser

SNAPSHOT = Path(__file__).parent / "data" / "cli_flags.json"


def _flags(command: str) -> dict[str, dict]:
    parser = build_parser(command)
    sub = next(a for a in parser._actions
               if isinstance(a, argparse._SubParsersAction)).choices[command]
    flags: dict[str, dict] = {}
    for a in sub._actions:
        if not a.option_strings and a.dest != "help":
            flags[a.dest] = {"positional": True, "nargs": a.nargs}
            continue
        default = a.default
        if isinstance(default, (list, tuple)):
            default = [str(x) for x in default]
        elif not isinstance(default, (int, float, str, bool, type(None))):
            default = str(default)
        for s in a.option_strings:
            flags[s] = {"dest": a.dest, "nargs": a.nargs, "default": default,
                        "choices": sorted(map(str, a.choices)) if a.choices else None}
    return flags


def test_the_commands_and_their_flags_are_unchanged():
    snapshot = json.loads(SNAPSHOT.read_text(encoding="utf-8"))
    assert sorted(COMMANDS) == sorted(snapshot)
    for command in COMMANDS:
        assert _flags(command) == snapshot[command], command


@pytest.mark.parametrize("entry", [["-m", "experiments"], ["-m", "experiments.cli"]])
def test_python_m_runs_the_command_line(entry):
    out = subprocess.run([sys.executable, *entry, "--help"], capture_output=True, text=True,
                         check=True).stdout
    assert all(command in out for command in COMMANDS)
