"""Hyperparameters: YAML files per algorithm (``agents/hyperparams/<algo>.yml``), one block per
env id with a ``default`` block for the rest, checked strictly against the SB3 algorithm.

The files are also rl-zoo3 hyperparameter files as they stand: every env block merges the
``default`` block with a YAML merge key (rl-zoo3 reads an env's block alone), ``normalize`` may
be VecNormalize's keywords (``{norm_obs: false, norm_reward: true}``, what rl-zoo3 passes to
``VecNormalize``) and the gate curriculum is rl-zoo3's ``callback`` entry
``agents.curriculum.GateCurriculum`` with its keywords. ``load_config`` turns both back into
this module's ``normalize`` (True, False, "obs", "reward") and ``curriculum`` (a mapping), so a
run's ``train.json`` records the same config whichever form the YAML uses.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ALGOS = ("ppo", "sac", "td3", "recurrent_ppo")
HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
_OWN_KEYS = ("n_envs", "policy", "n_timesteps", "normalize", "curriculum")
# curriculum keys: start widening of every gate edge [m], the rollout success rate that
# narrows it, and by how much each time [m]
CURRICULUM_KEYS = ("gate_widen_m", "success_threshold", "step_m")
# the rl-zoo3 ``callback`` entry that carries the curriculum (the only callback allowed)
CURRICULUM_CALLBACK = "agents.curriculum.GateCurriculum"
NORMALIZE_KEYS = ("norm_obs", "norm_reward")


def check_curriculum(c: Any) -> dict[str, float]:
    """``c`` if it is a valid curriculum mapping (``CURRICULUM_KEYS``, lengths in m), else a
    ValueError naming the keys and ranges."""
    if not isinstance(c, dict) or sorted(c) != sorted(CURRICULUM_KEYS):
        raise ValueError(f"curriculum must be a mapping with the keys "
                         f"{list(CURRICULUM_KEYS)}, got {c!r}")
    ok = (0.0 < c["gate_widen_m"] <= 5.0 and 0.0 < c["success_threshold"] <= 1.0
          and 0.0 < c["step_m"] <= c["gate_widen_m"])
    if not ok:
        raise ValueError(f"curriculum = {c!r} is out of range: gate_widen_m in (0, 5], "
                         "success_threshold in (0, 1], step_m in (0, gate_widen_m]")
    return c


def _normalize_mode(v: Any) -> Any:
    """VecNormalize's keywords (rl-zoo3's form; a missing keyword is VecNormalize's default,
    True) as this module's mode: True (both), False, "obs" or "reward"; other values as
    they are (checked by AgentConfig)."""
    if not isinstance(v, dict):
        return v
    extra = sorted(set(v) - set(NORMALIZE_KEYS))
    if extra:
        raise ValueError(f"normalize keyword(s) {extra} are not supported: use "
                         f"{list(NORMALIZE_KEYS)}")
    obs, reward = bool(v.get("norm_obs", True)), bool(v.get("norm_reward", True))
    return {(True, True): True, (True, False): "obs", (False, True): "reward",
            (False, False): False}[(obs, reward)]


def _curriculum_from_callbacks(cb: Any) -> dict[str, float] | None:
    """The curriculum keywords of an rl-zoo3 ``callback`` entry (a name, a {name: kwargs}
    mapping, or a list of them), or None without one; any other callback is a ValueError."""
    if cb is None:
        return None
    found = None
    for item in cb if isinstance(cb, list) else [cb]:
        name, kwargs = next(iter(item.items())) if isinstance(item, dict) and len(item) == 1 \
            else (item, None)
        if name != CURRICULUM_CALLBACK:
            raise ValueError(f"callback {item!r} is not supported by steer-env train: the only "
                             f"callback allowed is {CURRICULUM_CALLBACK} with the keys "
                             f"{list(CURRICULUM_KEYS)}")
        found = dict(kwargs or {})
    return found


def algo_class(algo: str) -> type:
    """The stable-baselines3 (or sb3-contrib) class of ``algo`` (imported lazily)."""
    key = algo.lower()
    if key not in ALGOS:
        raise ValueError(f"algo = {algo!r} is not allowed: use one of {ALGOS}")
    if key == "recurrent_ppo":
        try:
            from sb3_contrib import RecurrentPPO
        except ImportError as exc:
            raise ValueError("algo recurrent_ppo needs sb3-contrib: pip install "
                             "'steer-env[rl]'") from exc
        return RecurrentPPO
    import stable_baselines3 as sb3

    return {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[key]


# SB3 keywords whose integer default also has a (frequency, unit) form, e.g. [1, "episode"]
_INT_OR_PAIR = ("train_freq",)


def _check_kind(algo: str, name: str, value: Any, default: Any) -> None:
    """A hyperparameter must be of its SB3 default's kind when that is a bool or a number (SB3
    checks few of them itself: learning_rate='abc' fails an assert, gamma='abc' mid-training);
    keywords defaulting to None or a string (ent_coef='auto') take what SB3 takes."""
    def is_int(v: Any) -> bool:
        return isinstance(v, int) and not isinstance(v, bool)

    if name == "policy_kwargs":  # default None; SB3 unpacks it with **
        ok, kind = isinstance(value, dict), "a mapping, e.g. {net_arch: [64, 64]}"
    elif isinstance(default, bool):
        ok, kind = isinstance(value, bool), "true or false"
    elif is_int(default):
        ok, kind = is_int(value), "an integer"
        if name in _INT_OR_PAIR:
            ok = ok or (isinstance(value, (list, tuple)) and len(value) == 2
                        and is_int(value[0]) and value[1] in ("step", "episode"))
            kind = "an integer or [n, 'step' | 'episode']"
    elif isinstance(default, float):
        ok, kind = (isinstance(value, (int, float)) and not isinstance(value, bool)
                    and math.isfinite(value)), "a finite number"
    else:
        return
    if not ok:
        raise ValueError(f"{algo} hyperparameter {name} = {value!r} must be {kind}")


# keywords steer-env train sets itself (the run's seed, the CPU, its own logging): given as a
# hyperparameter they would conflict with it or write outside the run directory
TRAINER_OWNED = {
    "seed": "use --seed (the run's seed, recorded in train.json)",
    "device": "the policies train on the CPU (small networks: a GPU only adds transfers)",
    "verbose": "steer-env train reports through its progress bar and curves.csv",
    "tensorboard_log": "use --tensorboard (its logs go to RUN/tb, inside the run directory)",
    "env": "the env comes from --env-id and --env-kwargs",
}
# keywords whose values are Python objects (classes, noise processes): no YAML gives them
OBJECT_KEYWORDS = ("rollout_buffer_class", "rollout_buffer_kwargs", "replay_buffer_class",
                   "replay_buffer_kwargs", "action_noise")
# allowed ranges of the numeric keywords: (low, high, low excluded)
RANGES: dict[str, tuple[float, float, bool]] = {
    "learning_rate": (0.0, 1.0, True), "n_steps": (1, 10**7, False),
    "batch_size": (1, 10**7, False), "n_epochs": (1, 10**4, False), "gamma": (0.0, 1.0, False),
    "gae_lambda": (0.0, 1.0, False), "clip_range": (0.0, 10.0, True),
    "clip_range_vf": (0.0, 10.0, True), "ent_coef": (0.0, 10.0, False),
    "vf_coef": (0.0, 100.0, False), "max_grad_norm": (0.0, 1e6, True),
    "sde_sample_freq": (-1, 10**7, False), "target_kl": (0.0, 10.0, True),
    "stats_window_size": (1, 10**6, False), "buffer_size": (1, 10**8, False),
    "learning_starts": (0, 10**9, False), "tau": (0.0, 1.0, True),
    "gradient_steps": (-1, 10**6, False), "target_update_interval": (1, 10**7, False),
    "policy_delay": (1, 10**4, False), "target_policy_noise": (0.0, 10.0, False),
    "target_noise_clip": (0.0, 10.0, False),
}
# activation_fn by name (a YAML cannot hold a torch class; build_model maps the name)
ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU", "leaky_relu": "LeakyReLU",
               "gelu": "GELU", "silu": "SiLU"}
# the policy constructor's arguments that the algorithm passes itself
_POLICY_OWN = ("self", "observation_space", "action_space", "lr_schedule")


def _check_range(algo: str, name: str, value: Any) -> None:
    """A numeric hyperparameter within ``RANGES`` (after its kind was checked)."""
    lo, hi, open_lo = RANGES[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value):
        raise ValueError(f"{algo} hyperparameter {name} = {value!r} must be a finite number")
    if (value <= lo if open_lo else value < lo) or value > hi or (
            name == "gradient_steps" and value == 0):
        low = f"({lo:g}" if open_lo else f"[{lo:g}"
        extra = " (or -1: as many as steps collected; not 0)" \
            if name == "gradient_steps" else ""
        raise ValueError(f"{algo} hyperparameter {name} = {value!r} is out of range: "
                         f"allowed {low}, {hi:g}]{extra}")


def _check_ent_coef(algo: str, value: Any) -> None:
    """SAC's ent_coef: a number >= 0, 'auto' or 'auto_<initial value>'."""
    if isinstance(value, str):
        ok = value == "auto" or (value.startswith("auto_") and _is_positive(value[5:]))
        if not ok:
            raise ValueError(f"{algo} hyperparameter ent_coef = {value!r} is not allowed: a "
                             "number >= 0, 'auto' or 'auto_<initial value>'")
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not \
            math.isfinite(value):
        raise ValueError(f"{algo} hyperparameter ent_coef = {value!r} must be a number >= 0 or "
                         "'auto'")
    _check_range(algo, "ent_coef", value)


