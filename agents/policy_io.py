"""Pickle-free run files: policy weights (``params.pt``, read with ``torch.load(...,
weights_only=True)``) and observation / reward normalisation statistics (``vecnormalize.npz``,
read with ``allow_pickle=False``), plus the algorithm and its keywords in ``train.json``.

Nothing here unpickles: a model is rebuilt from its class and keywords and its tensors are
loaded into it, so a run directory from elsewhere cannot run code on load. SB3's own ``.zip``
(cloudpickled entries) is read only by :func:`load_foreign_zip`, behind an explicit opt-in.
"""

from __future__ import annotations

import copy
import io
import json
import os
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from agents.config import ACTIVATIONS, AgentConfig, algo_class
from steer_env.io import atomic_write_bytes

PARAMS = "params.pt"
NORM = "vecnormalize.npz"
META = "train.json"
# what every train.json holds (save_checkpoint writes them all), with their JSON types
META_KEYS: dict[str, type] = {"algo": str, "env_id": str, "env_kwargs": dict, "config": dict,
                              "seed": int, "timesteps_total": int, "timesteps_done": int}
_KIND_NAMES = {str: "a string", dict: "an object", int: "an integer"}
# off-policy algorithms rebuilt only to act need no replay buffer
_OFF_POLICY = ("sac", "td3")


# a checkpoint's files are first written under this suffix; train.json naming their step count
# is the commit, after which they replace the previous ones (``settle_checkpoint``)
STAGED = ".next"
_STAMP = "stamp:timesteps_done"


def save_params(model: Any, path: Path, timesteps: int | None = None) -> None:
    """Every state dict of ``model`` (policy, optimisers) and its extra tensors (e.g. SAC's
    ``log_ent_coef``) to ``path``, atomically; ``timesteps``: the steps they were trained on,
    stored with them."""
    import torch

    state = {k: v for k, v in model.get_parameters().items()}
    for name in model._get_torch_save_params()[1]:
        state[f"tensor:{name}"] = _getattr(model, name).detach().cpu()
    if timesteps is not None:
        state[_STAMP] = torch.tensor(int(timesteps))
    buf = io.BytesIO()
    torch.save(state, buf)  # to memory: torch reports a full disk as a RuntimeError
    atomic_write_bytes(path, buf.getvalue())


def load_params(model: Any, path: Path) -> None:
    """Load ``save_params``'s file into ``model`` (weights only: no code runs)."""
    import torch

    if not path.is_file():
        raise ValueError(f"{path}: no such file (the run's policy weights)")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for a corrupt or crafted file
        raise ValueError(f"{path}: not a weights-only torch file, or truncated "
                         f"({_reason(exc)})") from exc
    if not isinstance(state, dict):
        raise ValueError(f"{path}: expected a dict of state dicts, got {type(state).__name__}")
    state.pop(_STAMP, None)
    tensors = {k[len("tensor:"):]: v for k, v in state.items() if k.startswith("tensor:")}
    try:
        model.set_parameters({k: v for k, v in state.items() if not k.startswith("tensor:")},
                             exact_match=True, device="cpu")
        for name, value in tensors.items():
            target = _getattr(model, name)
            with torch.no_grad():
                target.copy_(value)
    except (AttributeError, KeyError, RuntimeError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: the weights do not fit the run's model "
                         f"({_reason(exc)})") from exc


# the paragraphs of torch's weights-only refusal around its cause
_TORCH_ADVICE = ("Weights only load failed", "Please file an issue", "Check the documentation")


