"""Model parameters as frozen, validated dataclasses (SI units throughout).

Every field is checked on construction; a bad value raises ``ValueError`` naming the field and
its allowed range. Derived quantities are read-only properties, never stored twice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any, Literal

import numpy as np

from steer_env.physics.layout import GRAVITY_MPS2
from steer_env.quantities import FREEPLAY, FRICTION, FRICTION_STATIC, SPEED


def check_range(owner: str, name: str, value: Any, lo: float, hi: float) -> float:
    """Return ``value`` as float if it is a finite number in [lo, hi], else raise ValueError
    (a bool is not a number here, though Python would make it 0.0 or 1.0)."""
    try:
        if isinstance(value, (bool, np.bool_)):
            raise TypeError
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(
            f"{owner}.{name} must be a number in [{lo}, {hi}], got {value!r}"
        ) from None
    if not math.isfinite(v) or v < lo or v > hi:
        raise ValueError(f"{owner}.{name} = {value!r} is out of range: allowed [{lo}, {hi}]")
    return v


def validate_ranges(obj: Any, owner: str | None = None) -> None:
    """Check (and coerce to float) every field of the dataclass ``obj`` declared with
    ``ranged_field``; a value out of its range is a ValueError naming the field (as
    ``owner.field``, owner defaulting to the class name). A field whose default is None may
    be None."""
    owner = type(obj).__name__ if owner is None else owner
    for f in fields(obj):
        rng = f.metadata.get("range")
        if rng is None:
            continue
        value = getattr(obj, f.name)
        if value is None and f.default is None:
            continue
        object.__setattr__(obj, f.name, check_range(owner, f.name, value, *rng))


def ranged_field(default: float | None, lo: float, hi: float, doc: str) -> Any:
    """A dataclass field with its allowed range [lo, hi] and a description (units), checked by
    ``validate_ranges`` in ``__post_init__`` (a None default: the field is optional)."""
    return field(default=default, metadata={"range": (lo, hi), "doc": doc})


def _reject_unknown(cls: type, kwargs: dict[str, Any]) -> None:
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(kwargs) - names)
    if unknown:
        raise TypeError(
            f"{cls.__name__} got unknown field(s) {unknown}; allowed: {sorted(names)}"
        )


@dataclass(frozen=True)
class SteeringParams:
    """Steering system of eq. (13)-(15): gear with freeplay, king-pins with dry friction.

    Torques on the steered-wheel side unless the name says steering wheel. ``freeplay_rad`` is
    ``(delta - p*gamma)_0``: half the dead zone, in steering-wheel radians.
    ``friction_static_nm=None`` means "equal to the kinetic value" (the paper's grid).
    The default ``damping_nms_per_rad`` gives the steering mode (steering wheel held) a damping
    ratio of about 0.5: ``0.5 * 2 * sqrt(p^2 K I_phi)``.
    """

    freeplay_rad: float = ranged_field(0.0, *FREEPLAY.limits, FREEPLAY.label)
    friction_nm: float = ranged_field(0.0, *FRICTION.limits, FRICTION.label)
    friction_static_nm: float | None = None
    gear_ratio: float = ranged_field(18.0, 1.0, 100.0,
                                     "p, steering-wheel rad per steered-wheel rad")
    stiffness_nm_per_rad: float = ranged_field(115.0, 1.0, 1e5, "K_psiphi, steering-wheel side")
    inertia_kgm2: float = ranged_field(4.0, 0.01, 100.0, "I_phi, both wheels about the king-pins")
    damping_nms_per_rad: float = ranged_field(386.0, 0.0, 1e5, "mu_phi, viscous, wheel side")
    centring_stiffness_nm_per_rad: float = ranged_field(0.0, 0.0, 1e5,
                                                        "k_sc, self-centring, wheel side")
    stribeck_velocity_rad_s: float = ranged_field(
        0.0, 0.0, 100.0, "Stribeck velocity of the kinetic law; 0 = Coulomb (default)"
    )
    steering_wheel_inertia_kgm2: float = ranged_field(0.04, 1e-4, 10.0, "I_psi (torque excitation)")
    steering_wheel_damping_nms_per_rad: float = ranged_field(
        0.3, 0.0, 100.0, "c_psi (torque excitation)"
    )

    def __post_init__(self) -> None:
        if self.friction_static_nm is None:
            object.__setattr__(self, "friction_static_nm", self.friction_nm)
        validate_ranges(self)
        ms = check_range(type(self).__name__, "friction_static_nm", self.friction_static_nm,
                         *FRICTION_STATIC.limits)
        if ms < self.friction_nm:
            raise ValueError(
                f"SteeringParams.friction_static_nm = {ms} is out of range: allowed "
                f"[friction_nm = {self.friction_nm}, {FRICTION_STATIC.limits[1]}]"
            )
        object.__setattr__(self, "friction_static_nm", ms)

    @classmethod
    def create(cls, **kwargs: Any) -> SteeringParams:
        """Like the constructor, with a clear error for misspelt field names."""
        _reject_unknown(cls, kwargs)
        return cls(**kwargs)

    def replace(self, **changes: Any) -> SteeringParams:
        _reject_unknown(type(self), changes)
        return replace(self, **changes)

    @property
    def wheel_stiffness_nm_per_rad(self) -> float:
        """Gear stiffness seen at the steered wheels, p^2 * K_psiphi [Nm/rad]."""
        return self.gear_ratio**2 * self.stiffness_nm_per_rad

    @property
    def natural_frequency_rad_s(self) -> float:
        """Steering mode with the steering wheel held, no freeplay [rad/s]."""
        return math.sqrt(self.wheel_stiffness_nm_per_rad / self.inertia_kgm2)

    @property
    def damping_ratio(self) -> float:
        """Damping ratio of the steering mode with the steering wheel held."""
        crit = 2.0 * math.sqrt(self.wheel_stiffness_nm_per_rad * self.inertia_kgm2)
        return self.damping_nms_per_rad / crit

    @property
    def friction_gap_rad(self) -> float:
        """Static friction seen through the gear, M_T0S / (p K), steering-wheel rad (eq. 12)."""
        return self.friction_static_nm / (self.gear_ratio * self.stiffness_nm_per_rad)

    @property
    def effective_dead_zone_rad(self) -> float:
        """Half-width of the effective dead zone of eq. (12): freeplay + M_T0S/(p K)."""
        return self.freeplay_rad + self.friction_gap_rad


@dataclass(frozen=True)
class VehicleParams:
    """The car at constant forward speed: single-track (DESIGN.md 2.3) or twin-track with roll.

    ``tyre`` is ``"magic"`` (simplified Magic Formula) or ``"linear"``. The Magic Formula peak
    is ``D = mu * F_z`` and its slope at zero is the cornering stiffness, so
    ``B = C_alpha / (C * D)``. ``trail_m`` is pneumatic plus caster trail: the aligning moment
    about the king-pins is ``M_phi = -trail_m * F_yf``.

    ``model="single_track"`` (default): one tyre per axle, the fields up to
    ``curvature_factor``. ``model="twin_track"`` adds four wheels and a roll degree of freedom
    of the sprung mass (``steer_env.physics.vehicle.twin_track_forces``); the axle cornering
    stiffnesses are then the sums of the two wheels' at the static load, so both models share
    one linear limit. The twin-track fields (ignored by the single-track model), their defaults and
    sources, for the same 1500 kg car:

    - ``track_front_m`` / ``track_rear_m`` = 1.55 m: a mid-size saloon of this mass and
      wheelbase (e.g. VW Passat B6: 2.71 m wheelbase, 1.55 / 1.55 m tracks), inside the 1.8 m
      body.
    - ``cg_height_m`` = 0.55 m: passenger-car CG heights measured by NHTSA are 0.5-0.6 m
      (Heydinger et al., SAE 1999-01-1336; Gillespie, *Fundamentals of Vehicle Dynamics*,
      1992).
    - ``roll_centre_height_front_m`` = 0.05 m, ``..._rear_m`` = 0.10 m: production cars have
      front roll centres at 0-100 mm and rear at 50-150 mm, saloons mid-range (race.software,
      "Roll Centre Height"; the geometry as in Milliken & Milliken, *Race Car Vehicle
      Dynamics*, 1995).
    - ``unsprung_mass_front_kg`` / ``..._rear_kg`` = 80 kg per axle (about 40 kg per corner:
      wheel, tyre, brake, hub, half the links), at ``unsprung_cg_height_m`` = 0.30 m, the
      loaded radius of a 205/55 R16 tyre (Milliken & Milliken treat this unsprung part of the
      load transfer separately, as here).
    - ``roll_inertia_kgm2`` = 500 kg m^2: the sprung mass about its own CG's x-axis; NHTSA's
      measured roll inertias of mid-size cars are 400-700 kg m^2 (Garrott et al., SAE 881767).
    - ``roll_stiffness_front_nm_per_rad`` = 60 kNm/rad, ``..._rear_...`` = 40 kNm/rad: a 60 %
      front share, usual for front-engined saloons (Milliken & Milliken), and a roll gradient
      of 4.1 deg/g (``roll_gradient_rad_per_mps2``), inside the 3-7 deg/g usually quoted for
      passenger cars (Gillespie).
    - ``roll_damping_front_nms_per_rad`` = 2500, ``..._rear_...`` = 1700 N m s/rad: a roll
      damping ratio of 0.3 (``roll_damping_ratio``), within the 0.2-0.4 of passenger-car
      dampers (Gillespie).
    - ``load_shape_a4`` = 1.82, ``load_scale_a5_per_n`` = 0.208e-3 1/N: the load dependence of
      the cornering stiffness, ``C_alpha(F_z) ~ sin(a4 * atan(a5 * F_z))`` (degressive), of
      Bakker, Nyborg & Pacejka, "Tyre modelling for use in vehicle dynamics studies", SAE
      870421 (1987), the form also in Pacejka, *Tire and Vehicle Dynamics*, ch. 4 (there a4 = 2,
      ``p_Ky1``/``p_Ky2``). Only its shape is used: each wheel's curve is scaled so that at its
      static load it gives half the axle's cornering stiffness.

    Ackermann steering: phi is the angle of a virtual centre wheel; the left and right wheels
    steer to ``tan(delta) = tan(phi) / (1 -+ (t_f / 2 L) tan(phi))``.
    """

    mass_kg: float = ranged_field(1500.0, 100.0, 50000.0, "m")
    yaw_inertia_kgm2: float = ranged_field(2500.0, 10.0, 1e6, "I_z")
    l_front_m: float = ranged_field(1.2, 0.2, 10.0, "CG to front axle")
    l_rear_m: float = ranged_field(1.5, 0.2, 10.0, "CG to rear axle")
    width_m: float = ranged_field(1.8, 0.5, 3.0, "body width w")
    length_m: float = ranged_field(4.6, 1.0, 20.0, "body length")
    trail_m: float = ranged_field(0.04, 0.0, 0.5, "pneumatic + caster trail")
    tyre: Literal["magic", "linear"] = "magic"
    cornering_stiffness_front_n_per_rad: float = ranged_field(100e3, 1e3, 2e6, "front axle C_alpha")
    cornering_stiffness_rear_n_per_rad: float = ranged_field(110e3, 1e3, 2e6, "rear axle C_alpha")
    friction_coefficient: float = ranged_field(1.0, 0.05, 2.0, "road friction mu")
    shape_factor: float = ranged_field(1.3, 1.0, 2.0, "Magic Formula C")
    curvature_factor: float = ranged_field(0.0, -10.0, 1.0, "Magic Formula E")
    model: Literal["single_track", "twin_track"] = "single_track"
    track_front_m: float = ranged_field(1.55, 0.5, 3.0, "front track width t_f")
    track_rear_m: float = ranged_field(1.55, 0.5, 3.0, "rear track width t_r")
    cg_height_m: float = ranged_field(0.55, 0.1, 3.0, "CG height h of the whole car")
    roll_centre_height_front_m: float = ranged_field(0.05, -0.2, 1.5, "front roll centre h_rf")
    roll_centre_height_rear_m: float = ranged_field(0.10, -0.2, 1.5, "rear roll centre h_rr")
    unsprung_mass_front_kg: float = ranged_field(80.0, 0.0, 5000.0, "front axle unsprung mass")
    unsprung_mass_rear_kg: float = ranged_field(80.0, 0.0, 5000.0, "rear axle unsprung mass")
    unsprung_cg_height_m: float = ranged_field(0.30, 0.05, 1.5, "unsprung CG height (wheel radius)")
    roll_inertia_kgm2: float = ranged_field(500.0, 1.0, 1e6, "sprung mass I_xs about its own CG")
    roll_stiffness_front_nm_per_rad: float = ranged_field(60e3, 0.0, 1e7, "front axle K_phi_f")
    roll_stiffness_rear_nm_per_rad: float = ranged_field(40e3, 0.0, 1e7, "rear axle K_phi_r")
    roll_damping_front_nms_per_rad: float = ranged_field(2500.0, 0.0, 1e6, "front axle C_phi_f")
    roll_damping_rear_nms_per_rad: float = ranged_field(1700.0, 0.0, 1e6, "rear axle C_phi_r")
    load_shape_a4: float = ranged_field(1.82, 0.1, 2.0, "C_alpha(F_z) ~ sin(a4 atan(a5 F_z))")
    load_scale_a5_per_n: float = ranged_field(0.208e-3, 1e-6, 1e-2, "a5 of that law, 1/N")

    def __post_init__(self) -> None:
        if self.tyre not in ("magic", "linear"):
            raise ValueError(
                f"VehicleParams.tyre = {self.tyre!r} is not allowed: use 'magic' or 'linear'"
            )
        if self.model not in VEHICLE_MODELS:
            raise ValueError(f"VehicleParams.model = {self.model!r} is not allowed: use one of "
                             f"{VEHICLE_MODELS}")
        validate_ranges(self)
        if self.length_m < self.l_front_m + self.l_rear_m:
            raise ValueError(
                f"VehicleParams.length_m = {self.length_m} is out of range: allowed "
                f"[l_front_m + l_rear_m = {self.l_front_m + self.l_rear_m}, 20.0]"
            )
        if self.model == "twin_track":
            self._check_twin_track()

    def _check_twin_track(self) -> None:
        """The sprung mass must exist, sit between the axles and above the ground, and the
        roll mode must be statically stable (roll stiffness beats the gravity moment)."""
        def bad(what: str, value: float, allowed: str) -> ValueError:
            return ValueError(f"VehicleParams: {what} = {value:.6g} is out of range: allowed "
                              f"{allowed}")

        unsprung = self.unsprung_mass_front_kg + self.unsprung_mass_rear_kg
        if self.sprung_mass_kg < 0.1 * self.mass_kg:
            raise bad("mass_kg - unsprung masses", self.sprung_mass_kg,
                      f">= 0.1 * mass_kg (unsprung {unsprung:g} kg)")
        a_s = self.sprung_cg_to_front_m
        if not 0.0 < a_s < self.wheelbase_m:
            raise bad("sprung CG to front axle (from the unsprung masses and l_front_m)", a_s,
                      f"(0, wheelbase {self.wheelbase_m:g})")
        if self.sprung_cg_height_m <= 0.0:
            raise bad("sprung CG height (cg_height_m, unsprung masses and height)",
                      self.sprung_cg_height_m, "> 0")
        k_eff = self.roll_stiffness_nm_per_rad - self.roll_gravity_stiffness_nm_per_rad
        if k_eff <= 0.0:
            raise bad("roll stiffness front + rear - m_s g h'", k_eff,
                      "> 0 (the body would fall over: raise the roll stiffnesses)")

    @classmethod
    def create(cls, **kwargs: Any) -> VehicleParams:
        """Like the constructor, with a clear error for misspelt field names."""
        _reject_unknown(cls, kwargs)
        return cls(**kwargs)

    def replace(self, **changes: Any) -> VehicleParams:
        _reject_unknown(type(self), changes)
        return replace(self, **changes)

    @property
    def wheelbase_m(self) -> float:
        return self.l_front_m + self.l_rear_m

    @property
    def load_front_n(self) -> float:
        """Static front axle load [N]."""
        return self.mass_kg * GRAVITY_MPS2 * self.l_rear_m / self.wheelbase_m

    @property
    def load_rear_n(self) -> float:
        """Static rear axle load [N]."""
        return self.mass_kg * GRAVITY_MPS2 * self.l_front_m / self.wheelbase_m

    @property
    def peak_force_front_n(self) -> float:
        """Magic Formula D of the front axle, mu * F_zf [N]."""
        return self.friction_coefficient * self.load_front_n

    @property
    def peak_force_rear_n(self) -> float:
        return self.friction_coefficient * self.load_rear_n

    @property
    def stiffness_factor_front(self) -> float:
        """Magic Formula B of the front axle [1/rad]."""
        return self.cornering_stiffness_front_n_per_rad / (
            self.shape_factor * self.peak_force_front_n
        )

    @property
    def stiffness_factor_rear(self) -> float:
        return self.cornering_stiffness_rear_n_per_rad / (
            self.shape_factor * self.peak_force_rear_n
        )

    @property
    def understeer_gradient_rad_s2_per_m(self) -> float:
        """K_us of the linear bicycle model [rad per m/s^2]."""
        return (self.mass_kg / self.wheelbase_m) * (
            self.l_rear_m / self.cornering_stiffness_front_n_per_rad
            - self.l_front_m / self.cornering_stiffness_rear_n_per_rad
        )

    def yaw_rate_gain(self, speed_mps: float) -> float:
        """Steady-state yaw rate per steered-wheel angle of the linear bicycle model [1/s]."""
        return speed_mps / (self.wheelbase_m + self.understeer_gradient_rad_s2_per_m * speed_mps**2)

    # --- twin-track: the sprung mass and the roll axis -----------------------------------------
    @property
    def sprung_mass_kg(self) -> float:
        """m_s: the car less both axles' unsprung masses [kg]."""
        return self.mass_kg - self.unsprung_mass_front_kg - self.unsprung_mass_rear_kg

    @property
    def sprung_cg_to_front_m(self) -> float:
        """Sprung CG to front axle [m], so that the whole car's CG stays at ``l_front_m``."""
        return (self.mass_kg * self.l_front_m
                - self.unsprung_mass_rear_kg * self.wheelbase_m) / self.sprung_mass_kg

    @property
    def sprung_cg_height_m(self) -> float:
        """h_s: sprung CG height [m], so that the whole car's CG is at ``cg_height_m``."""
        unsprung = self.unsprung_mass_front_kg + self.unsprung_mass_rear_kg
        return (self.mass_kg * self.cg_height_m
                - unsprung * self.unsprung_cg_height_m) / self.sprung_mass_kg

    @property
    def roll_arm_m(self) -> float:
        """h': sprung CG height above the roll axis (the line through both roll centres) [m]."""
        x = self.sprung_cg_to_front_m / self.wheelbase_m
        axis = (1.0 - x) * self.roll_centre_height_front_m + x * self.roll_centre_height_rear_m
        return self.sprung_cg_height_m - axis

    @property
    def roll_stiffness_nm_per_rad(self) -> float:
        """K_phi_f + K_phi_r [Nm/rad]."""
        return self.roll_stiffness_front_nm_per_rad + self.roll_stiffness_rear_nm_per_rad

    @property
    def roll_gravity_stiffness_nm_per_rad(self) -> float:
        """m_s g h': the gravity moment of the rolled sprung mass per roll angle [Nm/rad]."""
        return self.sprung_mass_kg * GRAVITY_MPS2 * self.roll_arm_m

    @property
    def roll_inertia_effective_kgm2(self) -> float:
        """Roll inertia of the sprung mass about the roll axis less its lateral-coupling part,
        I_xs + m_s h'^2 - (m_s h')^2 / m [kg m^2]: with the CG's lateral velocity as the state
        the roll equation decouples from the lateral one with this inertia."""
        msh = self.sprung_mass_kg * self.roll_arm_m
        return self.roll_inertia_kgm2 + msh * self.roll_arm_m - msh * msh / self.mass_kg

    @property
    def roll_gradient_rad_per_mps2(self) -> float:
        """Steady-state roll angle per lateral acceleration, m_s h' / (K_phi - m_s g h')
        [rad per m/s^2]."""
        return self.sprung_mass_kg * self.roll_arm_m / (
            self.roll_stiffness_nm_per_rad - self.roll_gravity_stiffness_nm_per_rad)

    @property
    def roll_natural_frequency_rad_s(self) -> float:
        """Undamped roll mode, sqrt((K_phi - m_s g h') / I_eff) [rad/s]."""
        return math.sqrt((self.roll_stiffness_nm_per_rad - self.roll_gravity_stiffness_nm_per_rad)
                         / self.roll_inertia_effective_kgm2)

    @property
    def roll_damping_ratio(self) -> float:
        """(C_phi_f + C_phi_r) / (2 I_eff omega_roll)."""
        c = self.roll_damping_front_nms_per_rad + self.roll_damping_rear_nms_per_rad
        return c / (2.0 * self.roll_inertia_effective_kgm2 * self.roll_natural_frequency_rad_s)

    def direct_load_transfer_kg(self) -> tuple[float, float]:
        """Per axle, the load transfer per lateral acceleration that does not pass through the
        roll springs: sprung share through the roll centre (geometric) plus unsprung mass,
        (m_s,i h_r,i + m_u,i h_u) / t_i [N per m/s^2], front and rear. The elastic part is
        (K_phi,i phi + C_phi,i phi') / t_i."""
        x = self.sprung_cg_to_front_m / self.wheelbase_m
        ms_f, ms_r = self.sprung_mass_kg * (1.0 - x), self.sprung_mass_kg * x
        hu = self.unsprung_cg_height_m
        return ((ms_f * self.roll_centre_height_front_m + self.unsprung_mass_front_kg * hu)
                / self.track_front_m,
                (ms_r * self.roll_centre_height_rear_m + self.unsprung_mass_rear_kg * hu)
                / self.track_rear_m)

    @classmethod
    def preset(cls, name: str) -> VehicleParams:
        """A named car of ``VEHICLES`` (e.g. ``"single_track"``, ``"twin_track"``)."""
        if name not in VEHICLES:
            raise ValueError(f"vehicle = {name!r} is unknown: allowed {sorted(VEHICLES)}")
        return VEHICLES[name]


VEHICLE_MODELS = ("single_track", "twin_track")
# The cars selectable by name (``VehicleParams.preset``, ``--vehicle``): the same 1500 kg car
# as a single-track model and as a twin-track model with roll.
VEHICLES: dict[str, VehicleParams] = {
    "single_track": VehicleParams(),
    "twin_track": VehicleParams(model="twin_track"),
}


@dataclass(frozen=True)
class CriterionParams:
    """The Jw criterion of eq. (16) and its constraints.

    ``w3=None`` takes Table 1's value at the run's speed (linear between rows, clamped outside).
    """

    w1: float = ranged_field(0.8, 0.0, 1e3, "steering weight, s^2/rad^2")
    w2: float = ranged_field(1.0, 0.0, 1e3, "precision weight, 1/m^2")
    w3: float | None = None
    a_y_limit_mps2: float = ranged_field(4.0, 0.1, 50.0, "lateral acceleration constraint")

    def __post_init__(self) -> None:
        validate_ranges(self)
        if self.w3 is not None:
            object.__setattr__(
                self, "w3", check_range(type(self).__name__, "w3", self.w3, 0.0, 1e3)
            )

    @classmethod
    def create(cls, **kwargs: Any) -> CriterionParams:
        _reject_unknown(cls, kwargs)
        return cls(**kwargs)

    def comfort_weight(self, speed_kmh: float) -> float:
        return table1_w3(speed_kmh) if self.w3 is None else float(self.w3)


_TABLE1_KMH = (40.0, 60.0, 80.0, 100.0, 120.0)
_TABLE1_W3 = (0.30, 0.40, 0.50, 0.75, 1.00)


def table1_w3(speed_kmh: float) -> float:
    """Table 1 comfort weight w3 [s^4/m^2]: linear between rows, clamped outside 40-120 km/h."""
    v = float(speed_kmh)
    if v <= _TABLE1_KMH[0]:
        return _TABLE1_W3[0]
    for (v0, w0), (v1, w1) in zip(
        zip(_TABLE1_KMH, _TABLE1_W3, strict=True),
        zip(_TABLE1_KMH[1:], _TABLE1_W3[1:], strict=True),
        strict=False,
    ):
        if v <= v1:
            return w0 + (w1 - w0) * (v - v0) / (v1 - v0)
    return _TABLE1_W3[-1]


DT_RANGE_S = (1e-5, 2e-3)


def check_speed_kmh(speed_kmh: float) -> float:
    return check_range("simulate", "speed_kmh", speed_kmh, *SPEED.limits)


def check_dt(dt: float) -> float:
    return check_range("simulate", "dt", dt, *DT_RANGE_S)
