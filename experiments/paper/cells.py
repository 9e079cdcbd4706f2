"""The grid's nine models and the Jw notation that every layer of ``experiments.paper`` shares.

Cells are numbered as in the paper's Fig. 12: No = 3 i + j + 1 for freeplay_i, friction_j
(No 1 = nominal, No 2-3 friction only, No 4 = freeplay 0.05, ...). This module sits at the
bottom of the package (protocol, analysis and report all import it, it imports none of them).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from baselines.named import PAPER_MANOEUVRES
from baselines.sinusoid import TwoPulseFamily
from steer_env.params import SteeringParams
from steer_env.quantities import FREEPLAY, FRICTION

# The paper's two manoeuvres and the track each runs on.
MANOEUVRES = PAPER_MANOEUVRES
INF_SIGN = "∞"


def fmt_jw(v: float, digits: int = 3) -> str:
    """Jw with ``digits`` decimals, inf as the infinity sign."""
    return f"{v:.{digits}f}" if math.isfinite(v) else INF_SIGN


def parse_jw(text: str) -> float:
    """The inverse of ``fmt_jw``: the infinity sign as inf, else the number (ValueError if
    the text is neither)."""
    return math.inf if text == INF_SIGN else float(text)


def model_index(fp_i: int, fr_j: int) -> int:
    """The 0-based index of the model with freeplay_i and friction_j (No - 1)."""
    return len(FRICTION.paper_grid) * fp_i + fr_j


def signal_params(params: Sequence[float]) -> dict[str, float]:
    """A two-pulse parameter row by the family's names (``TwoPulseFamily.names``: t1_s [s],
    a1_rad [rad], f1_hz [Hz], t2_s, a2_rad, f2_hz)."""
    return dict(zip(TwoPulseFamily.names, (float(v) for v in params), strict=True))


@dataclass(frozen=True)
class GridCell:
    """One model of the 3 x 3 grid; ``no`` 1..9 as in the paper's Fig. 12; freeplay [rad],
    kinetic = static friction [Nm]."""

    no: int
    freeplay_rad: float
    friction_nm: float

    @property
    def steering(self) -> SteeringParams:
        return SteeringParams(freeplay_rad=self.freeplay_rad,
                              friction_nm=self.friction_nm)

    @property
    def label(self) -> str:
        return f"No {self.no}: freeplay {self.freeplay_rad:.2f} rad, friction " \
               f"{self.friction_nm:.2f} Nm"


def grid_cells() -> list[GridCell]:
    """The nine models, No = 3 i + j + 1 for freeplay_i, friction_j."""
    return [GridCell(model_index(i, j) + 1, fp, fr)
            for i, fp in enumerate(FREEPLAY.paper_grid) for j, fr in enumerate(FRICTION.paper_grid)]


__all__ = ["INF_SIGN", "MANOEUVRES", "GridCell", "fmt_jw", "grid_cells", "model_index",
           "parse_jw", "signal_params"]
