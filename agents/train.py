"""Train a stable-baselines3 agent on a steer-env id, with freeplay/friction randomisation.

Everything lands in one run directory, written atomically, pickle-free and resumable:

- ``params.pt``: every state dict (policy, optimisers) of the latest checkpoint, read back with
  ``torch.load(..., weights_only=True)`` (``agents.policy_io``);
- ``vecnormalize.npz``: observation / reward normalisation statistics (when ``normalize``);
- ``train.json``: algorithm, env id and keywords, hyperparameters, seed, timesteps done,
  whether the run is complete, the curriculum's state, provenance;
- ``curves.csv``: the periodic evaluation (deterministic policy on the training
  distribution: success rate, mean return, mean Jw of the successes) and the rollout success
  rate, against timesteps; ``tb/`` TensorBoard logs with ``tensorboard=True``.

A killed run restarts from its last checkpoint with ``resume=True`` (``steer-env train --resume
RUN``); a second process on the same directory is refused (a lock held for the run's life);
SIGINT / SIGTERM stop at the next env step and save a checkpoint of the last finished update (a
rollout collected but not yet learned from is dropped, not counted); periodic checkpoints are
taken at the same point, between an update and the next rollout. Replay buffers (SAC, TD3) are
not saved: a resumed off-policy run refills its buffer. The default env keywords are the env's:
freeplay ~ U(0, 0.10) rad and friction ~ U(0, 8.10) Nm per episode; pass ``freeplay_rad=0,
friction_nm=0`` for nominal training.
"""

from __future__ import annotations

import csv
import io
import signal
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from agents.config import AgentConfig, load_config
from agents.policy_io import (
    META,
    NORM,
    PARAMS,
    STAGED,
    build_model,
    load_normalisation,
    load_params,
    promote_staged,
    read_meta,
    save_normalisation,
    save_params,
)
from steer_env.io import LOCK as LOCK
from steer_env.io import atomic_write_json, atomic_write_text, dir_lock, output_dir
from steer_env.provenance import provenance, provenance_line

CURVES = "curves.csv"
CURVE_FIELDS = ("timesteps", "wall_s", "eval_success_rate", "eval_mean_return",
                "eval_mean_jw_success", "rollout_success_rate", "gate_widen_m")


class Interrupted(Exception):
    """Training stopped by SIGINT / SIGTERM after saving a checkpoint."""

    def __init__(self, timesteps: int, signum: int) -> None:
        super().__init__(f"interrupted at {timesteps} steps")
        self.timesteps = timesteps
        self.exit_code = 128 + signum


@contextmanager
def run_lock(run: Path) -> Iterator[None]:
    """An exclusive lock on the run directory for this process's life (released on exit or
    crash by the OS; ``steer_env.io.dir_lock``, the sweeps' lock too); a second trainer gets a
    ValueError naming the holder's PID."""
    with dir_lock(run, "run_dir", "another trainer"):
        yield


def make_training_env(env_id: str, cfg: AgentConfig, seed: int, env_kwargs: dict[str, Any],
                      norm_path: Path | None = None) -> Any:
    """SB3 VecEnv over the kernel, with VecMonitor and (optionally) VecNormalize."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from steer_env.adapters.sb3 import make_sb3_vec_env

    try:
        raw = make_sb3_vec_env(env_id, n_envs=cfg.n_envs, seed=seed, **env_kwargs)
    except TypeError as exc:  # the env's own wording for an unknown keyword, with the allowed
        raise ValueError(f"env_kwargs (--env-kwargs): {exc}") from None
    venv = VecMonitor(raw)
    if not cfg.normalize:
        return venv
    if norm_path is not None:
        if not norm_path.is_file():
            raise ValueError(f"{norm_path}: missing; the run was trained with normalisation "
                             "and cannot resume without its statistics")
        return load_normalisation(venv, norm_path, training=True)
    gamma = float(cfg.algo_kwargs.get("gamma", 0.99))
    return VecNormalize(venv, norm_obs=cfg.normalize in (True, "obs"),
                        norm_reward=cfg.normalize in (True, "reward"), gamma=gamma)


def save_checkpoint(model: Any, run_dir: Path, meta: dict[str, Any], timesteps: int) -> None:
    """Weights, normalisation statistics and metadata with ``timesteps`` done (the steps the
    weights were trained on), consistent whenever the process dies: the weights (stamped with
    ``timesteps``) and statistics are staged (``STAGED``), train.json naming ``timesteps`` is
    the commit, then they replace the previous ones; a reader settles a checkpoint a kill cut
    short (``policy_io.settle_checkpoint``)."""
    from stable_baselines3.common.vec_env import VecNormalize

    save_params(model, run_dir / (PARAMS + STAGED), timesteps)
    venv = model.get_env()
    if isinstance(venv, VecNormalize):
        save_normalisation(venv, run_dir / (NORM + STAGED))
    atomic_write_json(run_dir / META, {**meta, "timesteps_done": int(timesteps)})
    promote_staged(run_dir)  # committed: train.json names them


def _write_curves(path: Path, rows: list[dict[str, Any]]) -> None:
    buf = io.StringIO()
    buf.write(provenance_line() + "\n")  # the command that (last) trained the run
    w = csv.DictWriter(buf, fieldnames=CURVE_FIELDS)
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(path, buf.getvalue())


def read_curves(run: Path) -> list[dict[str, float]]:
    """The rows of a run's ``curves.csv`` as floats (empty when there is none)."""
    path = run / CURVES
    if not path.is_file():
        return []
    with path.open() as fh:
        lines = (line for line in fh if not line.startswith("#"))  # the provenance line
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(lines)]


