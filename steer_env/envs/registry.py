"""The registered ids: which track and keywords each id stands for, and their registration.

``import steer_env`` calls ``register_envs`` with string entry points, so nothing heavy is
imported until an env is made. The ``-v0`` ids are DESIGN.md section 7's (the paper-exact
task); the ``-v1`` ids differ from them only by ``V1_KWARGS``.
"""

from __future__ import annotations

from steer_env.tracks import TRACK_NAMES

# The v1 defaults: a benchmark that standard learners solve (issue 13). v0 keeps the paper-exact
# reward, fixed action scales, SI observations and 20 Hz.
V1_KWARGS: dict[str, object] = {
    "action_mode": "angle",
    "control_hz": 5.0,
    "reward_mode": "bounded",
    "action_scaling": "speed",
    "observation_scaling": True,
    "preview_features": "bounds+gate",
    "d_floor_m": 0.1,
    "penalty_progress": 1000.0,
}
# v2: the v1 task with a reward that sees every centimetre of clearance (issue 22): the return
# of a successful episode is -log(1 + Jw), kappa capped only below 0.1 mm, penalties O(10)
V2_KWARGS: dict[str, object] = {
    **V1_KWARGS,
    "reward_mode": "log",
    "d_floor_m": 1e-4,
    "penalty_base": 1.0,
    "penalty_progress": 10.0,
}
VERSION_KWARGS: dict[str, dict[str, object]] = {"v0": {}, "v1": V1_KWARGS, "v2": V2_KWARGS}
VERSIONS = tuple(VERSION_KWARGS)
# track -> the name its ids carry
_ID_NAMES = {"iso3888-2": "ISO3888-2", "iso3888-1": "ISO3888-1", "overtaking": "Overtaking"}


def env_id(track: str, version: str) -> str:
    """The id of ``track`` (a name of ``steer_env.tracks.TRACK_NAMES``) in ``version``."""
    if version not in VERSIONS:
        raise ValueError(f"version = {version!r} is unknown: allowed {list(VERSIONS)}")
    return f"steer_env/{_ID_NAMES[track]}-{version}"


# The torque-steering task (issue 22): the v2 task on ISO 3888-2, the track hardest to finish,
# with the driver's steering-wheel torque as the action (the kernel's torque excitation:
# steering-wheel inertia and damping, freeplay and stick-slip inside the loop), 15 Nm per unit
# of action at 20 Hz (the steering wheel's own mode is near 8 Hz: 5 Hz steps of torque could
# not hold it)
TORQUE_ID = "steer_env/ISO3888-2-Torque-v2"
TORQUE_KWARGS: dict[str, object] = {**V2_KWARGS, "action_mode": "torque", "control_hz": 20.0}
# id -> (track, the keywords beyond the track)
_SPECS: dict[str, tuple[str, dict[str, object]]] = {
    **{env_id(track, v): (track, VERSION_KWARGS[v]) for v in VERSIONS for track in TRACK_NAMES},
    TORQUE_ID: ("iso3888-2", TORQUE_KWARGS),
}
# id -> track name
ENV_IDS: dict[str, str] = {name: track for name, (track, _) in _SPECS.items()}


def env_kwargs(env_id: str) -> dict[str, object]:
    """The keywords an id is registered with (its track, plus its version's keywords)."""
    if env_id not in ENV_IDS:
        raise ValueError(f"env_id = {env_id!r} is unknown: allowed {sorted(ENV_IDS)}")
    track, kwargs = _SPECS[env_id]
    return {"track": track, **kwargs}


def register_envs() -> None:
    """Register the ids (idempotent), each with an entry point and a vector entry point and
    without a TimeLimit wrapper (the env truncates itself at twice the nominal time)."""
    import gymnasium

    for name in ENV_IDS:
        if name in gymnasium.registry:
            continue
        gymnasium.register(
            id=name,
            entry_point="steer_env.envs.lane_change:LaneChangeEnv",
            vector_entry_point="steer_env.envs.vector:LaneChangeVectorEnv",
            kwargs=env_kwargs(name),
        )


__all__ = ["ENV_IDS", "TORQUE_ID", "TORQUE_KWARGS", "V1_KWARGS", "V2_KWARGS", "VERSIONS",
           "VERSION_KWARGS", "env_id", "env_kwargs", "register_envs"]
