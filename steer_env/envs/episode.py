"""The randomised episode parameters, described once: ``EPISODE_PARAMS`` drives
``EpisodeParams``, the reset-option and ``set_params`` keys, the info keys, the context
observation, the kernel columns the fast path fills, and the evaluation grids of
``UncertaintySet``.

Adding a randomised parameter touches one line of the table, a field of ``EpisodeParams`` (a
test checks the two agree), and the kernel if it needs a new column.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from steer_env import kernel_layout as KY
from steer_env.params import SPEED_RANGE_KMH, check_range

if TYPE_CHECKING:  # config imports this module
    from steer_env.envs.config import EnvConfig


@dataclass(frozen=True)
class EpisodeParamSpec:
    """One randomised episode parameter.

    ``name`` is at once the ``EpisodeParams`` field, the reset-option / ``set_params`` key,
    the info key and the context-observation name. ``limits``: the hard limits of any value.
    ``fixed_field`` / ``range_field``: the ``EnvConfig`` keywords that fix it or give its
    uniform draw (None: derived from the others). ``kernel_column``: the ``steer_env.kernel``
    parameter column the value fills directly (None: a change re-packs the row, the slow
    path). ``obs_scale``: SI units per unit of the scaled context observation. ``label`` and
    ``unit``: what it is, for tables and docs.
    """

    name: str
    limits: tuple[float, float]
    fixed_field: str | None
    range_field: str | None
    kernel_column: int | None
    obs_scale: float
    label: str
    unit: str


EPISODE_PARAMS: tuple[EpisodeParamSpec, ...] = (
    EpisodeParamSpec("freeplay_rad", (0.0, 0.5), "freeplay_rad", "freeplay_range_rad",
                     KY.P_FREEPLAY, 0.1, "freeplay e0 of the steering gear", "steering-wheel rad"),
    EpisodeParamSpec("friction_nm", (0.0, 500.0), "friction_nm", "friction_range_nm", KY.P_MK,
                     10.0, "kinetic king-pin friction M_T0K", "Nm"),
    # derived: friction_static_ratio x M_T0K unless set
    EpisodeParamSpec("friction_static_nm", (0.0, 500.0), None, None, KY.P_MS, 10.0,
                     "static king-pin friction M_T0S", "Nm"),
    # the track's default unless fixed or drawn
    EpisodeParamSpec("speed_kmh", SPEED_RANGE_KMH, "speed_kmh", "speed_range_kmh", None, 90.0,
                     "forward speed", "km/h"),
)
PARAM_NAMES: tuple[str, ...] = tuple(p.name for p in EPISODE_PARAMS)
PARAM_LIMITS: dict[str, tuple[float, float]] = {p.name: p.limits for p in EPISODE_PARAMS}
# the parameters drawn from a range, in the order their uniforms are taken from the stream
DRAWN_PARAMS: tuple[EpisodeParamSpec, ...] = tuple(p for p in EPISODE_PARAMS if p.range_field)
FAST_COLUMNS: tuple[tuple[int, int], ...] = tuple(
    (j, p.kernel_column) for j, p in enumerate(EPISODE_PARAMS) if p.kernel_column is not None)
FRICTION_MAX_NM = PARAM_LIMITS["friction_nm"][1]


@dataclass(frozen=True)
class EpisodeParams:
    """The randomised parameters of one episode (``EPISODE_PARAMS`` describes each)."""

    freeplay_rad: float
    friction_nm: float
    friction_static_nm: float
    speed_kmh: float

    def as_dict(self) -> dict[str, float]:
        """{name: value}: the info entries, and reset options that replay this episode."""
        return {name: getattr(self, name) for name in PARAM_NAMES}

    def as_tuple(self) -> tuple[float, ...]:
        return tuple(getattr(self, name) for name in PARAM_NAMES)


def check_options(options: Mapping[str, Any] | None, extra: Sequence[str] = ()) -> dict[str, Any]:
    """Validate the keys of ``reset(options=...)``; unknown keys are a ValueError."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(f"reset options must be a dict, got {type(options).__name__}")
    allowed = (*PARAM_NAMES, *extra)
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ValueError(f"reset options {unknown} are unknown; allowed: {list(allowed)}")
    return dict(options)