def rollout(model: Any, venv: Any, max_steps: int = 100_000) -> dict[str, Any]:
    """The learning curve's monitor (not a cell evaluation: ``agents.evaluate`` is): one
    episode per sub-env of ``venv`` with the deterministic policy (recurrent policies keep
    their state); returns arrays ``returns``, ``success``, ``jw`` (exact, inf unless
    successful), ``d_min`` and the list ``failures``."""
    from steer_env.envs.config import failure_name

    n = venv.num_envs
    obs = venv.reset()
    returns = np.zeros(n)
    finished = np.zeros(n, dtype=bool)
    success = np.zeros(n, dtype=bool)
    jw = np.full(n, np.inf)
    d_min = np.full(n, np.inf)
    failures: list[str | None] = [None] * n
    state = None
    starts = np.ones(n, dtype=bool)
    for _ in range(max_steps):
        action, state = model.predict(obs, state=state, episode_start=starts,
                                      deterministic=True)
        obs, rew, done, infos = venv.step(action)
        starts = np.asarray(done)
        live = ~finished
        returns[live] += np.asarray(rew)[live]
        for i in np.flatnonzero(live):
            d_min[i] = min(d_min[i], float(infos[i]["d_m"]))
        for i in np.flatnonzero(live & starts):
            finished[i] = True
            success[i] = bool(infos[i].get("is_success", False))
            failures[i] = failure_name(infos[i]["failure_code"])
            jw[i] = float(infos[i]["jw"])
        if finished.all():
            break
    return {"returns": returns, "success": success, "jw": jw, "d_min": d_min,
            "failures": failures}


