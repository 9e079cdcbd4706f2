"""What a benchmark grid is (``GridSpec``) and the command-line syntax of an axis.

A grid: the track, the freeplay x friction (x speed x static/kinetic ratio) axes and the seeds;
``parse_axis``: numbers or ``start:stop:num`` ranges.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from steer_env.quantities import FREEPLAY, FRICTION, SPEED, STATIC_RATIO_LIMITS, Cell
from steer_env.tracks import DEFAULT_SPEED_KMH, track_key

MAX_AXIS_POINTS = 1001
STATIC_RATIO_FLAG = "--static-ratio"


def parse_axis(option: str, tokens: Sequence[str | float], lo: float, hi: float) -> tuple[float,
                                                                                          ...]:
    """Values of one grid axis from command-line tokens: numbers, or ``start:stop:num`` ranges
    (``num`` points from start to stop inclusive, like ``numpy.linspace``), in any mix.

    Raises ValueError naming ``option`` when the axis is empty, a token is not a number or not
    finite, a range is reversed or has ``num < 1``, a value lies outside [lo, hi], or the
    values are not strictly increasing."""
    toks = list(tokens)
    if not toks:
        raise ValueError(f"{option}: no values given (allowed: numbers in [{lo}, {hi}] or "
                         "start:stop:num ranges)")
    vals: list[float] = []
    for tok in toks:
        text = str(tok).strip()
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError(f"{option}: range {text!r} must be start:stop:num")
            start, stop = (_number(option, p) for p in parts[:2])
            try:
                num = int(parts[2])
            except ValueError:
                raise ValueError(f"{option}: range {text!r}: num must be an integer >= 1") \
                    from None
            if num < 1 or num > MAX_AXIS_POINTS:
                raise ValueError(f"{option}: range {text!r}: num = {num} is out of range: "
                                 f"allowed [1, {MAX_AXIS_POINTS}]")
            if stop < start:
                raise ValueError(f"{option}: range {text!r} is reversed (stop < start)")
            if num == 1 and stop != start:
                raise ValueError(f"{option}: range {text!r} has one point but start != stop")
            vals += [float(v) for v in np.linspace(start, stop, num)]
        else:
            vals.append(_number(option, text))
    for v in vals:
        if v < lo or v > hi:
            raise ValueError(f"{option} = {v:g} is out of range: allowed [{lo}, {hi}]")
    if any(b <= a for a, b in itertools.pairwise(vals)):
        raise ValueError(f"{option} = {[float(f'{v:.6g}') for v in vals]}: values must be "
                         "strictly increasing (no repeats, not reversed)")
    if len(vals) > MAX_AXIS_POINTS:
        raise ValueError(f"{option}: {len(vals)} values; allowed at most {MAX_AXIS_POINTS}")
    return tuple(round(v, 12) for v in vals)


def friction_limits(static_ratios: Sequence[float]) -> tuple[float, float]:
    """The kinetic friction values [Nm] a grid with these static / kinetic ratios allows: its
    static friction must stay within the model's limit."""
    return FRICTION.limits[0], FRICTION.limits[1] / max(static_ratios)


def _number(option: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ValueError(f"{option}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{option}: {text!r} is not a finite number")
    return v


@dataclass(frozen=True)
class GridSpec:
    """A benchmark grid on one track.

    Attributes:
        track: ``"iso3888-2"``, ``"iso3888-1"`` or ``"overtaking"``.
        freeplay_rad: freeplay values e0 [steering-wheel rad], strictly increasing, in [0, 0.5].
        friction_nm: kinetic king-pin friction values M_T0K [Nm], strictly increasing, >= 0,
            with ``max(static_ratio) * max(friction_nm) <= 500``.
        speed_kmh: speeds [km/h] (None: the track's default speed).
        static_ratio: static / kinetic friction ratios (>= 1; 1 = the paper's grid).
        seeds: episode seeds (non-negative, distinct); a deterministic controller runs the
            first only.
    """

    track: str = "overtaking"
    freeplay_rad: tuple[float, ...] = FREEPLAY.paper_grid
    friction_nm: tuple[float, ...] = FRICTION.paper_grid
    speed_kmh: tuple[float, ...] | None = None
    static_ratio: tuple[float, ...] = (1.0,)
    seeds: tuple[int, ...] = (0,)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        key = track_key(self.track, owner="--track")
        set_(self, "track", key)
        ratio = parse_axis(STATIC_RATIO_FLAG, list(self.static_ratio), *STATIC_RATIO_LIMITS)
        set_(self, "static_ratio", ratio)
        set_(self, "freeplay_rad", parse_axis(FREEPLAY.flag, list(self.freeplay_rad),
                                              *FREEPLAY.limits))
        set_(self, "friction_nm", parse_axis(FRICTION.flag, list(self.friction_nm),
                                             *friction_limits(ratio)))
        speeds = (DEFAULT_SPEED_KMH[key],) if self.speed_kmh is None else self.speed_kmh
        set_(self, "speed_kmh", parse_axis(SPEED.flag, list(speeds), *SPEED.limits))
        seeds = tuple(self.seeds)
        if not seeds:
            raise ValueError("--seeds: no seeds given (allowed: distinct integers >= 0)")
        for s in seeds:
            if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
                raise ValueError(f"--seeds: {s!r} is not allowed: use integers >= 0")
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"--seeds = {list(seeds)}: seeds must be distinct")
        set_(self, "seeds", tuple(int(s) for s in seeds))

    @property
    def cells(self) -> list[Cell]:
        """Every cell (speed_kmh, static_ratio, freeplay_rad, friction_nm), in that order."""
        return [Cell(*c) for c in itertools.product(self.speed_kmh, self.static_ratio,
                                                     self.freeplay_rad, self.friction_nm)]

    def as_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}



__all__ = ["MAX_AXIS_POINTS", "STATIC_RATIO_FLAG", "GridSpec", "friction_limits", "parse_axis"]
