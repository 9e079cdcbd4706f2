"""A ``steer-env train`` run directory as a grid controller (``baselines.controllers``): its
deterministic policy, loaded from the weights alone, on the run's env id and keywords, with the
run's observation normalisation; a recurrent policy's state restarts every episode."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluate import RANDOMISED_KEYS
from agents.policy_io import NORM, load_normalisation, load_run_policy, read_meta
from baselines.controllers import CellContext, PolicyController


def run_policy(run: Path) -> tuple[dict[str, Any], Callable[[Any], Any], Callable[..., None]]:
    """(the run's train.json, ``policy(obs) -> action``, ``on_reset(env, info)``)."""
    from steer_env.envs.sb3 import make_sb3_vec_env

    meta = read_meta(run)
    kwargs = {k: v for k, v in meta["env_kwargs"].items() if k not in RANDOMISED_KEYS}
    dummy = make_sb3_vec_env(meta["env_id"], n_envs=1, **kwargs)
    model = load_run_policy(run, dummy)
    normalise: Callable[[np.ndarray], np.ndarray] = lambda obs: obs  # noqa: E731
    if meta["config"].get("normalize", True):
        if not (run / NORM).is_file():
            raise ValueError(f"{run / NORM}: missing; the run was trained with normalisation")
        normalise = load_normalisation(dummy, run / NORM, training=False).normalize_obs
    state: dict[str, Any] = {"lstm": None, "start": True}

    def policy(obs: Any) -> Any:
        x = normalise(np.asarray(obs, dtype=np.float32)[None])
        action, state["lstm"] = model.predict(x, state=state["lstm"],
                                              episode_start=np.array([state["start"]]),
                                              deterministic=True)
        state["start"] = False
        return action[0]

    def on_reset(env: Any, info: Mapping[str, Any]) -> None:
        state["lstm"], state["start"] = None, True

    return meta, policy, on_reset


def controller_factory(path: str | Path) -> Callable[[CellContext], PolicyController]:
    """``factory(ctx)`` for the grid: the run's policy on the cell (its track must be the
    grid's; the run's env keywords, without its freeplay / friction randomisation)."""
    run = Path(path)
    meta = read_meta(run)

    def factory(ctx: CellContext) -> PolicyController:
        from steer_env.envs import ENV_IDS

        if ENV_IDS[meta["env_id"]] != ctx.track:
            raise ValueError(f"{run}: trained on {meta['env_id']}, not on track {ctx.track!r}")
        m, policy, on_reset = run_policy(run)
        kwargs = {k: v for k, v in m["env_kwargs"].items() if k not in RANDOMISED_KEYS}
        return PolicyController(policy=policy, name=run.name, env_kwargs=kwargs,
                                deterministic=True, on_reset=on_reset, env_id=m["env_id"])

    return factory