def _callbacks(run_dir: Path, meta: dict[str, Any], cfg: AgentConfig, every: int,
               eval_every: int, eval_episodes: int, total: int, progress: bool,
               stop: list[int]) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    from steer_env.adapters.sb3 import make_sb3_vec_env

    curves = [{k: r[k] for k in CURVE_FIELDS} for r in read_curves(run_dir)]

    class Training(BaseCallback):
        """Checkpoints, periodic evaluation, a tqdm bar, and the stop that ``stop`` (a signal
        noted by ``_stop_on_signals``) asks for."""

        def _on_training_start(self) -> None:
            self._last_ckpt = self._last_eval = self.model.num_timesteps
            self.trained = self.model.num_timesteps
            self._t0 = time.perf_counter() - float(meta.get("wall_time_s", 0.0))
            self._bar = None
            if progress:
                from tqdm.auto import tqdm

                self._bar = tqdm(total=total, initial=self.model.num_timesteps, unit="step",
                                 desc="train")
            self._eval_env = make_sb3_vec_env(meta["env_id"], n_envs=eval_episodes,
                                              seed=10_000, **meta["env_kwargs"])
            if not curves:
                self._evaluate()

        def _rollout_success(self) -> float:
            buf = self.model.ep_success_buffer
            return float(np.mean(buf)) if len(buf) else float("nan")

        def _evaluate(self) -> None:
            venv: Any = self._eval_env
            train_env = self.model.get_env()
            if isinstance(train_env, VecNormalize):
                venv = VecNormalize(self._eval_env, training=False, norm_reward=False,
                                    norm_obs=train_env.norm_obs, clip_obs=train_env.clip_obs)
                if train_env.norm_obs:
                    venv.obs_rms = train_env.obs_rms
            res = rollout(self.model, venv)
            ok = res["success"]
            row = {
                "timesteps": int(self.model.num_timesteps),
                "wall_s": round(time.perf_counter() - self._t0, 2),
                "eval_success_rate": float(ok.mean()),
                "eval_mean_return": float(res["returns"].mean()),
                "eval_mean_jw_success": float(res["jw"][ok].mean()) if ok.any() else np.inf,
                "rollout_success_rate": self._rollout_success(),
                "gate_widen_m": float(meta.get("gate_widen_m") or 0.0),
            }
            curves.append(row)
            for k in ("eval_success_rate", "eval_mean_return", "eval_mean_jw_success"):
                self.logger.record(f"eval/{k[5:]}", row[k])
            _write_curves(run_dir / CURVES, curves)

        def _on_rollout_start(self) -> None:
            # every step collected so far has been trained on: the one consistent point for a
            # checkpoint (mid-rollout, the steps since the last update would be counted as
            # done but never learned from, and lost on resume)
            self.trained = n = self.model.num_timesteps
            if n - self._last_ckpt >= every:
                meta["wall_time_s"] = round(time.perf_counter() - self._t0, 2)
                save_checkpoint(self.model, run_dir, meta, n)
                self._last_ckpt = n

        def _on_step(self) -> bool:
            n = self.model.num_timesteps
            if self._bar is not None:
                self._bar.update(n - self._bar.n)
            if eval_every > 0 and n - self._last_eval >= eval_every:
                self._evaluate()
                self._last_eval = n
            return not stop  # False ends learn() before it trains on this partial rollout

        def _on_training_end(self) -> None:
            if (not stop and eval_every > 0 and curves
                    and curves[-1]["timesteps"] != self.model.num_timesteps):
                self._evaluate()
            meta["wall_time_s"] = round(time.perf_counter() - self._t0, 2)
            if self._bar is not None:
                self._bar.close()

    if cfg.curriculum is None:
        return Training()
    from stable_baselines3.common.callbacks import CallbackList

    from agents.curriculum import GateCurriculum

    def record(widen_m: float) -> None:
        meta["gate_widen_m"] = widen_m

    # the curriculum's state lives in the run's metadata, so a resumed run goes on from it
    return CallbackList([Training(), GateCurriculum(**cfg.curriculum,
                                                    current_m=meta["gate_widen_m"],
                                                    on_change=record)])