def _reason(exc: BaseException, limit: int = 200) -> str:
    """An exception's message on one line, at most ``limit`` characters (torch's run to
    dozens of lines). For a refused unpickling only torch's cause ("Unsupported global: ...")
    is kept: its advice to load with weights_only=False would run the file's code."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    if isinstance(exc, pickle.UnpicklingError):
        cause = [ln for ln in lines if not ln.startswith(_TORCH_ADVICE)]
        return "refused to unpickle anything but tensors" + (f": {cause[0]}" if cause else "")
    text = " ".join(lines) or type(exc).__name__
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _getattr(obj: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def save_normalisation(venv: Any, path: Path) -> None:
    """A VecNormalize's statistics and settings to an ``.npz`` (no pickle)."""
    obs = venv.obs_rms if venv.norm_obs else None  # absent without observation normalisation
    arrays = {
        "obs_mean": obs.mean if obs else np.zeros(0), "obs_var": obs.var if obs else np.zeros(0),
        "obs_count": np.array(obs.count if obs else 0.0),
        "ret_mean": np.array(venv.ret_rms.mean), "ret_var": np.array(venv.ret_rms.var),
        "ret_count": np.array(venv.ret_rms.count),
        "settings": np.array([venv.clip_obs, venv.clip_reward, venv.gamma, venv.epsilon,
                              float(venv.norm_obs), float(venv.norm_reward)]),
    }

    buf = io.BytesIO()
    np.savez(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def load_normalisation(venv: Any, path: Path, training: bool) -> Any:
    """Wrap ``venv`` in a VecNormalize with the statistics of ``path``."""
    from stable_baselines3.common.vec_env import VecNormalize

    try:
        with np.load(path, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}
        clip_obs, clip_rew, gamma, eps, norm_obs, norm_rew = d["settings"].tolist()
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{path}: unreadable normalisation statistics, not the .npz train "
                         f"writes ({_reason(exc)})") from exc
    norm = VecNormalize(venv, training=training, norm_obs=bool(norm_obs),
                        norm_reward=bool(norm_rew), clip_obs=clip_obs, clip_reward=clip_rew,
                        gamma=gamma, epsilon=eps)
    if norm.norm_obs:
        if d["obs_mean"].shape != norm.obs_rms.mean.shape:
            raise ValueError(f"{path}: statistics of shape {d['obs_mean'].shape} do not fit the "
                             f"env's observation {norm.obs_rms.mean.shape}")
        norm.obs_rms.mean, norm.obs_rms.var = d["obs_mean"], d["obs_var"]
        norm.obs_rms.count = float(d["obs_count"])
    norm.ret_rms.mean, norm.ret_rms.var = d["ret_mean"], d["ret_var"]
    norm.ret_rms.count = float(d["ret_count"])
    return norm


def params_timesteps(path: Path) -> int | None:
    """The step count stored in a ``save_params`` file (None: none, or unreadable)."""
    import torch

    try:
        stamp = torch.load(path, map_location="cpu", weights_only=True).get(_STAMP)
    except Exception:  # an unreadable file holds no usable stamp
        return None
    return None if stamp is None else int(stamp)


def promote_staged(run: Path, keep: bool = True) -> None:
    """Move a checkpoint's staged files over the previous ones (``keep``), or remove them."""
    try:
        for name in (PARAMS, NORM):
            staged = run / (name + STAGED)
            if staged.exists():
                if keep:
                    os.replace(staged, run / name)
                else:
                    staged.unlink()
    except OSError as exc:
        raise ValueError(f"{run}: cannot settle the checkpoint's staged files "
                         f"({exc.strerror})") from exc


def settle_checkpoint(run: Path, timesteps_done: int) -> None:
    """Finish or drop a checkpoint that a kill interrupted: its staged files replace the
    previous ones if train.json was committed for them (their stamp equals its
    ``timesteps_done``), else they are removed. Nothing to do without staged files."""
    staged = run / (PARAMS + STAGED)
    if staged.exists() or (run / (NORM + STAGED)).exists():
        promote_staged(run, keep=params_timesteps(staged) == timesteps_done)


def read_meta(run: Path) -> dict[str, Any]:
    """A run's ``train.json``, with a clear error naming the file when it is unusable: not
    JSON, not an object, or a key missing or of the wrong type. A checkpoint interrupted by a
    kill is settled first (``settle_checkpoint``)."""
    path = run / META
    if not path.is_file():
        raise ValueError(f"run_dir {str(run)!r} holds no trained model (no {META})")
    try:
        meta = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from exc
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: expected a JSON object of the run's settings, got "
                         f"{type(meta).__name__}")
    missing = [k for k in META_KEYS if k not in meta]
    if missing:
        raise ValueError(f"{path}: missing keys {missing}")
    for key, kind in META_KEYS.items():
        value = meta[key]
        if not isinstance(value, kind) or (isinstance(value, bool) and kind is int):
            raise ValueError(f"{path}: {key} must be {_KIND_NAMES[kind]}, got {value!r}")
    settle_checkpoint(run, meta["timesteps_done"])
    return meta


