"""One interface for everything that steers an env: open-loop signals, the closed-loop driver and
trained policies, so that whoever evaluates them (``baselines.rollout``) does not care which it
drives. The agents' policies (``agents.controller``) implement the same protocol.

The protocol (:class:`Controller`)::

    ctrl.reset(env, info)        # at the start of every episode, after env.reset()
    action = ctrl.act(obs)       # every step: an array (1,) in [-1, 1]

plus three attributes: ``name`` (str), ``env_kwargs`` (the env constructor keywords the
controller needs, e.g. ``{"action_mode": "angle"}``) and ``deterministic`` (True: every episode
on the same model is the same, so one episode per grid cell suffices). A controller may also
have ``env_id``: a registered env id to use instead of the track's paper-exact id (e.g. a policy
trained on a ``-v1`` id); its track must be the grid's.

A controller is built per grid cell by a :class:`ControllerFactory` from a
:class:`CellContext`.

Adapters here:

- :class:`OpenLoopSignal`: any psi(t) [rad] callable, e.g. a ``baselines.sinusoid.TwoPulse``,
  played open-loop in the env's ``"angle"`` action mode (the action is psi at the step's end
  divided by the env's angle scale, ``psi_max_rad`` on the paper-exact ids); by default at
  100 Hz, the optimiser's sampling (``OptimiseConfig.signal_dt`` = 0.01 s), so an optimised
  signal's episode Jw equals the optimiser's Jw;
- :class:`PolicyController`: any callable policy obs -> action;
- the preview driver (``baselines.driver.PreviewDriver``) satisfies the protocol itself.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from baselines.driver import angle_action_scale

# The optimiser's signal sampling: open-loop signals play at this rate by default [Hz].
OPEN_LOOP_HZ = 100.0


@runtime_checkable
class Controller(Protocol):
    """What the grid runner drives (see the module docstring)."""

    name: str
    deterministic: bool

    @property
    def env_kwargs(self) -> Mapping[str, Any]: ...

    def reset(self, env: Any, info: Mapping[str, Any]) -> None: ...

    def act(self, obs: ArrayLike) -> NDArray[np.floating]: ...


# --- adapters -------------------------------------------------------------------------------------
@dataclass
class OpenLoopSignal:
    """An open-loop steering-wheel signal psi(t) [rad] played in the env's ``"angle"`` mode.

    Step k (from 0) commands psi((k + 1) h), h = 1 / control_hz, as the angle at the step's end
    (the env ramps linearly within the step): the same input as ``steer_env.simulate`` with
    ``signal_dt = h``. The signal must start at psi(0) = 0 (the env starts at rest). Actions are
    float64 so the commanded angle is not rounded to float32.
    """

    signal: Callable[[Any], Any]
    name: str = "signal"
    control_hz: float = OPEN_LOOP_HZ
    deterministic: bool = True
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not callable(self.signal):
            raise TypeError("OpenLoopSignal.signal must be a callable psi(t) [rad]")
        psi0 = float(np.asarray(self.signal(np.array([0.0])), dtype=np.float64).reshape(-1)[0])
        if abs(psi0) > 1e-9:
            raise ValueError(f"OpenLoopSignal {self.name!r}: psi(0) = {psi0} rad; the env starts "
                             "at psi = 0")
        self._k = 0
        self._h = 1.0 / self.control_hz
        self._scale = 1.0

    @property
    def env_kwargs(self) -> Mapping[str, Any]:
        return {"action_mode": "angle", "control_hz": self.control_hz}

    def reset(self, env: Any, info: Mapping[str, Any]) -> None:
        cfg = env.unwrapped.config
        if abs(cfg.control_hz - self.control_hz) > 1e-9:
            raise ValueError(f"the env runs at control_hz = {cfg.control_hz}; signal "
                             f"{self.name!r} plays at {self.control_hz}")
        self._h = float(cfg.control_dt)
        speed = float(info.get("speed_kmh", cfg.base_speed_kmh)) if info else \
            float(cfg.base_speed_kmh)
        self._scale = angle_action_scale(env, speed)
        self._k = 0

    def act(self, obs: ArrayLike) -> NDArray[np.float64]:
        self._k += 1
        psi = float(np.asarray(self.signal(np.array([self._k * self._h])),
                               dtype=np.float64).reshape(-1)[0])
        return np.array([min(max(psi / self._scale, -1.0), 1.0)])


@dataclass
class PolicyController:
    """Any callable policy ``obs -> action`` (shape (1,) or a scalar, in [-1, 1]).

    ``env_kwargs``: the env keywords the policy was trained with; ``on_reset``: optional
    ``f(env, info)`` called at every episode start (e.g. to reset a recurrent state);
    ``deterministic``: whether the policy's actions depend only on the observation.
    """

    policy: Callable[[Any], Any]
    name: str = "policy"
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    deterministic: bool = True
    on_reset: Callable[[Any, Mapping[str, Any]], None] | None = None
    env_id: str | None = None

    def reset(self, env: Any, info: Mapping[str, Any]) -> None:
        if self.on_reset is not None:
            self.on_reset(env, info)

    def act(self, obs: ArrayLike) -> NDArray[np.float32]:
        a = np.asarray(self.policy(obs), dtype=np.float64).reshape(-1)
        if a.size != 1:
            raise ValueError(f"policy {self.name!r} returned {a.size} actions; expected 1")
        return np.clip(a, -1.0, 1.0).astype(np.float32)


# --- building a controller per cell --------------------------------------------------------------
@dataclass(frozen=True)
class CellContext:
    """What a controller factory may know of a grid cell: the track, speed [km/h], the cell's
    freeplay [rad], kinetic friction [Nm] and static/kinetic ratio, and a cache directory for
    expensive preparations (optimised signals). Closed-loop controllers must ignore the
    freeplay and friction: only the per-cell open-loop optimum uses them."""

    track: str
    speed_kmh: float
    freeplay_rad: float = 0.0
    friction_nm: float = 0.0
    static_ratio: float = 1.0
    cache_dir: Path | None = None
    paper_dir: Path | None = None


class ControllerFactory(Protocol):
    """``factory(ctx) -> Controller`` for one cell; an optional ``prepare(contexts)`` does the
    expensive work for all cells of a sweep at once (e.g. optimise signals concurrently), and an
    optional ``cache_paths(contexts)`` names the files that work is cached in (``steer-env
    reproduce --force-signals`` deletes them).
    An optional ``ship_controller = True`` tells the Ray backend (``experiments.grid.ray``) to
    build the controller in the driver process and ship the (small, self-contained) object to
    the worker; without it the factory itself is shipped and called on the worker."""

    def __call__(self, ctx: CellContext) -> Controller: ...


__all__ = ["OPEN_LOOP_HZ", "CellContext", "Controller", "ControllerFactory", "OpenLoopSignal",
           "PolicyController"]