@contextmanager
def _stop_on_signals(stop: list[int]) -> Iterator[None]:
    """SIGINT / SIGTERM while training runs are noted in ``stop``, not raised: the callback
    then ends the run at its next env step, with the weights of the last finished update
    (an exception raised inside torch or mid-rollout would leave no consistent state)."""
    def _note(signum: int, frame: Any) -> None:
        stop.append(signum)

    old = {s: signal.signal(s, _note) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def train(
    algo: str | None = "ppo",
    env_id: str | None = "steer_env/Overtaking-v2",
    run_dir: str | Path = "runs/ppo",
    *,
    timesteps: int | None = None,
    seed: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    hyperparams: str | Path | None = None,
    overrides: dict[str, Any] | None = None,
    resume: bool = False,
    checkpoint_every: int = 50_000,
    eval_every: int = 10_000,
    eval_episodes: int = 32,
    tensorboard: bool = False,
    threads: int | None = 1,
    progress: bool = True,
    command: str | None = None,
) -> Path:
    """Train (or resume) an agent; returns the run directory. See the module docstring.

    On resume, ``algo``, ``env_id``, ``seed``, the env keywords and hyperparameters come from
    the run (None = take the run's; a different value is refused, as is a budget below the
    steps already done). ``threads``: torch and numba threads, and the env kernel's
    (``steer_env.threads``; 1 lets two runs share two cores; None keeps the libraries'
    defaults). ``command``: what to record as the command
    that made the run (default: this process's ``steer-env`` command line).
    """
    run = output_dir("run_dir", run_dir)  # '' is refused, never the current directory
    for name, v, lo, hi in (("checkpoint_every", checkpoint_every, 1, 10**9),
                            ("eval_every", eval_every, 0, 10**9),
                            ("eval_episodes", eval_episodes, 1, 4096)):
        if not (isinstance(v, int) and lo <= v <= hi):
            raise ValueError(f"{name} = {v!r} is out of range: allowed integers [{lo}, {hi}]")
    if not resume and algo is not None and env_id is not None:
        # the hyperparameters checked before anything is built or written (no run dir, no lock)
        load_config(algo, env_id, hyperparams, overrides)
    if threads is not None:
        import numba
        import torch

        from steer_env.threads import set_default_num_threads

        torch.set_num_threads(threads)
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        set_default_num_threads(threads)
    with run_lock(run):
        meta, cfg, total = _prepare(run, algo, env_id, timesteps, seed, env_kwargs,
                                    hyperparams, overrides, resume, command)
        if tensorboard:
            try:
                import tensorboard as _  # noqa: F401
            except ImportError as exc:
                raise ValueError("tensorboard=True needs the tensorboard package: pip install "
                                 "'steer-env[rl]'") from exc
        resuming = (run / PARAMS).is_file() and resume
        venv = make_training_env(meta["env_id"], cfg, meta["seed"], meta["env_kwargs"],
                                 run / NORM if resuming and cfg.normalize else None)
        model = build_model(meta, venv, for_training=True, seed=meta["seed"],
                            tensorboard_log=str(run / "tb") if tensorboard else None)
        if resuming:
            load_params(model, run / PARAMS)
            model.num_timesteps = int(meta.get("timesteps_done", 0))
        remaining = total - int(model.num_timesteps)
        if remaining > 0:
            stop: list[int] = []
            cb = _callbacks(run, meta, cfg, checkpoint_every, eval_every, eval_episodes, total,
                            progress, stop)
            with _stop_on_signals(stop):
                model.learn(total_timesteps=remaining, reset_num_timesteps=not resuming,
                            callback=cb, tb_log_name="run")
            if stop:
                save_checkpoint(model, run, meta, cb.trained)
                raise Interrupted(cb.trained, stop[0])
        meta["complete"] = True
        save_checkpoint(model, run, meta, int(model.num_timesteps))
        venv.close()
    return run


def _prepare(run: Path, algo: str | None, env_id: str | None, timesteps: int | None,
             seed: int | None, env_kwargs: dict[str, Any] | None,
             hyperparams: str | Path | None, overrides: dict[str, Any] | None, resume: bool,
             command: str | None = None) -> tuple[dict[str, Any], AgentConfig, int]:
    """The run's metadata, config and budget: a new run, or the stored one on resume."""
    if (run / META).exists() and not resume:
        raise ValueError(f"run_dir {str(run)!r} already holds a run: pass resume=True "
                         "(--resume) to continue it, or choose another directory")
    if resume and (run / META).exists():
        old = read_meta(run)
        for name, given in (("algo", algo), ("env_id", env_id), ("seed", seed)):
            if given is not None and given != old[name]:
                raise ValueError(f"resume: the run in {str(run)!r} has {name} {old[name]!r}, "
                                 f"not {given!r}; resume it without changing it")
        stored = {"env_kwargs": old["env_kwargs"], "hyperparameters": old["config"]}
        given_ = {"env_kwargs": env_kwargs, "hyperparameters": overrides}
        for what in stored:
            if given_[what] and any(stored[what].get(k) != v for k, v in given_[what].items()):
                raise ValueError(f"resume: the run in {str(run)!r} was started with {what} "
                                 f"{stored[what]}; resume it without changing them")
        if hyperparams is not None:
            raise ValueError("resume: the hyperparameters come from the run's train.json; "
                             "drop --hyperparams-file")
        total = old["timesteps_total"] if timesteps is None else int(timesteps)
        done = old["timesteps_done"]
        # the stored budget may be below the steps done: PPO finishes its last rollout
        if timesteps is not None and total < done:
            raise ValueError(f"resume: --timesteps {total} is below the {done} steps the run "
                             "has done already")
        cfg = AgentConfig.from_dict(old["algo"], dict(old["config"]))
        meta = {**old, "timesteps_total": total, "complete": False}
        return meta, cfg, total
    if algo is None or env_id is None:
        raise ValueError("a new run needs algo and env_id")
    seed = 0 if seed is None else seed
    cfg = load_config(algo, env_id, hyperparams, overrides)
    total = int(timesteps if timesteps is not None else cfg.n_timesteps)
    if not 1 <= total <= 10**9:
        raise ValueError(f"timesteps = {total} is out of range: allowed [1, 1e9]")
    meta: dict[str, Any] = {
        "algo": cfg.algo,
        "env_id": env_id,
        "env_kwargs": dict(env_kwargs or {}),
        "seed": int(seed),
        "timesteps_total": total,
        "config": cfg.as_record(),
        "complete": False,
        "gate_widen_m": cfg.curriculum["gate_widen_m"] if cfg.curriculum else None,
        "provenance": provenance(command=command, seed=seed),
    }
    return meta, cfg, total