def _is_positive(text: str) -> bool:
    try:
        return math.isfinite(float(text)) and float(text) > 0.0
    except ValueError:
        return False


def _check_net_arch(v: Any) -> bool:
    def layers(x: Any) -> bool:
        return isinstance(x, list) and all(
            isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= 65536 for n in x)

    return layers(v) or (isinstance(v, dict) and bool(v) and set(v) <= {"pi", "vf", "qf"}
                         and all(layers(x) for x in v.values()))


def check_policy_kwargs(algo: str, policy_cls: type, kwargs: Any) -> None:
    """``policy_kwargs`` against the policy class's constructor: known keys only, each of its
    default's kind; ``net_arch`` a list of layer sizes (or {pi, vf / qf: lists}),
    ``activation_fn`` a name of ``ACTIVATIONS``; class-valued keywords refused."""
    params = inspect.signature(policy_cls.__init__).parameters
    allowed = {k: p.default for k, p in params.items() if k not in _POLICY_OWN}
    where = f"{algo} policy_kwargs"
    for name, value in kwargs.items():
        if name not in allowed:
            raise ValueError(f"{where}: unknown key {name!r}; allowed: {sorted(allowed)}")
        default = allowed[name]
        if name == "net_arch":
            if not _check_net_arch(value):
                raise ValueError(f"{where}: net_arch = {value!r} must be a list of layer sizes "
                                 "(integers in [1, 65536]) or a mapping {pi: [...], vf: [...]}")
        elif name == "activation_fn":
            if value not in ACTIVATIONS:
                raise ValueError(f"{where}: activation_fn = {value!r} is not allowed: use one "
                                 f"of {sorted(ACTIVATIONS)}")
        elif isinstance(default, type) or name.endswith("_class"):
            raise ValueError(f"{where}: {name} takes a Python class, which a YAML or the "
                             "command line cannot give; leave it at its default")
        elif name.endswith("_kwargs"):
            if not isinstance(value, dict):
                raise ValueError(f"{where}: {name} = {value!r} must be a mapping")
        else:
            _check_kind(where, name, value, default)


