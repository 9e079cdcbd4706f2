"""Tracks: gates and road edges of the ISO 3888 lane changes and of an overtaking manoeuvre.

X runs along the track, Y to the left, metres. A track is an ordered list of bounded segments
``(x_start_m, x_end_m, y_right_m, y_left_m, is_gate)``: gates (cones; they set the precision
term kappa = 1/d) and road edges (they only bound the car: leaving the road is a violation).
Between segments the car is unbounded. The car starts centred in the first gate, heading 0, its
rear at the gate's start.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from steer_env.params import check_range
from steer_env.quantities import SPEED

LANE_WIDTH_M = 3.5


@dataclass(frozen=True)
class Segment:
    """One bounded stretch of track [m]."""

    x_start_m: float
    x_end_m: float
    y_right_m: float
    y_left_m: float
    is_gate: bool = True

    def __post_init__(self) -> None:
        # a non-finite edge would reach the kernel as an infinite track length
        for name in ("x_start_m", "x_end_m", "y_right_m", "y_left_m"):
            object.__setattr__(self, name, check_range("Segment", name, getattr(self, name),
                                                       -1e6, 1e6))
        if not isinstance(self.is_gate, (bool, np.bool_)):
            raise TypeError(f"Segment.is_gate must be a bool, got {self.is_gate!r}")


@dataclass(frozen=True)
class Track:
    """An ordered list of segments; ``segments_array`` is the kernel's view of it."""

    name: str
    segments: tuple[Segment, ...]
    width_m: float
    default_speed_kmh: float

    def __post_init__(self) -> None:
        check_range(f"Track {self.name!r}", "width_m", self.width_m, 0.5, 3.0)
        check_range(f"Track {self.name!r}", "default_speed_kmh", self.default_speed_kmh,
                    *SPEED.limits)
        prev_end = -np.inf
        for i, s in enumerate(self.segments):
            if not isinstance(s, Segment):
                raise TypeError(f"track {self.name!r}: segments[{i}] must be a Segment, got "
                                f"{type(s).__name__}")
            if not (s.x_end_m > s.x_start_m >= prev_end and s.y_left_m > s.y_right_m):
                raise ValueError(f"track {self.name!r}: segments must be ordered and non-empty")
            prev_end = s.x_end_m
        if not self.segments or not self.segments[0].is_gate or not self.segments[-1].is_gate:
            raise ValueError(f"track {self.name!r} must start and end with a gate")

    @property
    def gates(self) -> tuple[Segment, ...]:
        return tuple(s for s in self.segments if s.is_gate)

    @property
    def x_start_m(self) -> float:
        return self.segments[0].x_start_m

    @property
    def x_finish_m(self) -> float:
        """End of the last gate: the run ends when the whole body is past it."""
        return self.segments[-1].x_end_m

    @property
    def start_y_m(self) -> float:
        g = self.segments[0]
        return 0.5 * (g.y_right_m + g.y_left_m)

    @property
    def length_m(self) -> float:
        """Distance from the start (rear at the first gate) until the rear leaves the last gate."""
        return self.x_finish_m - self.x_start_m

    def nominal_time_s(self, speed_kmh: float) -> float:
        """T of eq. (16): track length over speed [s]."""
        return self.length_m / (speed_kmh / 3.6)

    @property
    def segments_array(self) -> NDArray[np.float64]:
        """(n_segments, 5): x_start, x_end, y_right, y_left, is_gate (1.0 or 0.0)."""
        return np.array(
            [[s.x_start_m, s.x_end_m, s.y_right_m, s.y_left_m, float(s.is_gate)]
             for s in self.segments],
            dtype=np.float64,
        )

    def bounds_at(self, x_m: float) -> Segment | None:
        """The segment in force at ``x_m``, or None between segments."""
        for s in self.segments:
            if s.x_start_m <= x_m <= s.x_end_m:
                return s
        return None


def _check_width(width_m: float) -> float:
    return check_range("tracks", "width_m", width_m, 0.5, 3.0)


