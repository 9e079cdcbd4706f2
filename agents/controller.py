"""A ``steer-env train`` run directory as a grid controller (``baselines.controller``): its
deterministic policy, loaded from the weights alone, on the run's env id and keywords, with the
run's observation normalisation; a recurrent policy's state restarts every episode."""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from agents.policy_io import NORM, PARAMS, RANDOMISED_KEYS, acting_policy, read_meta
from baselines.controller import CellContext, PolicyController


class RunFactory:
    """``factory(ctx)`` for the grid: the run's policy on the cell (its track must be the
    grid's; the run's env keywords, without its freeplay / friction randomisation). The
    weights are loaded at the first call and shared by the controllers it builds (one episode
    at a time: each episode restarts a recurrent policy's state). ``identity(ctx)``: what the
    unit caches key a run by (``experiments.grid.cache``): a hash of its weights and
    normalisation, its algorithm, env id, acting env keywords and hyperparameters, so a run
    retrained in place, or another run under the same name, is recomputed."""

    def __init__(self, path: str | Path) -> None:
        self.run = Path(path)
        self.meta = read_meta(self.run)
        self._loaded: list[Any] = []
        self._identity: dict[str, Any] | None = None

    def __getstate__(self) -> dict[str, Any]:
        # shipped to Ray workers without the loaded policy (each worker loads its own)
        return {**self.__dict__, "_loaded": []}

    def identity(self, ctx: CellContext) -> dict[str, Any]:
        if self._identity is None:
            m = self.meta
            self._identity = {
                "kind": "run", "weights": _sha(self.run / PARAMS),
                "normalisation": _sha(self.run / NORM), "algo": m["algo"],
                "env_id": m["env_id"], "env_kwargs": _acting_kwargs(m),
                "config": m["config"]}
        return self._identity

    def __call__(self, ctx: CellContext) -> PolicyController:
        from steer_env.envs import ENV_IDS

        meta = self.meta
        if ENV_IDS[meta["env_id"]] != ctx.track:
            raise ValueError(f"{self.run}: trained on {meta['env_id']}, not on track "
                             f"{ctx.track!r}")
        if not self._loaded:
            self._loaded.append(acting_policy(self.run))
        m, policy, restart = self._loaded[0]

        def on_reset(env: Any, info: Mapping[str, Any]) -> None:
            restart()

        return PolicyController(policy=policy, name=self.run.name, env_kwargs=_acting_kwargs(m),
                                deterministic=True, on_reset=on_reset, env_id=m["env_id"])


def _acting_kwargs(meta: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in meta["env_kwargs"].items() if k not in RANDOMISED_KEYS}


def _sha(path: Path) -> str | None:
    """The file's SHA-256 (None when it does not exist: a run without normalisation)."""
    if not path.is_file():
        return None
    return hashlib.sha256(path.read_bytes()).hexdigest()


def controller_factory(path: str | Path) -> RunFactory:
    """A run directory's grid factory (``RunFactory``)."""
    return RunFactory(path)
