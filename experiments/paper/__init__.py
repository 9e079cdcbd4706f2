"""The paper's experiments (Fig. 12, Fig. 10, the speed check), run, analysed and written, and
the fidelity study of issue 25 (the paper's tables as data, ablations, torque excitation, a
preset, the paper's recommendation tested).

One job a module, imported one way only (each imports those above it in this list, none
below), bottom first:

- ``cells``: the grid's nine models and the Jw notation (``INF_SIGN``, ``fmt_jw``,
  ``model_index``) that all of them share;
- ``reference``: the paper's own Fig. 12 (``data/fig12_paper.json``);
- ``fidelity``: a table's statistics against the paper's pattern, and the verdict;
- ``summary``: a written Fig. 12 result read back;
- ``variants``: the protocol's variants (one hypothesis each); ``preset``: the preset variant;
- ``protocol``: the runs' budgets and Fig. 12 with its polish rounds, on any variant,
  resumable through ``checkpoint``;
- ``points``: Fig. 10 and the speed check, optimised point by point;
- ``analysis``: the statistics the tables' JSON and the README quote;
- ``report``: the tables (markdown, CSV, JSON) and the README's facts (``templates/``), calling
  ``plots`` for the figures;
- ``ablations``: running variants and comparing their tables with the paper's and the
  default; ``torque``: the torque conjecture's answer; ``sidebyside``: our Fig. 12 beside the
  paper's (``fig12_vs_paper.md``); ``recommendation``: the paper's advice tested;
- ``parts``: the extra parts of ``steer-env reproduce-paper`` (ablations, torque, preset,
  recommendation);
- ``discussion``: ``README.md``'s discussion and the README itself (``readme_text``), from the
  written results of every part.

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
from experiments.paper.discussion import readme_text
from experiments.paper.fidelity import neighbour_effects
from experiments.paper.points import Fig10Point, compute_walls, run_fig10, run_speed_check
from experiments.paper.protocol import (
    CrossTable,
    Fig12Result,
    cells_to_polish,
    run_fig12,
    transfer_candidates,
)
from experiments.paper.report import write_fig10, write_fig12, write_speed_check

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
