"""The robustness benchmark: controllers x freeplay x friction (x speed x ratio) x seeds.

On one track: a freeplay x friction grid, optionally with speeds and static/kinetic friction
ratios.

Every (controller, cell) is one unit of work (``baselines.rollout.run_cell``, the one cell
evaluator): its episodes run in the track's env with the
cell's freeplay [rad], kinetic friction [Nm], static friction (= ratio x kinetic) and speed
[km/h] fixed through ``reset(options=...)``, one episode per seed (one only when the controller
is deterministic: the env is then deterministic too). Each finished unit is written at once,
atomically, to ``DIR/cells/<controller>/<cell>.json``; a later run with the same ``DIR`` reuses
every unit whose content-addressed key matches (``experiments.grid.cache``: the controller's
identity, the track, the cell, the seeds, the code version), so a killed sweep continues where
it stopped, with no unit done twice and no half-written file, and a changed controller or code
is recomputed. Units run on a backend
(``BACKENDS``): ``local`` (this process) or ``ray`` (Ray tasks, ``experiments.grid.ray``; the
same numbers, resumable the same way; the contract: ``experiments.grid.backend``). Results
(``write_outputs``):

- ``grid.json``: ``rows[]`` (one per controller and cell: ``controller``, ``freeplay_rad``,
  ``friction_nm``, ``speed_kmh``, ``static_ratio``, ``success_rate``, ``jw`` (mean Jw over the
  episodes; null = infinite, i.e. some episode infeasible), ``jw_feasible_mean``, ``jw_worst``,
  the three terms ``jw_steering`` / ``jw_precision`` / ``jw_comfort`` (means over the feasible
  episodes), ``failures`` (cause -> count), ``jw_optimum_cell`` (the per-cell optimised open-loop
  Jw, Fig. 12's diagonal, where ``results/paper`` has the cell) and ``regret`` (``jw -
  jw_optimum_cell``), the spec, the frontier and provenance (nothing of the invocation: a
  rerun rewrites it bitwise);
- ``grid_run.json``: the invocation (time, wall times, units computed and why, the stale
  figures removed);
- ``grid.csv`` (a provenance line, then the rows, long form; inf written as ``inf``),
  ``grid.md`` (tables per controller), ``heatmaps/<controller>_<metric>.png``,
  ``grid_overview.png`` (controllers side by side: success rate and Jw over the grid),
  ``frontier.png`` (per controller and friction, the freeplay at which success first drops
  below 95 %); figures of controllers no longer in the sweep are removed.

One job a module, imported one way (each only those above it in this list): ``spec`` (the
grid), ``cache`` (a unit's file), ``backend`` (the backend contract), ``local`` (the local
backend), ``ray`` (the Ray backend), ``result`` (the rows, the frontier), ``runner`` (the
sweep), ``plots`` (the figures), ``report`` (the files).
"""

from experiments.grid.report import csv_text, markdown, write_outputs
from experiments.grid.result import SUCCESS_THRESHOLD, GridResult, frontier
from experiments.grid.runner import BACKENDS, run_grid
from experiments.grid.spec import GridSpec, parse_axis

__all__ = [
    "BACKENDS",
    "SUCCESS_THRESHOLD",
    "GridResult",
    "GridSpec",
    "csv_text",
    "frontier",
    "markdown",
    "parse_axis",
    "run_grid",
    "write_outputs",
]
