"""steer-env: double lane changes with a steering system that has freeplay and dry friction.

``import steer_env`` is light: it registers the Gymnasium ids and exposes the public API; the
numba kernel compiles on first use (cached on disk afterwards).
"""

from steer_env import tracks
from steer_env.envs import CURRENT_IDS, ENV_IDS, register_envs
from steer_env.params import CriterionParams, SteeringParams, VehicleParams, table1_w3
from steer_env.physics.projections import luz, tar
from steer_env.simulate import (
    BatchResult,
    SimResult,
    make_run_spec,
    simulate,
    simulate_batch,
    simulate_steering,
)

__version__ = "0.1.0"

register_envs()

__all__ = [
    "CURRENT_IDS",
    "ENV_IDS",
    "BatchResult",
    "CriterionParams",
    "SimResult",
    "SteeringParams",
    "VehicleParams",
    "__version__",
    "luz",
    "make_run_spec",
    "simulate",
    "simulate_batch",
    "simulate_steering",
    "table1_w3",
    "tar",
    "tracks",
]
