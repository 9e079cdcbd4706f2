"""What a sweep gives: its rows (``GridResult``) and the robustness frontier read off them.

The frontier: per controller and friction, the freeplay at which success first drops below
``SUCCESS_THRESHOLD``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

from experiments.grid.spec import GridSpec

SUCCESS_THRESHOLD = 0.95


@dataclass
class GridResult:
    """What ``run_grid`` did: the rows (one per controller and cell, Python floats, inf for
    infeasible), how many units were computed now (``recomputed``: how many for each reason)
    and how many came from the cache, and the wall time [s]; ``removed_stale``: the figures of
    controllers no longer in the sweep that ``write_outputs`` removed."""

    spec: GridSpec
    controllers: list[str]
    rows: list[dict[str, Any]]
    computed: int
    cached: int
    wall_s: float
    controller_meta: dict[str, Any] = field(default_factory=dict)
    prepare_s: float = 0.0
    recomputed: dict[str, int] = field(default_factory=dict)
    removed_stale: list[str] = field(default_factory=list)

    @cached_property
    def _by_cell(self) -> dict[tuple[str, float, float, float, float], dict[str, Any]]:
        return {(r["controller"], r["speed_kmh"], r["static_ratio"], r["freeplay_rad"],
                 r["friction_nm"]): r for r in self.rows}

    def row(self, controller: str, speed_kmh: float, static_ratio: float, freeplay_rad: float,
            friction_nm: float) -> dict[str, Any]:
        """The row of one controller on one cell."""
        return self._by_cell[(controller, speed_kmh, static_ratio, freeplay_rad, friction_nm)]

    @property
    def slices(self) -> list[tuple[float, float]]:
        """(speed_kmh, static_ratio) of every freeplay x friction table of the grid."""
        return list(itertools.product(self.spec.speed_kmh, self.spec.static_ratio))



def frontier(result: GridResult, threshold: float = SUCCESS_THRESHOLD) -> list[dict[str, Any]]:
    """Per controller, speed, ratio and friction: the smallest freeplay [rad] of the grid at
    which the success rate first drops below ``threshold`` (None: not within the grid), and the
    largest freeplay up to which every cell succeeds that often."""
    out = []
    spec = result.spec
    for name in result.controllers:
        for speed, ratio, fr in itertools.product(spec.speed_kmh, spec.static_ratio,
                                                  spec.friction_nm):
            first = None
            last_ok = None
            for fp in spec.freeplay_rad:
                if result.row(name, speed, ratio, fp, fr)["success_rate"] < threshold:
                    first = fp
                    break
                last_ok = fp
            out.append({"controller": name, "speed_kmh": speed, "static_ratio": ratio,
                        "friction_nm": fr, "first_failing_freeplay_rad": first,
                        "max_robust_freeplay_rad": last_ok})
    return out



__all__ = ["SUCCESS_THRESHOLD", "GridResult", "frontier"]
