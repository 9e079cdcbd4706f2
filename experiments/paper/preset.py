"""The preset that brings our Fig. 12 tables closest to the paper's pattern (issue 25, item 3):
a named protocol variant, its parameters each with its reason, run beside the default
reproduction (``steer-env reproduce-paper --parts preset``: ``OUT/preset/paper_like/`` and
``OUT/preset.md``).

``PAPER_LIKE`` combines the ablations that moved the tables toward the paper's pattern
(``OUT/ablations.md``), each for the reason the ablation showed:

- gear ratio p = 4 x 18 = 72 (``ratio_x4``): the signals become four times larger against the
  same freeplay grid, the scale of the paper's signal plots (0.8 rad); by the model's equations
  this is the default gear with a quarter of the freeplay (``tests/test_freeplay_location.py``);
- gear stiffness at the wheels p^2 K eight times the default's (``stiff``): the offset at which
  king-pin friction can hold the wheels, M_T0S / (p^2 K), is an eighth, so an open-loop signal
  no longer drifts out of the overtaking corridor on another friction level; with p = 72 the
  steering-wheel side stiffness is K = 8 x 115 / 16 = 57.5 N m/rad, and mu_phi keeps the
  default's damping ratio;
- avoiding at 30 km/h: where our car's optimum keeps the clearance of the start gate (its
  precision term is then about the start gate's w2 / d^2, as the paper's Jw of 32.5 implies
  for a car centred in that gate), i.e. the margins the paper's optimum had. Overtaking keeps
  80 km/h.
"""

from __future__ import annotations

from experiments.paper.variants import Variant, damping_for
from steer_env.params import SteeringParams

_DEFAULT = SteeringParams()
GEAR_RATIO = 4.0 * _DEFAULT.gear_ratio
# p^2 K eight times the default's at four times the ratio
STIFFNESS_NM_PER_RAD = 8.0 * _DEFAULT.stiffness_nm_per_rad / 16.0
AVOIDING_SPEED_KMH = 30.0

PAPER_LIKE = Variant(
    "paper_like",
    f"signals 4x against the freeplay (p = {GEAR_RATIO:g}), friction's wheel offset an eighth "
    f"(p^2 K = 8x the default's: K = {STIFFNESS_NM_PER_RAD:g} N m/rad), avoiding at "
    f"{AVOIDING_SPEED_KMH:g} km/h",
    steering=(("gear_ratio", GEAR_RATIO), ("stiffness_nm_per_rad", STIFFNESS_NM_PER_RAD),
              ("damping_nms_per_rad", damping_for(GEAR_RATIO, STIFFNESS_NM_PER_RAD))),
    speeds_kmh=(("avoiding", AVOIDING_SPEED_KMH),))
PRESETS = (PAPER_LIKE,)
# the ablations (``experiments.paper.variants.ABLATIONS``) whose changes ``PAPER_LIKE`` combines
COMBINES = ("ratio_x4", "stiff", "slower")

__all__ = ["AVOIDING_SPEED_KMH", "COMBINES", "GEAR_RATIO", "PAPER_LIKE", "PRESETS",
           "STIFFNESS_NM_PER_RAD"]
