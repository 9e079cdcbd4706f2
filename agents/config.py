"""Hyperparameters: YAML files per algorithm (``agents/hyperparams/<algo>.yml``), one block per
env id with a ``default`` block for the rest, checked strictly against the SB3 algorithm."""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ALGOS = ("ppo", "sac", "td3")
HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
_OWN_KEYS = ("n_envs", "policy", "n_timesteps", "normalize")


def algo_class(algo: str) -> type:
    """The stable-baselines3 class of ``algo`` (imported lazily)."""
    key = algo.lower()
    if key not in ALGOS:
        raise ValueError(f"algo = {algo!r} is not allowed: use one of {ALGOS}")
    import stable_baselines3 as sb3

    return {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[key]


@dataclass(frozen=True)
class AgentConfig:
    """What ``train`` needs besides the env: the algorithm and its keywords."""

    algo: str
    n_envs: int = 8
    policy: str = "MlpPolicy"
    n_timesteps: int = 100_000
    normalize: bool = True
    algo_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        cls = algo_class(self.algo)
        if not (isinstance(self.n_envs, int) and 1 <= self.n_envs <= 4096):
            raise ValueError(f"n_envs = {self.n_envs!r} is out of range: allowed [1, 4096]")
        if not (isinstance(self.n_timesteps, int) and 1 <= self.n_timesteps <= 10**9):
            raise ValueError(f"n_timesteps = {self.n_timesteps!r} is out of range: allowed "
                             "[1, 1e9]")
        allowed = set(inspect.signature(cls.__init__).parameters) - {"self", "policy", "env"}
        unknown = sorted(set(self.algo_kwargs) - allowed)
        if unknown:
            raise ValueError(f"unknown {self.algo} hyperparameter(s) {unknown}; allowed: "
                             f"{sorted(allowed)} and {list(_OWN_KEYS)}")

    @classmethod
    def from_dict(cls, algo: str, block: dict[str, Any]) -> AgentConfig:
        own = {k: block[k] for k in _OWN_KEYS if k in block}
        rest = {k: v for k, v in block.items() if k not in _OWN_KEYS}
        return cls(algo=algo.lower(), **own, algo_kwargs=rest)


def load_config(algo: str, env_id: str, path: str | Path | None = None,
                overrides: dict[str, Any] | None = None) -> AgentConfig:
    """The block for ``env_id`` (else ``default``) of ``path`` (default: our YAML for ``algo``),
    updated with ``overrides``."""
    import yaml

    algo_class(algo)
    p = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo.lower()}.yml"
    if not p.is_file():
        raise ValueError(f"hyperparameter file {str(p)!r} does not exist")
    data = yaml.safe_load(p.read_text()) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{p}: expected a mapping of env ids to hyperparameters")
    block = dict(data.get(env_id, data.get("default", {})) or {})
    block.update(overrides or {})
    return AgentConfig.from_dict(algo, block)
