"""The quantities an episode randomises, described once: one ``Quantity`` per freeplay, kinetic
and static friction and speed, with its limits, the envs' default range, the paper's grid
values, its observation scale, its kernel column, its name (the ``EpisodeParams`` field, reset
option, info key, ``SteeringParams`` field and grid column) and its command-line flag.

Everything that checks, draws, observes, sweeps or documents one of them reads it here:
``SteeringParams``' ranges, the envs' keywords, reset options, context and privileged
observations, the grid's axes, the command lines' flags and help texts. Also here, because each
is the one rule of its kind: the static friction of a kinetic one and a static / kinetic ratio
(``static_friction_nm``), and a grid cell (``Cell``), a fixed set of the quantities as the reset
options that play it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from steer_env.physics import layout


@dataclass(frozen=True)
class Quantity:
    """One randomised episode quantity.

    ``name``: at once the ``EpisodeParams`` field, the reset-option / ``set_params`` key, the info
    key, the context-observation name (``context_<name>``) and the grid's column.
    ``limits``: the hard limits of any value (the model's). ``default_range``: the envs' default
    uniform draw (None: not drawn by default). ``paper_grid``: the values of the paper's Fig. 12
    grid (None: not an axis of it). ``fixed_field`` / ``range_field``: the ``EnvConfig``
    keywords that fix it or give its uniform draw (None: derived from the others).
    ``kernel_column``: the kernel's parameter column (``steer_env.physics.layout``) the value
    fills directly (None: a change re-packs the row, the slow path). ``obs_scale``: SI units
    per unit of the scaled observation. ``label`` and ``unit``: what it is, for tables, docs
    and help texts; ``flag``: its command-line option.
    """

    name: str
    label: str
    unit: str
    limits: tuple[float, float]
    default_range: tuple[float, float] | None
    paper_grid: tuple[float, ...] | None
    fixed_field: str | None
    range_field: str | None
    kernel_column: int | None
    obs_scale: float
    flag: str

    def help(self, what: str = "values") -> str:
        """A command-line help text: ``what`` of the quantity, its unit and limits, and the
        paper's grid where it has one."""
        lo, hi = self.limits
        text = f"{self.label} [{self.unit}]: {what} in [{lo:g}, {hi:g}]"
        if self.paper_grid is not None:
            text += " (default: the paper's " + " ".join(f"{v:g}" for v in self.paper_grid) + ")"
        return text


FREEPLAY = Quantity(
    name="freeplay_rad", label="freeplay e0 of the steering gear",
    unit="steering-wheel rad", limits=(0.0, 0.5), default_range=(0.0, 0.10),
    paper_grid=(0.0, 0.05, 0.10), fixed_field="freeplay_rad", range_field="freeplay_range_rad",
    kernel_column=layout.P_FREEPLAY, obs_scale=0.1, flag="--freeplay-rad")
FRICTION = Quantity(
    name="friction_nm", label="kinetic king-pin friction M_T0K", unit="Nm", limits=(0.0, 500.0),
    default_range=(0.0, 8.10), paper_grid=(0.0, 4.05, 8.10), fixed_field="friction_nm",
    range_field="friction_range_nm", kernel_column=layout.P_MK, obs_scale=10.0,
    flag="--friction-nm")
# derived: the static / kinetic ratio times the kinetic friction unless set
FRICTION_STATIC = Quantity(
    name="friction_static_nm", label="static king-pin friction M_T0S", unit="Nm",
    limits=(0.0, 500.0), default_range=None, paper_grid=None, fixed_field=None, range_field=None,
    kernel_column=layout.P_MS, obs_scale=10.0, flag="--friction-static-nm")
# the track's default unless fixed or drawn
SPEED = Quantity(
    name="speed_kmh", label="forward speed", unit="km/h", limits=(5.0, 200.0),
    default_range=None, paper_grid=None, fixed_field="speed_kmh", range_field="speed_range_kmh",
    kernel_column=None, obs_scale=90.0, flag="--speed-kmh")

EPISODE_PARAMS: tuple[Quantity, ...] = (FREEPLAY, FRICTION, FRICTION_STATIC, SPEED)
PARAM_NAMES: tuple[str, ...] = tuple(p.name for p in EPISODE_PARAMS)
BY_NAME: dict[str, Quantity] = {p.name: p for p in EPISODE_PARAMS}
# M_T0S / M_T0K: 1 is the paper's grid
STATIC_RATIO_LIMITS = (1.0, 10.0)


def static_friction_nm(kinetic_nm: Any, ratio: Any) -> Any:
    """The static friction M_T0S [Nm] of a kinetic one and a static / kinetic ratio (floats or
    arrays): their product, within the static friction's limits."""
    static = kinetic_nm * ratio
    if isinstance(static, np.ndarray):
        return np.minimum(static, FRICTION_STATIC.limits[1])
    return min(static, FRICTION_STATIC.limits[1])


class Cell(NamedTuple):
    """One cell of a grid: the quantities fixed for its episodes (speed [km/h], static /
    kinetic friction ratio, freeplay [rad], kinetic friction [Nm])."""

    speed_kmh: float
    static_ratio: float
    freeplay_rad: float
    friction_nm: float

    @property
    def friction_static_nm(self) -> float:
        return static_friction_nm(self.friction_nm, self.static_ratio)

    def options(self) -> dict[str, float]:
        """The reset options that play this cell."""
        return {FREEPLAY.name: self.freeplay_rad, FRICTION.name: self.friction_nm,
                FRICTION_STATIC.name: self.friction_static_nm, SPEED.name: self.speed_kmh}


__all__ = ["BY_NAME", "EPISODE_PARAMS", "FREEPLAY", "FRICTION", "FRICTION_STATIC", "PARAM_NAMES",
           "SPEED", "STATIC_RATIO_LIMITS", "Cell", "Quantity", "static_friction_nm"]
