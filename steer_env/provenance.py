"""What every result file records: command, seed, package versions, git commit, machine."""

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


def provenance(command: str | None = None, seed: int | None = None) -> dict[str, Any]:
    """A dict to embed in result files."""
    return {
        "command": command if command is not None else " ".join(["steer-env", *sys.argv[1:]]),
        "seed": seed,
        "versions": versions(),
        "commit": git_commit(),
        "machine": machine(),
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
