"""Each row's episode parameters: the generator that draws them, the values ``set_params``
pinned, the values of the current episode, and their way into the kernel row and the action
scale (``EpisodeRows``). The batch (``steer_env.envs.core``) resets the rows' state after."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from steer_env.batch import KernelBatch, RunSpec, pack_params
from steer_env.envs.config import EnvConfig
from steer_env.envs.episode import (
    FAST_COLUMNS,
    EpisodeParams,
    check_params,
    draw_episodes,
    draw_values,
)
from steer_env.quantities import PARAM_NAMES, SPEED

_SPEED = PARAM_NAMES.index(SPEED.name)
# up to this many rows (the single env, the few sub-envs an SB3 step resets) a loop over the
# rows is faster than numpy's per-call cost of the vectorised paths
FEW_ROWS = 4


class EpisodeRows:
    """The episode parameters of a batch's rows (``EPISODE_PARAMS`` order).

    ``rngs[i]``: row i's generator (the front ends seed it); ``pinned[i]``: the values
    ``set_params`` fixed for its later episodes; ``values`` (B, len(PARAM_NAMES)): the current
    episodes' values, ``info[i]`` the same as row i's info entries; ``scale`` (B,): what action 1
    means in each row's episode (it depends on the speed).
    """

    def __init__(self, cfg: EnvConfig, kb: KernelBatch, base_spec: RunSpec) -> None:
        b = kb.size
        self.cfg = cfg
        self.plan = cfg.draw_plan
        self.kb = kb
        self.base_spec = base_spec
        self._template_p = kb.P[0].copy()
        self._template_w = kb.W[0].copy()
        self._template_tn = float(kb.T_nominal[0])
        self._scale_cache: dict[float, float] = {}
        self._base_scale = self.scale_for(cfg.base_speed_kmh)
        self.scale = np.full(b, self._base_scale)
        self.rngs: list[np.random.Generator | None] = [None] * b
        self.pinned: list[dict[str, float]] = [{} for _ in range(b)]
        base = EpisodeParams(cfg.steering.freeplay_rad, cfg.steering.friction_nm,
                             float(cfg.steering.friction_static_nm), cfg.base_speed_kmh)
        self.values = np.tile(base.as_tuple(), (b, 1))
        self.info = [base.as_dict()] * b

    def scale_for(self, speed_kmh: float) -> float:
        """What action 1 means at ``speed_kmh`` (``EnvConfig.action_scale``, cached)."""
        v = self._scale_cache.get(speed_kmh)
        if v is None:
            v = self._scale_cache[speed_kmh] = self.cfg.action_scale(speed_kmh)
        return v

    # --- drawing -------------------------------------------------------------------------------
    def draw(self, rows: list[int], options: Sequence[Mapping[str, Any] | None] | None
             ) -> NDArray[np.float64] | list[list[float]]:
        """The next episode's values of each row in ``rows``, drawn from its generator with
        ``options[i]`` (given per row of the batch) and its pinned values applied. A bad option
        in any row leaves every generator as it was (no draw is consumed): only options (given
        or pinned) can be bad, and saving a state costs a microsecond."""
        for i in rows:
            if self.rngs[i] is None:
                raise RuntimeError(f"row {i} has no random generator; seed it first")
        checked = options is not None or any(self.pinned[i] for i in rows)
        if not checked and len(rows) > FEW_ROWS:  # the vector env's autoreset: vectorised
            return draw_episodes([self.rngs[i] for i in rows], self.plan)
        saved = [self.rngs[i].bit_generator.state for i in rows] if checked else []
        vals = []
        try:
            for i in rows:
                opts = None if options is None else options[i]
                if self.pinned[i]:
                    opts = {**self.pinned[i], **{k: v for k, v in (opts or {}).items()
                                                 if v is not None}}
                vals.append(draw_values(self.rngs[i], self.plan, opts))
        except (ValueError, TypeError):
            for i, st in zip(rows, saved, strict=checked):
                self.rngs[i].bit_generator.state = st
            raise
        return vals

    # --- into the kernel rows ------------------------------------------------------------------
    def apply(self, idx: NDArray[np.int64],
              vals: NDArray[np.float64] | Sequence[Sequence[float]]) -> None:
        """Rows ``idx``'s episodes: ``vals`` (len(idx), ``len(PARAM_NAMES)``) their parameter
        values (an array, or a row of floats per episode); the kernel parameters and action
        scales take effect at the rows' next reset.

        Rows at the base spec's speed: the base parameter row with the freeplay and friction
        columns replaced (the fast path, vectorised over rows; a test checks it equals
        ``pack_params``). Another speed: ``KernelBatch.set_spec`` with a full RunSpec (speed
        changes T, w3, the time limit and V). The fast path leaves ``kb.specs[i]`` at the base
        spec; the episode's full spec is ``spec_for(episode_params(i))``.
        """
        kb = self.kb
        base_speed = self.base_spec.speed_kmh
        if len(idx) <= FEW_ROWS:  # basic indexing is faster
            rows_vals = vals.tolist() if isinstance(vals, np.ndarray) else vals
            for i, v in zip(idx.tolist(), rows_vals, strict=True):
                if v[_SPEED] == base_speed:
                    p = kb.P[i]
                    p[:] = self._template_p
                    for j, col in FAST_COLUMNS:
                        p[col] = v[j]
                    kb.W[i] = self._template_w
                    kb.T_nominal[i] = self._template_tn
                    self.scale[i] = self._base_scale
                else:
                    self._set_row_spec(i, v)
                self.values[i] = v
                self.info[i] = dict(zip(PARAM_NAMES, v, strict=True))
            return
        vals = np.asarray(vals, dtype=np.float64)
        rows_vals = vals.tolist()
        fast = vals[:, _SPEED] == base_speed
        rows = idx[fast]
        if rows.size:
            kb.P[rows] = self._template_p
            for j, col in FAST_COLUMNS:
                kb.P[rows, col] = vals[fast, j]
            kb.W[rows] = self._template_w
            kb.T_nominal[rows] = self._template_tn
            self.scale[rows] = self._base_scale
        for k in np.flatnonzero(~fast).tolist():
            self._set_row_spec(int(idx[k]), rows_vals[k])
        self.values[idx] = vals
        for i, v in zip(idx.tolist(), rows_vals, strict=True):
            self.info[i] = dict(zip(PARAM_NAMES, v, strict=True))

    def _set_row_spec(self, i: int, vals: list[float]) -> None:
        """Row i's kernel parameters and action scale from a full RunSpec (the slow path)."""
        ep = EpisodeParams(*vals)
        self.kb.set_spec(i, self.spec_for(ep))
        self.scale[i] = self.scale_for(ep.speed_kmh)

    def episode_params(self, i: int) -> EpisodeParams:
        """Row i's current episode parameters."""
        return EpisodeParams(**self.info[i])

    def spec_for(self, ep: EpisodeParams) -> RunSpec:
        """The full RunSpec of an episode (for ``simulate`` comparisons and the slow path)."""
        steering = self.base_spec.steering.replace(
            freeplay_rad=ep.freeplay_rad,
            friction_nm=ep.friction_nm,
            friction_static_nm=ep.friction_static_nm,
        )
        return replace(self.base_spec, steering=steering, speed_kmh=ep.speed_kmh)

    def packed_params(self, i: int) -> NDArray[np.float64]:
        """What ``pack_params`` gives for row i's episode (reference for the fast path)."""
        return pack_params(self.spec_for(self.episode_params(i)))

    # --- pinning -------------------------------------------------------------------------------
    def pin(self, rows: Mapping[int, Mapping[str, Any]], owner: str) -> None:
        """Pin episode parameters (``EPISODE_PARAMS`` names; None unpins) per row, ``rows`` =
        {row: parameters}, for every later episode from each row's next reset on; every row's
        values are checked before any is applied (a ValueError names the bad one)."""
        checked = {i: check_params(p, owner) for i, p in rows.items()}
        for i, values in checked.items():
            for k, v in values.items():
                if v is None:
                    self.pinned[i].pop(k, None)
                else:
                    self.pinned[i][k] = v


__all__ = ["FEW_ROWS", "EpisodeRows"]
