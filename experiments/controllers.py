"""The benchmark's controller registry, the composition root of what a sweep drives: the named
controllers that do not learn (``baselines.named``), trained agents registered by name
(``register_controller``, e.g. the shipped runs of ``steer-env reproduce``), and any
``steer-env train`` run directory, resolved through ``agents.controller`` (the ``rl`` extra).
"""

from __future__ import annotations

import re
from pathlib import Path

from baselines.controller import ControllerFactory
from baselines.named import ALIASES, DEFAULT_CONTROLLERS, NAMED_CONTROLLERS

CONTROLLERS: dict[str, ControllerFactory] = dict(NAMED_CONTROLLERS)


def register_controller(name: str, factory: ControllerFactory) -> None:
    """Add (or replace) a named controller of the grid (a trained agent, say)."""
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", name):
        raise ValueError(f"controller name {name!r} must be letters, digits, '-', '_' or '.'")
    CONTROLLERS[name] = factory


def resolve_controller(spec: str) -> tuple[str, ControllerFactory]:
    """A controller name of the registry (or alias) or a path to an SB3 run directory ->
    (canonical name, factory). Unknown names and unusable paths raise ValueError."""
    key = ALIASES.get(spec, spec)
    if key in CONTROLLERS:
        return key, CONTROLLERS[key]
    path = Path(spec)
    if path.exists():
        if not path.is_dir():
            raise ValueError(f"controller {spec!r} is a file; an SB3 controller is a run "
                             "directory (steer-env train --run-dir)")
        try:
            from agents.controller import controller_factory
        except ImportError as exc:
            raise ValueError(
                f"controller {spec!r} is a path, but the SB3 run-directory adapter "
                f"(agents.controller.controller_factory; the 'rl' extra: pip install "
                f"'steer-env[rl]') could not be loaded: {exc}") from exc
        return str(path), controller_factory(path)
    allowed = sorted([*CONTROLLERS, *ALIASES])
    raise ValueError(f"controller {spec!r} is unknown: use one of {allowed} or a path to an SB3 "
                     "run directory")


def controller_slug(name: str) -> str:
    """A file-name-safe form of a controller name or path."""
    s = re.sub(r"[^A-Za-z0-9_.-]+", "_", name.strip("/")).strip("._") or "controller"
    return s[-80:]


__all__ = ["CONTROLLERS", "DEFAULT_CONTROLLERS", "controller_slug", "register_controller",
           "resolve_controller"]
