"""A ``steer-env train`` run directory as a grid controller (``baselines.controller``): its
deterministic policy, loaded from the weights alone, on the run's env id and keywords, with the
run's observation normalisation; a recurrent policy's state restarts every episode."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from agents.policy_io import RANDOMISED_KEYS, acting_policy, read_meta
from baselines.controller import CellContext, PolicyController


def controller_factory(path: str | Path) -> Callable[[CellContext], PolicyController]:
    """``factory(ctx)`` for the grid: the run's policy on the cell (its track must be the
    grid's; the run's env keywords, without its freeplay / friction randomisation). The
    weights are loaded at the first call and shared by the controllers it builds (one episode
    at a time: each episode restarts a recurrent policy's state)."""
    run = Path(path)
    meta = read_meta(run)
    loaded: list[Any] = []

    def factory(ctx: CellContext) -> PolicyController:
        from steer_env.envs import ENV_IDS

        if ENV_IDS[meta["env_id"]] != ctx.track:
            raise ValueError(f"{run}: trained on {meta['env_id']}, not on track {ctx.track!r}")
        if not loaded:
            loaded.append(acting_policy(run))
        m, policy, restart = loaded[0]

        def on_reset(env: Any, info: Mapping[str, Any]) -> None:
            restart()

        kwargs = {k: v for k, v in m["env_kwargs"].items() if k not in RANDOMISED_KEYS}
        return PolicyController(policy=policy, name=run.name, env_kwargs=kwargs,
                                deterministic=True, on_reset=on_reset, env_id=m["env_id"])

    return factory
