"""Variants of the Fig. 12 protocol: the same nine optimisations and the 9 x 9 cross table on
another model, criterion, excitation or optimiser. Each names ONE hypothesis about why our
tables differ from the paper's (issue 25); ``experiments.paper.ablations`` runs them.

A ``Variant`` builds the runs (``spec``) and the signal family (``family``) of a manoeuvre;
the default variant builds exactly the runs of the paper reproduction (``results/paper``), so
its checkpoints are those of ``run_fig12`` without a variant.

Where a change alters the steering gear (ratio p, stiffness K), the viscous damping mu_phi
keeps the steering mode's damping ratio at the default's 0.5 (``damping_for``), so that each
variant changes one thing.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from baselines.evaluation import make_spec
from baselines.sinusoid import SignalBounds, TorqueBounds, TorquePulseFamily, TwoPulseFamily
from experiments.paper.cells import MANOEUVRES, GridCell, grid_cells
from steer_env.batch import EXCITATIONS, RunSpec
from steer_env.envs.config import EnvConfig
from steer_env.params import VEHICLES, CriterionParams, SteeringParams, VehicleParams
from steer_env.quantities import FRICTION
from steer_env.tracks import DEFAULT_SPEED_KMH

OPTIMISERS = ("cma", "grid_simplex")
# The steering lock under torque excitation: the envs' (``EnvConfig.psi_max_rad``) [rad].
STEERING_LOCK_RAD = float(EnvConfig.__dataclass_fields__["psi_max_rad"].default)
DEFAULT_DAMPING_RATIO = SteeringParams().damping_ratio


def damping_for(gear_ratio: float, stiffness_nm_per_rad: float,
                inertia_kgm2: float = SteeringParams().inertia_kgm2,
                ratio: float = DEFAULT_DAMPING_RATIO) -> float:
    """mu_phi [N m s/rad] that gives the steering mode (steering wheel held) the damping
    ``ratio``: ``ratio * 2 sqrt(p^2 K I_phi)``."""
    return ratio * 2.0 * math.sqrt(gear_ratio**2 * stiffness_nm_per_rad * inertia_kgm2)


@dataclass(frozen=True)
class Variant:
    """One protocol variant.

    ``name``: its folder and table name; ``hypothesis``: the one thing it tests;
    ``steering``: SteeringParams fields other than the grid's freeplay and friction (pairs
    name, value); ``vehicle``: a car of ``steer_env.params.VEHICLES``; ``speeds_kmh``: per
    manoeuvre (pairs; others run at the manoeuvre's default speed); ``optimise_a_y_limit_mps2``:
    the a_y limit the nine optimisations use (None: the criterion's, 4 m/s^2), the cross table
    always the criterion's; ``excitation``: 'angle' (the paper's) or 'torque' (the optimised
    signal is the driver's torque, the steering wheel stopped at ``STEERING_LOCK_RAD``);
    ``optimiser``: 'cma' (the reproduction's CMA-ES with its polish rounds) or
    'grid_simplex' (``baselines.simplex``: a coarse grid and a Nelder-Mead simplex, one polish
    round from the transfer candidates).
    """

    name: str
    hypothesis: str
    steering: tuple[tuple[str, float], ...] = ()
    vehicle: str = "single_track"
    speeds_kmh: tuple[tuple[str, float], ...] = ()
    optimise_a_y_limit_mps2: float | None = None
    excitation: str = "angle"
    optimiser: str = "cma"

    def __post_init__(self) -> None:
        if not self.name.replace("_", "").isalnum():
            raise ValueError(f"Variant.name = {self.name!r}: letters, digits and '_' only")
        self.base_steering()  # validates the fields (a ValueError names a bad one)
        if self.vehicle not in VEHICLES:
            raise ValueError(f"Variant.vehicle = {self.vehicle!r} is unknown: allowed "
                             f"{sorted(VEHICLES)}")
        bad = [m for m, _ in self.speeds_kmh if m not in MANOEUVRES]
        if bad:
            raise ValueError(f"Variant.speeds_kmh names {bad}: allowed {sorted(MANOEUVRES)}")
        if self.optimise_a_y_limit_mps2 is not None:
            CriterionParams(a_y_limit_mps2=self.optimise_a_y_limit_mps2)
        if self.excitation not in EXCITATIONS:
            raise ValueError(f"Variant.excitation = {self.excitation!r}: allowed {EXCITATIONS}")
        if self.optimiser not in OPTIMISERS:
            raise ValueError(f"Variant.optimiser = {self.optimiser!r}: allowed {OPTIMISERS}")

    def base_steering(self) -> SteeringParams:
        """The steering system without the grid's freeplay and friction."""
        fields = dict(self.steering)
        grid = {"freeplay_rad", "friction_nm", "friction_static_nm"} & set(fields)
        if grid:
            raise ValueError(f"Variant.steering sets {sorted(grid)}: the grid's own fields")
        return SteeringParams.create(**fields)

    def vehicle_params(self) -> VehicleParams:
        return VehicleParams.preset(self.vehicle)

    def speed_kmh(self, manoeuvre: str) -> float:
        return float(dict(self.speeds_kmh).get(manoeuvre,
                                               DEFAULT_SPEED_KMH[MANOEUVRES[manoeuvre]]))

    def cell_steering(self, cell: GridCell) -> SteeringParams:
        """The steering system of a grid model (static = kinetic friction, as the paper's)."""
        return self.base_steering().replace(freeplay_rad=cell.freeplay_rad,
                                            friction_nm=cell.friction_nm,
                                            friction_static_nm=cell.friction_nm)

    def spec(self, manoeuvre: str, cell: GridCell, *, optimise: bool = False) -> RunSpec:
        """The run of ``manoeuvre`` on a grid model; ``optimise``: as the nine optimisations
        see it (their a_y limit)."""
        if manoeuvre not in MANOEUVRES:
            raise ValueError(f"manoeuvre = {manoeuvre!r} is unknown: allowed "
                             f"{sorted(MANOEUVRES)}")
        lim = self.optimise_a_y_limit_mps2 if optimise else None
        criterion = None if lim is None else CriterionParams(a_y_limit_mps2=lim)
        spec = make_spec(MANOEUVRES[manoeuvre], self.speed_kmh(manoeuvre),
                         steering=self.cell_steering(cell), vehicle=self.vehicle_params(),
                         criterion=criterion)
        if self.excitation == "torque":
            spec = dataclasses.replace(spec, excitation="torque", psi_max_rad=STEERING_LOCK_RAD)
        return spec

    def family(self, manoeuvre: str) -> TwoPulseFamily:
        """One two-pulse family for all nine models (angle in rad, or torque in Nm): bounds of
        the model with the largest dead zone (largest freeplay and friction)."""
        widest = self.spec(manoeuvre, grid_cells()[-1])
        if self.excitation == "torque":
            return TorquePulseFamily(TorqueBounds.for_spec(widest))
        return TwoPulseFamily(SignalBounds.for_spec(widest))

    def describe(self) -> dict[str, Any]:
        """The variant's settings (JSON-able)."""
        return {"name": self.name, "hypothesis": self.hypothesis,
                "steering": dict(self.steering), "vehicle": self.vehicle,
                "speeds_kmh": dict(self.speeds_kmh),
                "optimise_a_y_limit_mps2": self.optimise_a_y_limit_mps2,
                "excitation": self.excitation, "optimiser": self.optimiser}


DEFAULT = Variant("default", "the reproduction as it is (results/paper)")

# The gear of ``ratio_x4``: four times the ratio at the same stiffness at the wheels (p^2 K), so
# the wheels, their damping and the friction gap at the wheels are the default's.
_P4 = 4.0 * SteeringParams().gear_ratio
_K4 = SteeringParams().stiffness_nm_per_rad / 16.0
# ``compliant`` / ``stiff``: an eighth / eight times the gear stiffness, mu_phi for the default
# damping ratio.
_K8 = SteeringParams().stiffness_nm_per_rad / 8.0
_KX8 = SteeringParams().stiffness_nm_per_rad * 8.0

_FRICTION_MAX_NM = max(FRICTION.paper_grid)


def _centring(k_sc: float, name: str, adjective: str) -> Variant:
    """A self-centring variant, described by where a wheel stuck at the grid's largest
    friction can sit (M_T0S / k_sc at the wheel, times p at the steering wheel)."""
    wheel = _FRICTION_MAX_NM / k_sc
    return Variant(name, f"{adjective}self-centring k_sc = {k_sc:g} N m/rad pulls stuck wheels "
                   f"back (a wheel stuck at {_FRICTION_MAX_NM:g} Nm sits within "
                   f"{1e3 * wheel:.1f} mrad, {SteeringParams().gear_ratio * wheel:.2f} rad of "
                   "steering wheel)", steering=(("centring_stiffness_nm_per_rad", k_sc),))


ABLATIONS: tuple[Variant, ...] = (
    _centring(1000.0, "centring_1000", ""),
    _centring(5000.0, "centring_5000", "strong "),
    Variant("a_y_margin", "a margin to the a_y constraint: optimised to a_y <= 3.6 m/s^2, "
            f"evaluated at the criterion's {CriterionParams().a_y_limit_mps2:g}",
            optimise_a_y_limit_mps2=3.6),
    Variant("slower", "slower manoeuvres leave margins: avoiding at 35 km/h, overtaking at "
            "60 km/h", speeds_kmh=(("avoiding", 35.0), ("overtaking", 60.0))),
    Variant("ratio_x4", f"pulses large against the freeplay: gear ratio x4 (p = {_P4:g}) at the "
            "same stiffness at the wheels (p^2 K), so the signals are 4x the default's",
            steering=(("gear_ratio", _P4), ("stiffness_nm_per_rad", _K4))),
    Variant("compliant", f"a compliant gear: K = {_K8:g} N m/rad, an eighth of the default's "
            "(the gear twists under the aligning moment; the friction gap M_T0S / (p K) is 8x "
            "the default's)",
            steering=(("stiffness_nm_per_rad", _K8),
                      ("damping_nms_per_rad", damping_for(SteeringParams().gear_ratio, _K8)))),
    Variant("stiff", f"a stiff gear: K = {_KX8:g} N m/rad, 8x the default's (the friction gap "
            "M_T0S / (p K) an eighth: friction's offset of the wheels small against the "
            "signal)",
            steering=(("stiffness_nm_per_rad", _KX8),
                      ("damping_nms_per_rad", damping_for(SteeringParams().gear_ratio, _KX8)))),
    Variant("twin_track", "the car model: twin-track with roll and load transfer",
            vehicle="twin_track"),
    Variant("paper_precision", "the optimiser's precision: a coarse grid and a simplex (what "
            "the paper could afford), which may leave margins", optimiser="grid_simplex"),
)
TORQUE_VARIANTS: tuple[Variant, ...] = tuple(
    Variant(f"torque_{car}", f"torque excitation ({car} car): the optimised signal is the "
            "driver's torque; freeplay and stick-slip act inside the loop",
            vehicle=car, excitation="torque") for car in ("single_track", "twin_track"))


def by_name(variants: tuple[Variant, ...] | list[Variant]) -> Mapping[str, Variant]:
    """Variants by name (a ValueError on a repeated name)."""
    out: dict[str, Variant] = {}
    for v in variants:
        if v.name in out:
            raise ValueError(f"two variants are named {v.name!r}")
        out[v.name] = v
    return out


__all__ = ["ABLATIONS", "DEFAULT", "OPTIMISERS", "STEERING_LOCK_RAD", "TORQUE_VARIANTS",
           "Variant", "by_name", "damping_for"]