def build_model(meta: dict[str, Any], venv: Any, *, for_training: bool, seed: int | None = None,
                tensorboard_log: str | None = None) -> Any:
    """An untrained model of the run's algorithm and keywords on ``venv`` (TensorBoard logs to
    ``tensorboard_log`` when given)."""
    # a deep copy: SB3's off-policy algorithms write policy_kwargs["use_sde"] into the dict they
    # are given, which would otherwise change the run's recorded config
    cfg = AgentConfig.from_dict(meta["algo"], copy.deepcopy(meta["config"]))
    kwargs = dict(cfg.algo_kwargs)
    pk = kwargs.get("policy_kwargs")
    if isinstance(pk, dict) and isinstance(pk.get("activation_fn"), str):
        import torch

        # train.json names the activation (``config.ACTIVATIONS``); the policy takes its class
        kwargs["policy_kwargs"] = {**pk, "activation_fn": getattr(
            torch.nn, ACTIVATIONS[pk["activation_fn"]])}
    if tensorboard_log is not None:
        kwargs["tensorboard_log"] = tensorboard_log
    if not for_training:
        if cfg.algo in _OFF_POLICY:
            kwargs["buffer_size"] = 1
            kwargs["learning_starts"] = 0
        else:  # acting only: one minibatch of the (unused) rollout buffer, so SB3 does not warn
            # that n_steps * n_envs is no multiple of the training's batch_size
            kwargs["batch_size"] = int(kwargs.get("n_steps", 2048)) * int(venv.num_envs)
    cls = algo_class(cfg.algo)
    return cls(cfg.policy, venv, seed=seed, verbose=0, device="cpu", **kwargs)


def load_run_policy(run: Path, venv: Any) -> Any:
    """The trained model of a run directory on ``venv`` (weights only), for acting."""
    meta = read_meta(run)
    model = build_model(meta, venv, for_training=False)
    load_params(model, run / PARAMS)
    return model


# env keywords of a run that an evaluation replaces with its own freeplay / friction
RANDOMISED_KEYS = ("freeplay_rad", "friction_nm", "freeplay_range_rad", "friction_range_nm")


def with_run_normalisation(run: Path, meta: dict[str, Any], venv: Any) -> Any:
    """``venv`` wrapped in the run's frozen normalisation statistics (observations as in
    training, raw rewards), or ``venv`` itself when the run trained without; a run trained with
    normalisation whose ``vecnormalize.npz`` is missing is a ValueError naming the file."""
    if not meta["config"].get("normalize", True):
        return venv
    if not (run / NORM).is_file():
        raise ValueError(f"{run / NORM}: missing; the run was trained with normalisation and "
                         "cannot act without its statistics")
    norm = load_normalisation(venv, run / NORM, training=False)
    norm.norm_reward = False
    return norm


def acting_policy(run: Path) -> tuple[dict[str, Any], Any, Any]:
    """A run's deterministic policy for one env at a time: (train.json, ``policy(obs) ->
    action``, ``restart()``) with the run's observation normalisation; ``restart()`` begins a
    new episode (a recurrent policy's state is cleared)."""
    from stable_baselines3.common.vec_env import VecNormalize

    from steer_env.adapters.sb3 import make_sb3_vec_env

    meta = read_meta(run)
    kwargs = {k: v for k, v in meta["env_kwargs"].items() if k not in RANDOMISED_KEYS}
    dummy = with_run_normalisation(run, meta, make_sb3_vec_env(meta["env_id"], n_envs=1,
                                                               **kwargs))
    model = load_run_policy(run, dummy)
    normalise = dummy.normalize_obs if isinstance(dummy, VecNormalize) else _identity
    state: dict[str, Any] = {"lstm": None, "start": True}

    def policy(obs: Any) -> Any:
        x = normalise(np.asarray(obs, dtype=np.float32)[None])
        action, state["lstm"] = model.predict(x, state=state["lstm"],
                                              episode_start=np.array([state["start"]]),
                                              deterministic=True)
        state["start"] = False
        return action[0]

    def restart() -> None:
        state["lstm"], state["start"] = None, True

    return meta, policy, restart


def _identity(obs: Any) -> Any:
    return obs


def load_foreign_zip(path: Path, algo: str | None) -> Any:
    """An SB3 ``.zip`` saved elsewhere: SB3's loader unpickles parts of it (code can run), so
    the CLI calls this only with ``--trust-pickle``."""
    errors = []
    for name in ([algo] if algo else ["ppo", "sac", "td3", "recurrent_ppo"]):
        try:
            return algo_class(name).load(str(path), device="cpu")
        except Exception as exc:  # try the next class
            errors.append(f"{name}: {exc}")
    raise ValueError(f"{path} could not be loaded: " + "; ".join(errors))