def check_option_value(key: str, value: Any, owner: str = "reset options") -> float | None:
    """One parameter value checked against its limits (None = draw as usual); booleans are
    not numbers here."""
    if value is None:
        return None
    lo, hi = PARAM_LIMITS[key]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise ValueError(f"{owner}.{key} must be a number in [{lo}, {hi}], got {value!r}")
    return check_range(owner, key, value, lo, hi)


def check_params(params: Mapping[str, Any], owner: str) -> dict[str, float | None]:
    """Keys and values of ``set_params(**params)`` / pinned options, all checked first."""
    unknown = sorted(set(params) - set(PARAM_NAMES))
    if unknown:
        raise ValueError(f"{owner}: unknown parameter(s) {unknown}; allowed: {list(PARAM_NAMES)}")
    return {k: check_option_value(k, v, owner=owner) for k, v in params.items()}


def _values(u: Sequence[Any], cfg: EnvConfig) -> dict[str, Any]:
    """{name: value} of every episode parameter from the drawn parameters' uniforms ``u`` (in
    ``DRAWN_PARAMS`` order; floats, or arrays of one uniform per episode): each fixed by
    ``cfg``, drawn from its range or at its default (the base speed), and the static friction
    ``friction_static_ratio`` x the kinetic, capped at its limit. Floats in, floats out: the
    per-episode draw runs this on floats (numpy's per-call cost would triple it)."""
    values: dict[str, Any] = {}
    for p, uj in zip(DRAWN_PARAMS, u, strict=True):
        fixed = getattr(cfg, p.fixed_field)
        rng_pair = getattr(cfg, p.range_field)
        if fixed is not None:
            values[p.name] = fixed
        elif rng_pair is not None:
            lo, hi = rng_pair
            values[p.name] = lo + (hi - lo) * uj
        else:
            values[p.name] = cfg.base_speed_kmh  # the one drawn parameter with a default
    values["friction_static_nm"] = static_friction(values["friction_nm"], cfg)
    return values


def static_friction(kinetic_nm: Any, cfg: EnvConfig) -> Any:
    """The derived static friction M_T0S [Nm] of a kinetic one (a float or an array)."""
    static = kinetic_nm * cfg.friction_static_ratio
    if isinstance(static, np.ndarray):
        return np.minimum(static, FRICTION_MAX_NM)
    return min(static, FRICTION_MAX_NM)


def draw_episodes(rngs: Sequence[np.random.Generator], cfg: EnvConfig) -> NDArray[np.float64]:
    """``draw_values(rngs[i], cfg)`` for every i, as rows of values (n,
    ``len(PARAM_NAMES)``): the same numbers, the same draws from each generator; cheaper
    from about five episodes on."""
    u = np.empty((len(rngs), len(DRAWN_PARAMS)))
    for k, rng in enumerate(rngs):
        rng.random(out=u[k])
    values = _values(list(u.T), cfg)
    vals = np.empty((len(rngs), len(PARAM_NAMES)))
    for j, name in enumerate(PARAM_NAMES):
        vals[:, j] = values[name]
    return vals


def draw_values(
    rng: np.random.Generator, cfg: EnvConfig, options: Mapping[str, Any] | None = None
) -> list[float]:
    """One episode's parameters for the ``EnvConfig`` ``cfg``, in ``PARAM_NAMES`` order: a
    uniform per drawn parameter from ``rng`` (always all of them, in ``DRAWN_PARAMS`` order, so
    the stream does not depend on which values are fixed), then the constructor's fixed
    values, then ``options`` (key-checked already; None values mean "as drawn")."""
    values = _values(rng.random(len(DRAWN_PARAMS)).tolist(), cfg)
    opts = {k: v for k, v in (options or {}).items() if v is not None}
    for p in DRAWN_PARAMS:
        if p.name in opts:
            values[p.name] = check_option_value(p.name, opts[p.name])
    if "friction_static_nm" in opts:
        static = check_option_value("friction_static_nm", opts["friction_static_nm"])
        if static < values["friction_nm"]:
            raise ValueError(f"reset options.friction_static_nm = {static!r} is below the "
                             f"episode's kinetic friction friction_nm = {values['friction_nm']!r}"
                             " Nm: static friction must be >= kinetic")
        values["friction_static_nm"] = static
    elif "friction_nm" in opts:
        values["friction_static_nm"] = static_friction(values["friction_nm"], cfg)
    return [float(values[k]) for k in PARAM_NAMES]


