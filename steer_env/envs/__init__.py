"""Gymnasium environments: the single env and the native vector env over one core, their
configuration, and the registered ids.

``import steer_env`` registers the ids (``registry.register_envs``) with string entry points,
so nothing heavy is imported until an env is made; the classes below load on first access.
The framework adapters (``steer_env.adapters``: stable-baselines3, RLlib) and rendering
(pygame) are never imported here.

Modules, each importing only those before it: ``episode`` (the randomised parameters, drawn),
``observation`` (the observation's layout), ``curriculum``, ``config`` (every keyword),
``step`` (the compiled step), ``reward`` (its bounds and shaping), ``resets`` (each row's
episode parameters), ``core`` (the batch of episodes), ``lane_change`` and ``vector`` (the front
ends); ``registry`` (the ids) stands apart.
"""

from __future__ import annotations

import importlib
from typing import Any

from steer_env.envs.registry import (
    CURRENT_IDS,
    ENV_IDS,
    LEGACY_ALIASES,
    V1_KWARGS,
    env_id,
    env_kwargs,
    paper_id,
    register_envs,
)

_LAZY = {
    "EnvConfig": "steer_env.envs.config",
    "FAILURE_NAMES": "steer_env.envs.config",
    "failure_name": "steer_env.envs.config",
    "EpisodeParams": "steer_env.envs.episode",
    "UncertaintySet": "steer_env.envs.episode",
    "LaneChangeCore": "steer_env.envs.core",
    "LaneChangeEnv": "steer_env.envs.lane_change",
    "LaneChangeVectorEnv": "steer_env.envs.vector",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'steer_env.envs' has no attribute {name!r}")


__all__ = [
    "CURRENT_IDS",
    "ENV_IDS",
    "FAILURE_NAMES",
    "LEGACY_ALIASES",
    "V1_KWARGS",
    "EnvConfig",
    "EpisodeParams",
    "LaneChangeCore",
    "LaneChangeEnv",
    "LaneChangeVectorEnv",
    "UncertaintySet",
    "env_id",
    "env_kwargs",
    "failure_name",
    "paper_id",
    "register_envs",
]
