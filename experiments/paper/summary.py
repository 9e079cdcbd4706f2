"""A written Fig. 12 result read back: the ``fig12_<manoeuvre>.json`` that
``experiments.paper.report.write_fig12`` writes into a folder (``results/paper``, a variant's
folder under it, another car's), for the pages that set several of them side by side
(``experiments.paper.ablations``, ``experiments.paper.vehicles``, the README).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from experiments.paper.cells import parse_jw


@dataclass(frozen=True)
class Fig12Summary:
    """One manoeuvre's written result: ``jw`` (9, 9) signal s on model m; ``params`` the nine
    optima's parameters by name; ``own_a_y_max`` [m/s^2] of each on its own model; the speed
    [km/h]; the wall time [s] of each computed stage; the command that wrote it; the
    variant's settings (empty for the reproduction itself)."""

    manoeuvre: str
    jw: NDArray[np.float64]
    params: tuple[dict[str, float], ...]
    own_a_y_max: tuple[float, ...]
    speed_kmh: float
    stage_walls: tuple[tuple[str, float], ...]
    command: str
    variant: dict[str, Any]

    @property
    def compute_wall_s(self) -> float:
        """The time its stages took when computed [s]."""
        return sum(w for _, w in self.stage_walls)

    @property
    def amplitude_unit(self) -> str:
        """'rad' (steering-wheel angle) or 'Nm' (driver torque) of the signals' amplitudes."""
        return "Nm" if "a1_nm" in self.params[0] else "rad"

    def amplitudes(self) -> tuple[float, ...]:
        """The first pulse's amplitude A1 of each optimum."""
        key = "a1_nm" if self.amplitude_unit == "Nm" else "a1_rad"
        return tuple(float(p[key]) for p in self.params)


def load_fig12(folder: str | Path, manoeuvre: str) -> Fig12Summary | None:
    """The summary of ``folder/fig12_<manoeuvre>.json``; None if there is none."""
    path = Path(folder) / f"fig12_{manoeuvre}.json"
    if not path.is_file():
        return None
    data = json.loads(path.read_text(encoding="utf-8"))
    return Fig12Summary(
        manoeuvre=manoeuvre,
        jw=np.array([[parse_jw(v) for v in row] for row in data["jw_signal_by_model"]]),
        params=tuple(dict(c["params"]) for c in data["cells"]),
        own_a_y_max=tuple(float(c["own_a_y_max_mps2"]) for c in data["cells"]),
        speed_kmh=float(data["speed_kmh"]),
        stage_walls=tuple((str(s["stage"]), float(s["wall_s"])) for s in data["stages"]),
        command=str(data["provenance"]["command"]),
        variant=dict(data.get("variant", {})))


__all__ = ["Fig12Summary", "load_fig12"]
