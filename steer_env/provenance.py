"""What every result file records: command, seed, package versions, git commit, machine; and
the same in short for files without a JSON body (a CSV's first line, a PNG's text chunks).

The command is this process's: the command line a CLI handler declared (``set_command``), else
``steer-env`` and ``sys.argv``.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

_PACKAGES = ("steer-env", "numpy", "numba", "gymnasium", "cma", "stable-baselines3", "torch")


def git_commit() -> str:
    """The current commit (with '-dirty' when tracked code outside results/ has changes), or
    'unknown' outside a git checkout."""
    here = Path(__file__).resolve().parent
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                             text=True, timeout=5, check=True).stdout.strip()
        top = subprocess.run(["git", "rev-parse", "--show-toplevel"], cwd=here,
                             capture_output=True, text=True, timeout=5, check=True).stdout.strip()
        # changed code makes a result "-dirty"; the results being written do not
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--",
                                ".", ":(exclude)results"], cwd=top, capture_output=True,
                               text=True, timeout=5).stdout
        return sha + ("-dirty" if dirty.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


_COMMIT: list[str] = []


def commit_once() -> str:
    """``git_commit()``, asked once per process (figures and CSV lines ask for it often)."""
    if not _COMMIT:
        _COMMIT.append(git_commit())
    return _COMMIT[0]


_COMMAND: list[str] = []


def set_command(command: str | None) -> None:
    """Declare the command this process runs (the CLI does, per command); None forgets it."""
    _COMMAND.clear()
    if command is not None:
        _COMMAND.append(command)


def current_command() -> str:
    """The declared command (``set_command``), else ``steer-env`` and this process's
    arguments."""
    return _COMMAND[0] if _COMMAND else " ".join(["steer-env", *sys.argv[1:]])


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


def machine() -> str:
    """The CPU model and the number of cores this process sees (wall times depend on both)."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores"


def provenance(command: str | None = None, seed: int | None = None,
               stamp: bool = True) -> dict[str, Any]:
    """A dict to embed in result files. ``stamp=False`` leaves out the creation time, for files
    that must be bitwise the same when the same command at the same commit rewrites them
    (``grid.json``: its invocation's time is in ``grid_run.json``)."""
    out = {
        "command": command if command is not None else current_command(),
        "seed": seed,
        "versions": versions(),
        "commit": git_commit(),
        "machine": machine(),
    }
    if stamp:
        out["created_utc"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
    return out


def provenance_line(command: str | None = None) -> str:
    """One line for a CSV's head: ``# made by: COMMAND; commit: SHA``."""
    cmd = (command if command is not None else current_command()).replace("\n", " ")
    return f"# made by: {cmd}; commit: {commit_once()}"


def png_metadata(command: str | None = None) -> dict[str, str]:
    """A PNG's text chunks: the command that drew it and the commit."""
    cmd = command if command is not None else current_command()
    return {"Description": f"made by: {cmd}", "Source": f"steer-env commit {commit_once()}"}