@dataclass(frozen=True)
class UncertaintySet:
    """A box of episode parameters to train on and evaluate over (RRLS's uncertainty set).

    Training randomises uniformly inside it (``env_kwargs()``, the constructor keywords);
    evaluation runs fixed episodes on ``grid(n)`` (n values per axis, the box's ends
    included) or on its ``vertices()``, given as reset options. ``inner(f)`` is the box shrunk
    about its centre to a fraction f, for a train-inside / test-outside split: train on
    ``s.inner(0.5).env_kwargs()``, test on ``s.grid(3)``, whose outer points are
    extrapolation. ``speed_kmh`` None keeps the track's speed.
    """

    freeplay_rad: tuple[float, float] = (0.0, 0.1)
    friction_nm: tuple[float, float] = (0.0, 8.1)
    speed_kmh: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("freeplay_rad", "friction_nm", "speed_kmh"):
            pair = getattr(self, name)
            if pair is None:
                continue
            lo, hi = (check_range("UncertaintySet", f"{name}[{i}]", v, *PARAM_LIMITS[name])
                      for i, v in enumerate(pair))
            if hi < lo:
                raise ValueError(f"UncertaintySet.{name} = {pair!r}: low must not exceed high")
            object.__setattr__(self, name, (lo, hi))

    def _axes(self) -> dict[str, tuple[float, float]]:
        return {k: v for k, v in (("freeplay_rad", self.freeplay_rad),
                                  ("friction_nm", self.friction_nm),
                                  ("speed_kmh", self.speed_kmh)) if v is not None}

    def env_kwargs(self) -> dict[str, tuple[float, float]]:
        """The constructor keywords that draw every episode uniformly from the box."""
        by_name = {p.name: p for p in EPISODE_PARAMS}
        return {by_name[k].range_field: v for k, v in self._axes().items()}

    def grid(self, n: int = 3) -> list[dict[str, float]]:
        """Reset options of the n^d grid over the box (ends included), in row-major order."""
        if not (isinstance(n, (int, np.integer)) and n >= 2):
            raise ValueError(f"UncertaintySet.grid: n = {n!r} is out of range: allowed "
                             "integers >= 2")
        axes = self._axes()
        values = [np.linspace(lo, hi, int(n)).tolist() for lo, hi in axes.values()]
        return [dict(zip(axes, combo, strict=True)) for combo in itertools.product(*values)]

    def vertices(self) -> list[dict[str, float]]:
        """Reset options of the box's 2^d corners."""
        return self.grid(2)

    def inner(self, fraction: float) -> UncertaintySet:
        """The box shrunk about its centre to ``fraction`` (0, 1] of each side."""
        f = check_range("UncertaintySet.inner", "fraction", fraction, 1e-6, 1.0)

        def shrink(pair: tuple[float, float] | None) -> tuple[float, float] | None:
            if pair is None:
                return None
            mid, half = 0.5 * (pair[0] + pair[1]), 0.5 * f * (pair[1] - pair[0])
            return (mid - half, mid + half)

        return UncertaintySet(shrink(self.freeplay_rad), shrink(self.friction_nm),
                              shrink(self.speed_kmh))

    def contains(self, params: Mapping[str, float]) -> bool:
        """Whether an episode's parameters (e.g. ``info``) lie inside the box."""
        return all(lo <= params[k] <= hi for k, (lo, hi) in self._axes().items())
