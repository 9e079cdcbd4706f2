"""Gymnasium environments: the single env, the native vector env and the SB3 adapter.

The ids are registered by ``import steer_env`` (``register_envs``) with string entry points,
so nothing heavy is imported until an env is made; the classes below load on first access.
``steer_env.envs.sb3`` (stable-baselines3, torch) and rendering (pygame) are never imported
here.
"""

from __future__ import annotations

import importlib
from typing import Any

# id -> track name; the ids of DESIGN.md section 7.
ENV_IDS: dict[str, str] = {
    "steer_env/ISO3888-2-v0": "iso3888-2",
    "steer_env/ISO3888-1-v0": "iso3888-1",
    "steer_env/Overtaking-v0": "overtaking",
}

_LAZY = {
    "EnvConfig": "steer_env.envs.core",
    "EpisodeParams": "steer_env.envs.core",
    "LaneChangeBatch": "steer_env.envs.core",
    "LaneChangeEnv": "steer_env.envs.lane_change",
    "LaneChangeVectorEnv": "steer_env.envs.vector",
}


def register_envs() -> None:
    """Register the ids (idempotent), each with an entry point and a vector entry point and
    without a TimeLimit wrapper (the env truncates itself at twice the nominal time)."""
    import gymnasium

    for env_id, track in ENV_IDS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point="steer_env.envs.lane_change:LaneChangeEnv",
            vector_entry_point="steer_env.envs.vector:LaneChangeVectorEnv",
            kwargs={"track": track},
        )


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'steer_env.envs' has no attribute {name!r}")


__all__ = [
    "ENV_IDS",
    "EnvConfig",
    "EpisodeParams",
    "LaneChangeBatch",
    "LaneChangeEnv",
    "LaneChangeVectorEnv",
    "register_envs",
]
