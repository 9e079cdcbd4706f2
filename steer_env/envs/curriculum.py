"""The envs' gate curriculum: every gate edge moved outwards by ``gate_widen_m`` [m] (0 = the
standard track), applied to a row at its next reset (``EnvConfig.gate_widen_m``,
``set_curriculum``; ``agents.curriculum`` narrows it as training succeeds)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from steer_env.params import check_range

GATE_WIDEN_LIMITS_M = (0.0, 5.0)


class GateWidening:
    """The track's segments (the kernel's ``SEG`` rows: x_start, x_end, y_right, y_left,
    is_gate) with every gate widened by ``gate_widen_m``; road edges stay."""

    def __init__(self, segments: NDArray[np.float64], gate_widen_m: float = 0.0) -> None:
        self._template = segments.copy()
        self.segments = self._template
        self.gate_widen_m = 0.0
        self.set(gate_widen_m)

    def set(self, gate_widen_m: float) -> None:
        w = check_range("LaneChangeEnv", "gate_widen_m", gate_widen_m, *GATE_WIDEN_LIMITS_M)
        seg = self._template.copy()
        gates = seg[:, 4] > 0.5
        seg[gates, 2] -= w
        seg[gates, 3] += w
        self.segments = seg
        self.gate_widen_m = w


__all__ = ["GATE_WIDEN_LIMITS_M", "GateWidening"]
