"""The registered ids: which track and keywords each id stands for, and their registration.

``import steer_env`` calls ``register_envs`` with string entry points, so nothing heavy is
imported until an env is made. Versions (``VERSION_KWARGS``): ``v0`` is the paper-exact task
(DESIGN.md section 7), under a name of its own, ``steer_env/<Track>-Paper-v0`` (it is not an
old version of the benchmark: the grid sweeps and the paper reproduction use it); ``v1`` and
``v2`` are the learning benchmark's ``steer_env/<Track>-v1`` / ``-v2``, differing from v0 only
by ``V1_KWARGS`` / ``V2_KWARGS``. The paper task's first ids, ``steer_env/<Track>-v0``, stay
registered as aliases of the ``-Paper-v0`` ids (the same env, bitwise) that warn with a
``FutureWarning`` naming the new id (``steer_env.envs.ids``); Gymnasium also warns on them that
a ``-v2`` exists, since they share the benchmark's name.

Every id's spec holds ``max_episode_steps`` (``MAX_EPISODE_STEPS``): the env's own time limit
at the id's default speed (twice the nominal manoeuvre time, ``EnvConfig.max_episode_steps``),
so Gymnasium's ``TimeLimit`` wrapper, which ``gymnasium.make`` adds, truncates on the same step
as the env itself. A slower speed (``speed_kmh``, ``speed_range_kmh``) or a faster control
rate makes episodes longer than that: pass ``max_episode_steps=env.unwrapped.max_episode_steps``
(or -1) to ``gymnasium.make`` then (the env warns at its first reset when the ``TimeLimit``
around it is the shorter).
"""

from __future__ import annotations

from steer_env.envs.ids import (
    ID_NAMES,
    LEGACY_ALIASES,
    PAPER_SUFFIX,
    canonical_id,
    paper_id,
    warn_legacy,
)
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


def env_id(track: str, version: str) -> str:
    """The id of ``track`` (a name of ``steer_env.tracks.TRACK_NAMES``) in ``version``: v0 is
    the paper-exact task, ``steer_env/<Track>-Paper-v0``."""
    if version not in VERSIONS:
        raise ValueError(f"version = {version!r} is unknown: allowed {list(VERSIONS)}")
    if version == "v0":
        return paper_id(track)
    return f"steer_env/{ID_NAMES[track]}-{version}"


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
# the ids offered now (no legacy alias)
CURRENT_IDS: tuple[str, ...] = tuple(_SPECS)
_SPECS.update({old: _SPECS[new] for old, new in LEGACY_ALIASES.items()})
# every registered id -> its track (the legacy aliases included, so that looking up a run made
# on one still works)
ENV_IDS: dict[str, str] = {name: track for name, (track, _) in _SPECS.items()}
# id -> its spec's max_episode_steps: the env's own time limit at the id's default speed and
# control rate, 2 T * control_hz steps (``EnvConfig.max_episode_steps``; a test checks them)
_STEPS = {"v0": {"iso3888-2": 220, "iso3888-1": 300, "overtaking": 756},
          "v1": {"iso3888-2": 55, "iso3888-1": 75, "overtaking": 189}}
_STEPS["v2"] = _STEPS["v1"]
MAX_EPISODE_STEPS: dict[str, int] = {
    **{env_id(t, v): _STEPS[v][t] for v in VERSIONS for t in TRACK_NAMES},
    TORQUE_ID: 220,
}
MAX_EPISODE_STEPS.update({old: MAX_EPISODE_STEPS[new] for old, new in LEGACY_ALIASES.items()})


def env_kwargs(env_id: str) -> dict[str, object]:
    """The keywords an id is registered with (its track, plus its version's keywords)."""
    if env_id not in ENV_IDS:
        raise ValueError(f"env_id = {env_id!r} is unknown: allowed {sorted(ENV_IDS)}")
    track, kwargs = _SPECS[env_id]
    return {"track": track, **kwargs}


def register_envs() -> None:
    """Register the ids (idempotent), each with an entry point, a vector entry point and
    ``max_episode_steps`` (the env's own time limit at the id's defaults, so the
    ``TimeLimit`` that ``gymnasium.make`` adds truncates on the env's own step); the legacy
    aliases with entry points that warn first."""
    import gymnasium

    for name in ENV_IDS:
        if name in gymnasium.registry:
            continue
        legacy = name in LEGACY_ALIASES
        gymnasium.register(
            id=name,
            entry_point=("steer_env.envs.lane_change:legacy_paper_env" if legacy
                         else "steer_env.envs.lane_change:LaneChangeEnv"),
            vector_entry_point=("steer_env.envs.vector:legacy_paper_vector_env" if legacy
                                else "steer_env.envs.vector:LaneChangeVectorEnv"),
            max_episode_steps=MAX_EPISODE_STEPS[name],
            kwargs=env_kwargs(name),
        )


__all__ = ["CURRENT_IDS", "ENV_IDS", "LEGACY_ALIASES", "MAX_EPISODE_STEPS", "PAPER_SUFFIX",
           "TORQUE_ID", "TORQUE_KWARGS", "V1_KWARGS", "V2_KWARGS", "VERSIONS", "VERSION_KWARGS",
           "canonical_id", "env_id", "env_kwargs", "paper_id", "register_envs", "warn_legacy"]
