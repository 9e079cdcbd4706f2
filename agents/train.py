"""Train a stable-baselines3 agent on a steer-env id, with freeplay/friction randomisation.

Everything lands in one run directory, written atomically and resumable:

- ``model.zip``: the SB3 model (the latest checkpoint while training runs);
- ``vecnormalize.pkl``: observation/reward normalisation statistics (when ``normalize``);
- ``train.json``: config, env keywords, timesteps done, whether the run is complete, provenance.

A killed run restarts from its last checkpoint with ``resume=True`` (``steer-env train
--resume``). The default env keywords are the env's: freeplay ~ U(0, 0.10) rad and friction
~ U(0, 8.10) Nm per episode; pass ``freeplay_rad=0, friction_nm=0`` for nominal training.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from agents.config import AgentConfig, algo_class, load_config
from steer_env.io import atomic_write, atomic_write_json
from steer_env.provenance import provenance

MODEL = "model.zip"
NORM = "vecnormalize.pkl"
META = "train.json"


def make_training_env(env_id: str, cfg: AgentConfig, seed: int, env_kwargs: dict[str, Any],
                      norm_path: Path | None = None) -> Any:
    """SB3 VecEnv over the kernel, with VecMonitor and (optionally) VecNormalize."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from steer_env.envs.sb3 import make_sb3_vec_env

    venv = VecMonitor(make_sb3_vec_env(env_id, n_envs=cfg.n_envs, seed=seed, **env_kwargs))
    if not cfg.normalize:
        return venv
    if norm_path is not None and norm_path.is_file():
        venv = VecNormalize.load(str(norm_path), venv)
        venv.training = True
        return venv
    gamma = float(cfg.algo_kwargs.get("gamma", 0.99))
    return VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=gamma)


def save_checkpoint(model: Any, run_dir: Path, meta: dict[str, Any]) -> None:
    """Model, normalisation statistics and metadata, each through a temp file and a rename."""
    from stable_baselines3.common.vec_env import VecNormalize

    atomic_write(run_dir / MODEL, lambda tmp: model.save(tmp))
    venv = model.get_env()
    if isinstance(venv, VecNormalize):
        atomic_write(run_dir / NORM, lambda tmp: venv.save(tmp))
    atomic_write_json(run_dir / META, {**meta, "timesteps_done": int(model.num_timesteps)})


def _callback(run_dir: Path, meta: dict[str, Any], every: int, total: int, progress: bool) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoints(BaseCallback):
        """Saves every ``every`` timesteps and shows a tqdm bar."""

        def _on_training_start(self) -> None:
            self._last = self.model.num_timesteps
            self._bar = None
            if progress:
                from tqdm.auto import tqdm

                self._bar = tqdm(total=total, initial=self.model.num_timesteps, unit="step",
                                 desc="train")

        def _on_step(self) -> bool:
            n = self.model.num_timesteps
            if self._bar is not None:
                self._bar.update(n - self._bar.n)
            if n - self._last >= every:
                save_checkpoint(self.model, run_dir, meta)
                self._last = n
            return True

        def _on_training_end(self) -> None:
            if self._bar is not None:
                self._bar.close()

    return Checkpoints()


def train(
    algo: str = "ppo",
    env_id: str = "steer_env/ISO3888-2-v0",
    run_dir: str | Path = "runs/ppo",
    *,
    timesteps: int | None = None,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    hyperparams: str | Path | None = None,
    overrides: dict[str, Any] | None = None,
    resume: bool = False,
    checkpoint_every: int = 50_000,
    progress: bool = True,
) -> Path:
    """Train (or resume) an agent; returns the run directory. See the module docstring."""
    run = Path(run_dir)
    meta_path = run / META
    if meta_path.exists() and not resume:
        raise ValueError(f"run_dir {str(run)!r} already holds a run: pass resume=True "
                         "(--resume) to continue it, or choose another directory")
    if resume and meta_path.exists():
        # a resumed run keeps what it was started with: budget, env, seed, hyperparameters
        old = json.loads(meta_path.read_text())
        if old["algo"] != algo or old["env_id"] != env_id:
            raise ValueError(f"run_dir {str(run)!r} holds a {old['algo']} run on "
                             f"{old['env_id']}, not {algo} on {env_id}")
        stored = {"env_kwargs": old["env_kwargs"], "hyperparameters": old["config"]}
        given = {"env_kwargs": env_kwargs, "hyperparameters": overrides}
        for what in stored:
            if given[what] and any(stored[what].get(k) != v for k, v in given[what].items()):
                raise ValueError(f"resume: the run in {str(run)!r} was started with {what} "
                                 f"{stored[what]}; resume it without changing them")
        if hyperparams is not None:
            raise ValueError("resume: the hyperparameters come from the run's train.json; "
                             "drop --hyperparams-file")
        env_kwargs = old["env_kwargs"]
        seed = old["seed"]
        timesteps = old["timesteps_total"] if timesteps is None else timesteps
        cfg = AgentConfig.from_dict(algo, dict(old["config"]))
    else:
        cfg = load_config(algo, env_id, hyperparams, overrides)
    total = int(timesteps if timesteps is not None else cfg.n_timesteps)
    env_kwargs = dict(env_kwargs or {})
    cls = algo_class(algo)
    resuming = resume and (run / MODEL).is_file()
    venv = make_training_env(env_id, cfg, seed, env_kwargs, run / NORM if resuming else None)
    if resuming:
        model = cls.load(str(run / MODEL), env=venv, seed=seed)
    else:
        model = cls(cfg.policy, venv, seed=seed, verbose=0, **cfg.algo_kwargs)
    meta: dict[str, Any] = {
        "algo": algo,
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "seed": seed,
        "timesteps_total": total,
        "config": {"n_envs": cfg.n_envs, "policy": cfg.policy, "normalize": cfg.normalize,
                   **cfg.algo_kwargs},
        "complete": False,
        "provenance": provenance(seed=seed),
    }
    run.mkdir(parents=True, exist_ok=True)
    remaining = total - int(model.num_timesteps)
    t0 = time.perf_counter()
    if remaining > 0:
        model.learn(total_timesteps=remaining, reset_num_timesteps=not resuming,
                    callback=_callback(run, meta, checkpoint_every, total, progress))
    meta["complete"] = True
    meta["wall_time_s_last_session"] = round(time.perf_counter() - t0, 2)
    save_checkpoint(model, run, meta)
    venv.close()
    return run
