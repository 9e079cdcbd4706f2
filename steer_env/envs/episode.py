"""The randomised episode parameters of the envs (``steer_env.quantities.EPISODE_PARAMS``
describes each): one episode's values (``EpisodeParams``), the checks of reset options and
``set_params``, the per-episode draw from a ``DrawPlan`` (what the constructor fixed, what it
draws from which range), and the evaluation boxes of ``UncertaintySet``.

Adding a randomised parameter touches one row of the quantities' table, a field of
``EpisodeParams`` and of ``DrawPlan``'s builder (tests check that they agree), and the kernel
if it needs a new column.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from steer_env.params import check_range
from steer_env.quantities import (
    BY_NAME,
    EPISODE_PARAMS,
    FREEPLAY,
    FRICTION,
    FRICTION_STATIC,
    PARAM_NAMES,
    SPEED,
    Quantity,
    static_friction_nm,
)

# the parameters drawn from a range, in the order their uniforms are taken from the stream
DRAWN_PARAMS: tuple[Quantity, ...] = tuple(p for p in EPISODE_PARAMS if p.range_field)
# (index in PARAM_NAMES, kernel column) of the parameters that fill a kernel column directly
FAST_COLUMNS: tuple[tuple[int, int], ...] = tuple(
    (j, p.kernel_column) for j, p in enumerate(EPISODE_PARAMS) if p.kernel_column is not None)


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


@dataclass(frozen=True)
class DrawPlan:
    """How an env sets each drawn parameter (``DRAWN_PARAMS`` order): ``fixed`` a value (or
    None), else drawn uniformly from ``ranges`` (or None), else its ``defaults`` value; the static
    friction is ``static_ratio`` times the kinetic one. ``EnvConfig.draw_plan`` builds it."""

    fixed: tuple[float | None, ...]
    ranges: tuple[tuple[float, float] | None, ...]
    defaults: tuple[float | None, ...]
    static_ratio: float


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
    lo, hi = BY_NAME[key].limits
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise ValueError(f"{owner}.{key} must be a number in [{lo}, {hi}], got {value!r}")
    return check_range(owner, key, value, lo, hi)


def check_params(params: Mapping[str, Any], owner: str) -> dict[str, float | None]:
    """Keys and values of ``set_params(**params)`` / pinned options, all checked first."""
    unknown = sorted(set(params) - set(PARAM_NAMES))
    if unknown:
        raise ValueError(f"{owner}: unknown parameter(s) {unknown}; allowed: {list(PARAM_NAMES)}")
    return {k: check_option_value(k, v, owner=owner) for k, v in params.items()}


def _values(u: Sequence[Any], plan: DrawPlan) -> dict[str, Any]:
    """{name: value} of every episode parameter from the drawn parameters' uniforms ``u`` (in
    ``DRAWN_PARAMS`` order; floats, or arrays of one uniform per episode): each fixed, drawn
    from its range or at its default, and the static friction from the kinetic one. Floats in,
    floats out: the per-episode draw runs this on floats (numpy's per-call cost would triple
    it)."""
    values: dict[str, Any] = {}
    for p, uj, fixed, pair, default in zip(DRAWN_PARAMS, u, plan.fixed, plan.ranges,
                                           plan.defaults, strict=True):
        if fixed is not None:
            values[p.name] = fixed
        elif pair is not None:
            lo, hi = pair
            values[p.name] = lo + (hi - lo) * uj
        else:
            values[p.name] = default
    values[FRICTION_STATIC.name] = static_friction_nm(values[FRICTION.name], plan.static_ratio)
    return values


def draw_episodes(rngs: Sequence[np.random.Generator], plan: DrawPlan) -> NDArray[np.float64]:
    """``draw_values(rngs[i], plan)`` for every i, as rows of values (n, ``len(PARAM_NAMES)``):
    the same numbers, the same draws from each generator; cheaper from about five episodes
    on."""
    u = np.empty((len(rngs), len(DRAWN_PARAMS)))
    for k, rng in enumerate(rngs):
        rng.random(out=u[k])
    values = _values(list(u.T), plan)
    vals = np.empty((len(rngs), len(PARAM_NAMES)))
    for j, name in enumerate(PARAM_NAMES):
        vals[:, j] = values[name]
    return vals


def draw_values(
    rng: np.random.Generator, plan: DrawPlan, options: Mapping[str, Any] | None = None
) -> list[float]:
    """One episode's parameters under ``plan``, in ``PARAM_NAMES`` order: a uniform per drawn
    parameter from ``rng`` (always all of them, in ``DRAWN_PARAMS`` order, so the stream does
    not depend on which values are fixed), then the constructor's fixed values, then
    ``options`` (key-checked already; None values mean "as drawn")."""
    values = _values(rng.random(len(DRAWN_PARAMS)).tolist(), plan)
    opts = {k: v for k, v in (options or {}).items() if v is not None}
    for p in DRAWN_PARAMS:
        if p.name in opts:
            values[p.name] = check_option_value(p.name, opts[p.name])
    kinetic = values[FRICTION.name]
    if FRICTION_STATIC.name in opts:
        static = check_option_value(FRICTION_STATIC.name, opts[FRICTION_STATIC.name])
        if static < kinetic:
            raise ValueError(f"reset options.friction_static_nm = {static!r} is below the "
                             f"episode's kinetic friction friction_nm = {kinetic!r}"
                             " Nm: static friction must be >= kinetic")
        values[FRICTION_STATIC.name] = static
    elif FRICTION.name in opts:
        values[FRICTION_STATIC.name] = static_friction_nm(kinetic, plan.static_ratio)
    return [float(values[k]) for k in PARAM_NAMES]


@dataclass(frozen=True)
class UncertaintySet:
    """A box of episode parameters to train on and evaluate over (RRLS's uncertainty set).

    Training randomises uniformly inside it (``env_kwargs()``, the constructor keywords);
    evaluation runs fixed episodes on ``grid(n)`` (n values per axis, the box's ends
    included) or on its ``vertices()``, given as reset options. ``inner(f)`` is the box shrunk
    about its centre to a fraction f, for a train-inside / test-outside split: train on
    ``s.inner(0.5).env_kwargs()``, test on ``s.grid(3)``, whose outer points are
    extrapolation. ``speed_kmh`` None keeps the track's speed. The default box is the envs'
    default training ranges.
    """

    freeplay_rad: tuple[float, float] = FREEPLAY.default_range  # type: ignore[assignment]
    friction_nm: tuple[float, float] = FRICTION.default_range  # type: ignore[assignment]
    speed_kmh: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name, pair in self._axes().items():
            lo, hi = (check_range("UncertaintySet", f"{name}[{i}]", v, *BY_NAME[name].limits)
                      for i, v in enumerate(pair))
            if hi < lo:
                raise ValueError(f"UncertaintySet.{name} = {pair!r}: low must not exceed high")
            object.__setattr__(self, name, (lo, hi))

    def _axes(self) -> dict[str, tuple[float, float]]:
        return {k: v for k, v in ((FREEPLAY.name, self.freeplay_rad),
                                  (FRICTION.name, self.friction_nm),
                                  (SPEED.name, self.speed_kmh)) if v is not None}

    def env_kwargs(self) -> dict[str, tuple[float, float]]:
        """The constructor keywords that draw every episode uniformly from the box."""
        return {BY_NAME[k].range_field: v for k, v in self._axes().items()}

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


__all__ = ["DRAWN_PARAMS", "FAST_COLUMNS", "DrawPlan", "EpisodeParams", "UncertaintySet",
           "check_option_value", "check_options", "check_params", "draw_episodes",
           "draw_values"]
