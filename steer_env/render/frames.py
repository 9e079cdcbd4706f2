"""What a picture of a run shows, without pygame: ``RenderFrame`` (one instant of a run, from
an env's batch or a ``SimResult``) and ``deepest_contact`` (the body point or cone to
highlight on a violation). ``steer_env.render.topdown`` draws them; ``experiments.compare`` uses the
contact for its plots.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from steer_env.tracks import Segment, Track

if TYPE_CHECKING:
    from steer_env.simulate import SimResult


@dataclass(frozen=True)
class RenderFrame:
    """The state one frame shows (track frame: X along the track, Y left; SI units).

    ``x_m, y_m``: CG; ``yaw_rad``: heading; ``phi_rad``: steered-wheel angle relative to the
    body; ``psi_rad``: steering-wheel angle; ``t_s``: time; ``jw_so_far``: the running
    criterion (nan if unknown); ``d_m``: boundary distance (inf where no bound or cone is
    within 1 m); ``a_y_mps2``: lateral acceleration; ``failure``: None or the failure's name;
    ``phi_dot_rad_s``: steered-wheel rate (exactly 0.0 while the wheels are stuck; nan:
    unknown, no stick marker); ``freeplay_rad`` (steering-wheel rad) and ``friction_nm``
    (kinetic king-pin friction): the episode's, nan if unknown.
    """

    x_m: float
    y_m: float
    yaw_rad: float
    phi_rad: float
    psi_rad: float
    t_s: float
    speed_kmh: float
    jw_so_far: float
    d_m: float
    a_y_mps2: float
    failure: str | None
    phi_dot_rad_s: float = math.nan
    freeplay_rad: float = math.nan
    friction_nm: float = math.nan

    @property
    def stuck(self) -> bool | None:
        """True in the stick phase (phi_dot == 0.0 exactly), False slipping, None unknown."""
        return None if math.isnan(self.phi_dot_rad_s) else self.phi_dot_rad_s == 0.0


@dataclass(frozen=True)
class Contact:
    """The deepest contact of a body with a track's bounds (track frame, m).

    ``point``: a body point beyond an edge line (``cone_inside`` False) or an edge's end point
    (a cone, on gates) inside the body (True); ``edge``: the edge segment's end points;
    ``depth_m``: how far beyond the edge / inside the body (> 0 is a violation; negative: the
    nearest approach); ``is_gate``: the edge is a gate's (else a road edge).
    """

    point: tuple[float, float]
    edge: tuple[tuple[float, float], tuple[float, float]]
    depth_m: float
    cone_inside: bool
    is_gate: bool


def _clip_x(poly: list[tuple[float, float]], x0: float, x1: float) -> list[tuple[float, float]]:
    """The part of a convex polygon with x0 <= x <= x1 (Sutherland-Hodgman, two planes)."""
    for sign, xc in ((1.0, x0), (-1.0, x1)):
        out: list[tuple[float, float]] = []
        for a, b in zip(poly, poly[1:] + poly[:1], strict=True):
            ina, inb = sign * (a[0] - xc) >= 0.0, sign * (b[0] - xc) >= 0.0
            if ina:
                out.append(a)
            if ina != inb:
                u = (xc - a[0]) / (b[0] - a[0])
                out.append((xc, a[1] + u * (b[1] - a[1])))
        poly = out
        if not poly:
            break
    return poly


def _depth_inside(poly: list[tuple[float, float]], p: tuple[float, float]) -> float:
    """Signed depth [m] of ``p`` inside a convex counter-clockwise polygon: the smallest
    distance to its side lines, negative outside."""
    depth = math.inf
    for a, b in zip(poly, poly[1:] + poly[:1], strict=True):
        ex, ey = b[0] - a[0], b[1] - a[1]
        depth = min(depth, (ex * (p[1] - a[1]) - ey * (p[0] - a[0])) / math.hypot(ex, ey))
    return depth


def _edges(track: Track) -> Iterator[tuple[Segment, tuple[tuple[float, float],
                                                          tuple[float, float]], float]]:
    """Every segment's right and left edge: (segment, end points, +1 where beyond is +Y)."""
    for seg in track.segments:
        for y_edge, beyond in ((seg.y_right_m, -1.0), (seg.y_left_m, 1.0)):
            yield seg, ((seg.x_start_m, y_edge), (seg.x_end_m, y_edge)), beyond


def deepest_contact(track: Track, body: list[tuple[float, float]]) -> Contact | None:
    """The contact of the body polygon ``body`` (convex, counter-clockwise, track frame [m])
    with the track's bounds to show: the deepest cone (an edge's end point) inside the body if
    there is one (the object hit, though the body side over it is as far past the edge line),
    else the body point deepest beyond an edge line within that edge's x-range (negative
    depth: the nearest approach). None for a track without segments. Presentation only: the
    kernel decides what is a violation."""
    cones = [Contact(end, edge, _depth_inside(body, end), True, seg.is_gate)
             for seg, edge, _ in _edges(track) for end in edge]
    points = [Contact(pt, edge, beyond * (pt[1] - edge[0][1]), False, seg.is_gate)
              for seg, edge, beyond in _edges(track)
              for pt in _clip_x(body, edge[0][0], edge[1][0])]
    hit = max(cones, key=lambda c: c.depth_m, default=None)
    if hit is not None and hit.depth_m > 0.0:
        return hit
    return max(points, key=lambda c: c.depth_m, default=hit)


def frames_from_result(result: SimResult, fps: int = 20) -> Iterator[RenderFrame]:
    """RenderFrames every 1/fps s along a ``simulate`` result (Jw only at the last frame,
    the failure from its time on)."""
    t = result.t
    if len(t) == 0:
        return
    step = 1.0 / fps
    times = np.arange(t[0], t[-1] + 1e-12, step)
    idx = np.unique(np.clip(np.searchsorted(t, times), 0, len(t) - 1))
    if idx[-1] != len(t) - 1:
        idx = np.append(idx, len(t) - 1)
    speed = float(result.spec.speed_kmh)
    for n, i in enumerate(idx):
        last = n == len(idx) - 1
        failed = result.failure is not None and t[i] >= result.failure_time_s
        yield RenderFrame(
            x_m=float(result.x[i]), y_m=float(result.y[i]), yaw_rad=float(result.yaw[i]),
            phi_rad=float(result.phi[i]), psi_rad=float(result.psi[i]), t_s=float(t[i]),
            speed_kmh=speed, jw_so_far=float(result.jw) if last else math.nan,
            d_m=float(result.d[i]), a_y_mps2=float(result.a_y[i]),
            failure=result.failure if failed else None, phi_dot_rad_s=float(result.phi_dot[i]),
            freeplay_rad=result.spec.steering.freeplay_rad,
            friction_nm=result.spec.steering.friction_nm,
        )


def frame_from_core(batch: Any, i: int = 0) -> RenderFrame:
    """Row ``i`` of an env's batch (``env.unwrapped.batch``) as a RenderFrame, with the
    steered-wheel rate and the episode's freeplay and friction."""
    return RenderFrame(**batch.render_frame_args(i))