def iso3888_1(width_m: float = 1.8) -> Track:
    """ISO 3888-1 double lane change: sections 15/30/25/25/15/15 m.

    Widths 1.1w+0.25, -, 1.2w+0.25, -, 1.3w+0.25, 1.3w+0.25; section 3 is offset 3.5 m to the
    left (right edge to right edge); sections 5-6 share section 1's right edge.
    """
    w = _check_width(width_m)
    w1 = 1.1 * w + 0.25
    yr1 = -w1 / 2
    yr3 = yr1 + 3.5
    w3 = 1.2 * w + 0.25
    w5 = 1.3 * w + 0.25
    segs = (
        Segment(0.0, 15.0, yr1, yr1 + w1),
        Segment(45.0, 70.0, yr3, yr3 + w3),
        Segment(95.0, 110.0, yr1, yr1 + w5),
        Segment(110.0, 125.0, yr1, yr1 + w5),
    )
    return Track("iso3888-1", segs, w, default_speed_kmh=DEFAULT_SPEED_KMH["iso3888-1"])


def iso3888_2(width_m: float = 1.8) -> Track:
    """ISO 3888-2 obstacle avoidance: sections 12/13.5/11/12.5/12 m (61 m).

    Widths 1.1w+0.25, -, w+1, -, max(1.3w+0.25, 3.0); a 1 m gap between section 1's left edge
    and section 3's right edge; section 5 shares section 1's right edge.
    """
    w = _check_width(width_m)
    w1 = 1.1 * w + 0.25
    yr1 = -w1 / 2
    yl1 = yr1 + w1
    yr3 = yl1 + 1.0
    w5 = max(1.3 * w + 0.25, 3.0)
    segs = (
        Segment(0.0, 12.0, yr1, yl1),
        Segment(25.5, 36.5, yr3, yr3 + w + 1.0),
        Segment(49.0, 61.0, yr1, yr1 + w5),
    )
    return Track("iso3888-2", segs, w, default_speed_kmh=DEFAULT_SPEED_KMH["iso3888-2"])


def overtaking(
    corridor_m: float = 200.0,
    width_m: float = 1.8,
    lead_in_m: float = 30.0,
    transition_m: float = 80.0,
    exit_m: float = 30.0,
) -> Track:
    """Overtaking on a two-lane road (lanes 3.5 m): right-lane gate, transition, left-lane
    corridor of length ``corridor_m``, transition, right-lane gate. Road edges (not gates) bound
    the transitions. The right lane is centred on Y = 0.
    """
    w = _check_width(width_m)
    L = check_range("overtaking", "corridor_m", corridor_m, 10.0, 2000.0)
    a = check_range("overtaking", "lead_in_m", lead_in_m, 5.0, 500.0)
    tr = check_range("overtaking", "transition_m", transition_m, 10.0, 500.0)
    e = check_range("overtaking", "exit_m", exit_m, 5.0, 500.0)
    yr, ym, yl = -LANE_WIDTH_M / 2, LANE_WIDTH_M / 2, 1.5 * LANE_WIDTH_M
    x = [float(v) for v in np.cumsum([0.0, a, tr, L, tr, e])]
    segs = (
        Segment(x[0], x[1], yr, ym),
        Segment(x[1], x[2], yr, yl, is_gate=False),
        Segment(x[2], x[3], ym, yl),
        Segment(x[3], x[4], yr, yl, is_gate=False),
        Segment(x[4], x[5], yr, ym),
    )
    return Track("overtaking", segs, w, default_speed_kmh=DEFAULT_SPEED_KMH["overtaking"])


# Speeds at which a feasible run exists under a_y <= 4 m/s^2 for the default car (DESIGN.md 3);
# the optimiser results in results/paper record the check.
DEFAULT_SPEED_KMH: dict[str, float] = {"iso3888-1": 60.0, "iso3888-2": 40.0, "overtaking": 80.0}

# the tracks by name, in the order every sweep and table lists them
TRACKS: dict[str, Callable[..., Track]] = {
    "iso3888-2": iso3888_2,
    "iso3888-1": iso3888_1,
    "overtaking": overtaking,
}
TRACK_NAMES: tuple[str, ...] = tuple(TRACKS)


def track_key(track: object, owner: str = "track") -> str:
    """A track's name as ``TRACKS`` has it (case and ``_`` / ``-`` free: ``ISO3888_2`` is
    ``iso3888-2``); an unknown one is a ValueError naming ``owner`` and the allowed names."""
    key = str(track).lower().replace("_", "-")
    if key not in TRACKS:
        raise ValueError(f"{owner} = {track!r} is unknown: allowed {list(TRACK_NAMES)}")
    return key


def get_track(track: str | Track, width_m: float = 1.8) -> Track:
    """A Track from its name (``iso3888-2``, ``iso3888-1``, ``overtaking``) or itself."""
    if isinstance(track, Track):
        return track
    return TRACKS[track_key(track)](width_m=width_m)
