"""What the envs' reward promises beyond the compiled step (``steer_env.envs.step`` pays it):
its bounds in the bounded reward mode, and the optional potential-based shaping.

``success_bound`` bounds the rewarded criterion of any episode at the configured speeds, hence
minus the return of every successful one; the violation penalty sits on top of it, so every
successful episode returns more than every violating one. ``reward_bound`` bounds |reward| of
any step.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from steer_env.envs.config import TORQUE_PSI_DOT_BOUND_RAD_S, EnvConfig
from steer_env.envs.observation import N_SENSOR
from steer_env.params import table1_w3

# the clipped preview range [m] (``PREVIEW_SPEC``): bounds the shaping potential's offset
PREVIEW_BOUND_M = 25.0


def speed_extremes(cfg: EnvConfig) -> tuple[float, float]:
    """The lowest and highest speed [km/h] of the configured episodes."""
    if cfg.speed_range_kmh is not None:
        return cfg.speed_range_kmh
    return cfg.base_speed_kmh, cfg.base_speed_kmh


def success_bound(cfg: EnvConfig, w1: float, w2: float, residual_psi_max_rad: float) -> float:
    """An upper bound of the rewarded criterion (capped kappa and a_ymax) over any episode at
    the configured speeds, hence of -return of every successful one:
    ``steering + w2 / d_floor^2 + max(w3) a_lim^2``. Steering: the episode lasts at most the
    time limit 2T, so ``w1/T * integral(psi_dot^2) <= 2 w1 max(psi_dot)^2`` with max psi_dot =
    2 u_max / h in angle mode (a ramp between two commands within +-u_max, the residual
    signal's largest angle ``residual_psi_max_rad`` added; h the control step), the rate scale
    in rate mode, and ``TORQUE_PSI_DOT_BOUND_RAD_S`` assumed in torque mode (no kinematic bound
    there). ``w1``, ``w2``: the criterion's weights."""
    lo, hi = speed_extremes(cfg)
    # the action scale falls with speed (psi_ay = p a (L / V^2 + K_us)): largest at lo
    scale = cfg.action_scale(lo)
    if cfg.action_mode == "angle":
        u_max = min(cfg.psi_max_rad, residual_psi_max_rad + scale)
        psi_dot_max = 2.0 * u_max / cfg.control_dt
    elif cfg.action_mode == "rate":
        psi_dot_max = scale
    else:
        psi_dot_max = TORQUE_PSI_DOT_BOUND_RAD_S
    speeds = np.append(np.arange(lo, hi, 1.0), hi)
    w3 = max(table1_w3(float(v)) for v in speeds)
    return (2.0 * w1 * psi_dot_max**2 + w2 / cfg.d_floor_m**2
            + w3 * cfg.a_y_limit_mps2**2)


def reward_bound(cfg: EnvConfig, success: float) -> float:
    """|reward| of any step is at most this in the bounded and log modes (inf in the paper
    mode), given ``success`` (``success_bound``, of the log of the criterion in the log mode):
    a step pays at most one criterion increment (<= ``success``) plus, on a violation, the
    penalty (<= ``success + penalty_base + penalty_progress``); shaping adds at most ``2 *
    shaping_weight * PREVIEW_BOUND_M``."""
    if cfg.reward_mode == "paper":
        return float("inf")
    return (2.0 * success + cfg.penalty_base + cfg.penalty_progress
            + 2.0 * cfg.shaping_weight * PREVIEW_BOUND_M)


class Shaping:
    """Potential-based shaping (off when ``shaping_weight`` is 0): ``Phi = -k |e|``, e the
    lateral offset of the car from the centre of the next gate (of the bounds, with
    ``preview_features="bounds"``) observed ``shaping_preview_m`` ahead, 0 once an episode has
    ended; each row's reward gets ``Phi(s') - Phi(s)`` (see ``EnvConfig.shaping_weight``)."""

    def __init__(self, cfg: EnvConfig, num_envs: int, observation_scale: NDArray[np.float64]
                 ) -> None:
        self.weight = cfg.shaping_weight
        j = N_SENSOR + cfg.n_preview_features * cfg.preview_m.index(cfg.shaping_preview_m)
        # the observation columns of the right / left edges at the shaping distance
        self._cols = (j + 2, j + 3) if cfg.n_preview_features == 4 else (j, j + 1)
        self._scale = float(observation_scale[self._cols[0]]) if cfg.observation_scaling \
            else None
        self._potential = np.zeros(num_envs)

    @property
    def on(self) -> bool:
        return self.weight > 0.0

    def potential(self, obs: NDArray[np.float32], done: NDArray[np.bool_]) -> NDArray[np.float64]:
        """(B,) potential of the observations ``obs`` (0 where ``done``)."""
        right, left = self._cols
        offset = 0.5 * (obs[:, right].astype(np.float64) + obs[:, left])
        if self._scale is not None:
            offset = offset * self._scale
        pot = -self.weight * np.abs(offset)
        return np.where(done, 0.0, pot)

    def reset(self, mask: NDArray[np.bool_], obs: NDArray[np.float32],
              done: NDArray[np.bool_]) -> None:
        """The rows where ``mask`` is True start from their new observation's potential."""
        self._potential[mask] = self.potential(obs, done)[mask]

    def add(self, reward: NDArray[np.float64], active: NDArray[np.bool_],
            obs: NDArray[np.float32], done: NDArray[np.bool_]) -> None:
        """Add ``Phi(s') - Phi(s)`` to the rewards of the rows that were ``active``."""
        pot = self.potential(obs, done)
        reward += np.where(active, pot - self._potential, 0.0)
        self._potential[:] = pot


__all__ = ["PREVIEW_BOUND_M", "Shaping", "reward_bound", "speed_extremes", "success_bound"]