@dataclass(frozen=True)
class AgentConfig:
    """What ``train`` needs besides the env: the algorithm and its keywords."""

    algo: str
    n_envs: int = 8
    policy: str = "MlpPolicy"
    n_timesteps: int = 100_000
    normalize: bool | str = True
    curriculum: dict[str, float] | None = None
    algo_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        cls = algo_class(self.algo)
        if not (isinstance(self.n_envs, int) and 1 <= self.n_envs <= 4096):
            raise ValueError(f"n_envs = {self.n_envs!r} is out of range: allowed [1, 4096]")
        if not (isinstance(self.n_timesteps, int) and 1 <= self.n_timesteps <= 10**9):
            raise ValueError(f"n_timesteps = {self.n_timesteps!r} is out of range: allowed "
                             "[1, 1e9]")
        if self.normalize not in (True, False, "obs", "reward"):
            raise ValueError(f"normalize = {self.normalize!r} is not allowed: use true (obs and "
                             "reward), false, 'obs', 'reward' or a mapping of "
                             f"{list(NORMALIZE_KEYS)}")
        if self.curriculum is not None:
            check_curriculum(self.curriculum)
        params = inspect.signature(cls.__init__).parameters
        allowed = {k for k in params if not k.startswith("_")} - {"self", "policy",
                                                                  *TRAINER_OWNED}
        for name in self.algo_kwargs:
            if name in TRAINER_OWNED:
                raise ValueError(f"{self.algo} hyperparameter {name} is set by steer-env train: "
                                 f"{TRAINER_OWNED[name]}")
            if name.startswith("_"):
                raise ValueError(f"{self.algo} hyperparameter {name} is a private keyword of "
                                 f"{cls.__name__}, not a hyperparameter")
            if name in OBJECT_KEYWORDS:
                raise ValueError(f"{self.algo} hyperparameter {name} takes a Python object, "
                                 "which a YAML or the command line cannot give")
        unknown = sorted(set(self.algo_kwargs) - allowed)
        if unknown:
            raise ValueError(f"unknown {self.algo} hyperparameter(s) {unknown}; allowed: "
                             f"{sorted(allowed - set(OBJECT_KEYWORDS))} and "
                             f"{[*_OWN_KEYS, 'callback']}")
        policies = getattr(cls, "policy_aliases", {})
        if self.policy not in policies:
            raise ValueError(f"policy = {self.policy!r} is not a policy of {self.algo}: use one "
                             f"of {sorted(policies)}")
        for name, value in self.algo_kwargs.items():
            if name == "ent_coef" and isinstance(params[name].default, str):
                _check_ent_coef(self.algo, value)
                continue
            if name == "target_entropy":
                if value != "auto" and (isinstance(value, bool) or not isinstance(
                        value, (int, float)) or not math.isfinite(value)):
                    raise ValueError(f"{self.algo} hyperparameter target_entropy = {value!r} "
                                     "must be 'auto' or a finite number")
                continue
            _check_kind(self.algo, name, value, params[name].default)
            if name == "train_freq":
                n = value[0] if isinstance(value, (list, tuple)) else value
                if n < 1:
                    raise ValueError(f"{self.algo} hyperparameter train_freq = {value!r} is out "
                                     "of range: allowed integers >= 1 (or [n >= 1, unit])")
            if name in RANGES and value is not None:
                _check_range(self.algo, name, value)
            if name == "policy_kwargs":
                check_policy_kwargs(self.algo, policies[self.policy], value)
        self._check_batch()

    def _check_batch(self) -> None:
        """What SB3 asserts only once the model is built: an on-policy rollout of more than
        one step, and a mini-batch of at least two for the advantage normalisation."""
        if self.algo not in ("ppo", "recurrent_ppo"):
            return
        kw = self.algo_kwargs
        cls = algo_class(self.algo)
        defaults = inspect.signature(cls.__init__).parameters
        n_steps = kw.get("n_steps", defaults["n_steps"].default)
        batch = kw.get("batch_size", defaults["batch_size"].default)
        if n_steps * self.n_envs < 2:
            raise ValueError(f"{self.algo}: n_steps x n_envs = {n_steps} x {self.n_envs} must "
                             "be at least 2 (one rollout of one step cannot be learned from)")
        if batch < 2:
            raise ValueError(f"{self.algo} hyperparameter batch_size = {batch} is out of range: "
                             "allowed [2, 1e7] (the advantages are normalised per mini-batch)")

    def as_record(self) -> dict[str, Any]:
        """The block a run's ``train.json`` holds as ``config`` (``from_dict`` reads it back;
        the run's total steps are stored beside it, so no ``n_timesteps``)."""
        return {"n_envs": self.n_envs, "policy": self.policy, "normalize": self.normalize,
                **({"curriculum": self.curriculum} if self.curriculum else {}),
                **self.algo_kwargs}

    @classmethod
    def from_dict(cls, algo: str, block: dict[str, Any]) -> AgentConfig:
        """A config from a YAML block (either form, module docstring); an explicit
        ``curriculum`` key (e.g. an override ``curriculum: null``) wins over ``callback``."""
        block = dict(block)
        from_callback = _curriculum_from_callbacks(block.pop("callback", None))
        block.setdefault("curriculum", from_callback)
        if "normalize" in block:
            block["normalize"] = _normalize_mode(block["normalize"])
        own = {k: block[k] for k in _OWN_KEYS if k in block}
        rest = {k: v for k, v in block.items() if k not in _OWN_KEYS}
        return cls(algo=algo.lower(), **own, algo_kwargs=rest)


def load_config(algo: str, env_id: str, path: str | Path | None = None,
                overrides: dict[str, Any] | None = None) -> AgentConfig:
    """The ``default`` block of ``path`` (default: our YAML for ``algo``) updated with the
    block for ``env_id`` (when there is one; ours already merge ``default``), then with
    ``overrides``."""
    import yaml

    algo_class(algo)
    p = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo.lower()}.yml"
    if not p.is_file():
        raise ValueError(f"hyperparameter file {str(p)!r} does not exist")
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8")) or {}
    except yaml.YAMLError as exc:
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ValueError(f"{p}: not a hyperparameter file steer-env train reads ({problem}"
                         f"{where}); plain YAML only: tags such as !!python/object are refused"
                         ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{p}: unreadable ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{p}: expected a mapping of env ids to hyperparameters")
    block = {**(data.get("default") or {}), **(data.get(env_id) or {})}
    block.update(overrides or {})
    return AgentConfig.from_dict(algo, block)
