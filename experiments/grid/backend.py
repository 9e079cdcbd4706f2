"""The contract of a grid backend, stated once: how it gets its units, how it hands back results.

The backends: ``experiments.grid.local`` (this process) and
``experiments.grid.ray`` (Ray tasks); ``experiments.grid.runner.BACKENDS`` names them.

A backend is called as ``backend(todo, spec, out_dir, contexts, done, **options)``:

- ``todo``: the units to run, each ``(controller name, factory, cell)``;
- ``contexts(cell)``: the ``CellContext`` that builds a controller for the cell
  (``factory(contexts(cell))``);
- ``done(name, cell, result, meta)``: to be called once per finished unit, on the caller's
  process, with ``run_cell``'s result and the controller's meta (``controller_meta``); the
  runner writes the unit's cache file there, so a killed sweep loses no finished unit;
- ``options``: the backend's own keywords (``--backend ray``: ``address``, ``max_in_flight``);
  a backend refuses keywords it does not know.

Every backend gives the same numbers: a unit's episodes do not depend on where or beside what
they run. A sweep that cannot finish raises ``SweepStopped`` (``SweepInterrupted`` on SIGINT,
``SweepFailed`` when units failed for reasons outside them, e.g. a Ray worker that kept
crashing; ``experiments.errors``): its message says what was kept and how to resume; the CLI
prints it and exits with ``exit_code``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Protocol

from baselines.controller import CellContext, ControllerFactory
from experiments.errors import SweepFailed, SweepInterrupted, SweepStopped
from experiments.grid.spec import GridSpec
from steer_env.quantities import Cell

Unit = tuple[str, ControllerFactory, Cell]
Contexts = Callable[[Cell], CellContext]
Done = Callable[[str, Cell, dict[str, Any], dict[str, Any]], None]


class Backend(Protocol):
    """Runs a sweep's units (see the module docstring)."""

    def __call__(self, todo: Sequence[Unit], spec: GridSpec, out_dir: Path, contexts: Contexts,
                 done: Done, **options: Any) -> None: ...


__all__ = ["Backend", "Contexts", "Done", "SweepFailed", "SweepInterrupted", "SweepStopped",
           "Unit"]
