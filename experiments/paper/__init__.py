"""The paper's experiments (Fig. 12, Fig. 10, the speed check), run, analysed and written.

One job a module, imported one way only (each imports those below it, none above):

- ``report``: the tables (markdown, CSV, JSON) and ``README.md`` (``templates/``), calling
  ``plots`` for the figures;
- ``analysis``: the statistics the tables' JSON and the README quote, and the conclusions;
- ``points``: Fig. 10 and the speed check, optimised point by point;
- ``protocol``: the runs' budgets and Fig. 12 with its polish rounds, resumable through
  ``checkpoint``;
- ``cells``: the grid's nine models and the Jw notation (``INF_SIGN``, ``fmt_jw``,
  ``model_index``) that all of them share.

The names below are the package's public API (``steer-env reproduce-paper`` uses them).
"""

from experiments.paper.analysis import paper_facts, pattern_stats
from experiments.paper.cells import (
    INF_SIGN,
    MANOEUVRES,
    GridCell,
    fmt_jw,
    grid_cells,
    model_index,
)
from experiments.paper.fidelity import neighbour_effects
from experiments.paper.points import Fig10Point, compute_walls, run_fig10, run_speed_check
from experiments.paper.protocol import (
    CrossTable,
    Fig12Result,
    cells_to_polish,
    run_fig12,
    transfer_candidates,
)
from experiments.paper.report import readme_text, write_fig10, write_fig12, write_speed_check

__all__ = [
    "INF_SIGN",
    "MANOEUVRES",
    "CrossTable",
    "Fig10Point",
    "Fig12Result",
    "GridCell",
    "cells_to_polish",
    "compute_walls",
    "fmt_jw",
    "grid_cells",
    "model_index",
    "neighbour_effects",
    "paper_facts",
    "pattern_stats",
    "readme_text",
    "run_fig10",
    "run_fig12",
    "run_speed_check",
    "transfer_candidates",
    "write_fig10",
    "write_fig12",
    "write_speed_check",
]
