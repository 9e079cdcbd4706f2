"""Top-down rendering of a lane-change run with pygame and highway-env's graphics classes.

Imported lazily (by the envs' ``render()`` and by ``steer-env render``): importing it pulls in
pygame and highway-env, which ``import steer_env`` must not.

Screen convention. The track frame has X along the track and Y to the left (metres, yaw
counter-clockwise). highway-env's :class:`~highway_env.road.graphics.WorldSurface` maps a
world point ``(x, y)`` to the pixel ``(scale * (x - x0), scale * (y - y0))`` with pixel rows
growing downwards, so this module hands it ``(X, -Y)``: the car drives to the right, its left
is up on screen, and a positive yaw or steer angle turns it counter-clockwise on screen, as on
a map.

What comes from highway-env: the world-to-pixel transform and camera (``WorldSurface``, whose
``handle_event`` zoom/pan keys L/O and K/M also work in the human window), the road (a
``RoadNetwork`` of ``StraightLane``s whose markings ``LaneGraphics`` draws) and the car
colours (``VehicleGraphics``). The car body, its wheels and the cones are drawn here with
pygame primitives in world coordinates:
``VehicleGraphics.display`` puts the wheels at the bumpers rather than at the axles
(``l_front_m``/``l_rear_m``) and snaps headings under 2 degrees to zero, which would hide the
small yaw angles of a lane change; cones are not rectangles.

What a frame shows beyond the car on the track: the front wheels at the steered angle phi,
drawn ``steer_exaggeration`` times larger (default 5x, stated in the HUD: phi is the steering-
wheel angle over the gear ratio, 18, so a few degrees); the front tyres and axle in amber while
the steered wheels are stuck (stick phase of the king-pin friction: phi_dot == 0.0 exactly),
black while they slip; the episode's freeplay and friction in the HUD's second line; and on a
boundary violation the contact (``deepest_contact``: a cone inside the body, else the body
point farthest beyond a bound's edge within the edge's x-range) as a red ring with its edge
drawn red.

Headless: ``render_mode="rgb_array"`` draws on an off-screen Surface and never opens a window
(no video driver needed); ``"human"`` opens a window at the first ``render`` call. On Linux
without a display (no ``$DISPLAY`` or ``$WAYLAND_DISPLAY``) and without ``$SDL_VIDEODRIVER``
it takes SDL's ``dummy`` driver, with one warning of its own, instead of letting SDL try
Wayland and print ``error: XDG_RUNTIME_DIR is invalid or not set in the environment``.
"""

from __future__ import annotations

import itertools
import math
import os
import sys
from typing import Any

import numpy as np
from numpy.typing import NDArray

from steer_env.params import VehicleParams
from steer_env.render.frames import (
    Contact,
    RenderFrame,
    deepest_contact,
)
from steer_env.tracks import LANE_WIDTH_M, Track

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import pygame  # after the variable that silences its banner
import pygame.gfxdraw
from highway_env.road.graphics import LaneGraphics, WorldSurface
from highway_env.road.lane import LineType, StraightLane
from highway_env.road.road import RoadNetwork
from highway_env.vehicle.graphics import VehicleGraphics


def _headless_video_driver() -> None:
    """Before a window opens: on Linux with no display and no ``$SDL_VIDEODRIVER``, SDL's
    ``dummy`` driver (no window; SDL would otherwise try Wayland and print an XDG error)."""
    if sys.platform.startswith("linux") and not any(
            os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")):
        os.environ["SDL_VIDEODRIVER"] = "dummy"
        from gymnasium import logger

        logger.warn("render_mode='human' without a display ($DISPLAY / $WAYLAND_DISPLAY unset): "
                    "no window, the frames are drawn off-screen (SDL_VIDEODRIVER=dummy); use "
                    "render_mode='rgb_array' to record them")


RENDER_MODES = ("rgb_array", "human")

GRASS = (96, 140, 72)
ASPHALT = (98, 100, 104)
CONE = (255, 120, 0)
CONE_DARK = (150, 60, 0)
KERB_RED = (200, 40, 40)
KERB_WHITE = (235, 235, 235)
TRAIL = (120, 200, 255)
TYRE = (25, 25, 25)
GLASS = (40, 55, 70)
HUD_BG = (0, 0, 0, 150)
HUD_TEXT = (255, 255, 255)
HUD_FAIL = (255, 110, 110)
STUCK = (255, 190, 0)
CONTACT = (230, 0, 30)

CONE_SPACING_M = 3.0
CONE_RADIUS_M = 0.16
KERB_DASH_M = 1.0
KERB_WIDTH_M = 0.25
TYRE_LENGTH_M = 0.66
TYRE_WIDTH_M = 0.24
CAMERA_X_FRACTION = 0.3
MAX_LOOKAHEAD_M = 40.0
MAX_TRAIL_POINTS = 5000
STEER_EXAGGERATION = 5.0


class LaneChangeRenderer:
    """Draws a track (road, lane markings, gate cones, road edges) and the car on it.

    The camera follows the car: it sits ``CAMERA_X_FRACTION`` of the width from the left edge,
    the road is centred vertically below the HUD line (the view shifts if the car leaves it),
    and the scale [px/m] is fixed per track so that from the end of one gate the start of the
    next one is in view (clamped to 4..40 px/m and to the road fitting the height). A light
    trail shows the CG path since the episode started (it restarts when ``t_s`` goes back).
    """

    def __init__(
        self,
        track: Track,
        vehicle: VehicleParams,
        render_mode: str,
        fps: int = 20,
        width_px: int = 900,
        height_px: int = 300,
        steer_exaggeration: float = STEER_EXAGGERATION,
    ) -> None:
        """``steer_exaggeration``: the front wheels are drawn at this many times phi (in
        [1, 20]; the HUD says so)."""
        if render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode = {render_mode!r} is not allowed: use {RENDER_MODES}")
        if not (isinstance(fps, int) and 1 <= fps <= 1000):
            raise ValueError(f"fps = {fps!r} is out of range: allowed integers [1, 1000]")
        for name, v in (("width_px", width_px), ("height_px", height_px)):
            if not (isinstance(v, int) and 64 <= v <= 8192):
                raise ValueError(f"{name} = {v!r} is out of range: allowed integers [64, 8192]")
        if not 1.0 <= steer_exaggeration <= 20.0:
            raise ValueError(f"steer_exaggeration = {steer_exaggeration!r} is out of range: "
                             "allowed [1, 20]")
        self.steer_exaggeration = float(steer_exaggeration)
        self.track = track
        self.vehicle = vehicle
        self.render_mode = render_mode
        self.fps = fps
        self.width_px = width_px
        self.height_px = height_px

        pygame.font.init()
        self._font = pygame.font.Font(None, max(14, height_px // 14))
        self._line_px = self._font.get_linesize()
        self._hud_px = 2 * self._line_px + 6  # two lines: the state, then the episode
        self._window: Any = None
        self._clock: Any = None
        self._trail: list[tuple[float, float]] = []
        self._last_t = -math.inf

        self._y_lo, self._y_hi, self._network = self._build_road()
        self._surface = WorldSurface((width_px, height_px), 0, pygame.Surface((width_px,
                                                                              height_px)))
        self._surface.scaling = self._choose_scale()
        self._surface.centering_position = [
            CAMERA_X_FRACTION,
            (self._hud_px + 0.5 * (height_px - self._hud_px)) / height_px,
        ]
        self._cones = self._cone_positions()

    # ------------------------------------------------------------------ set-up

    def _build_road(self) -> tuple[float, float, RoadNetwork]:
        """Lanes of 3.5 m, one centred on Y = 0, covering every segment; returns the road's
        right and left edges [m] and the highway-env network (in screen-world coordinates)."""
        y_min = min(s.y_right_m for s in self.track.segments)
        y_max = max(s.y_left_m for s in self.track.segments)
        half = 0.5 * LANE_WIDTH_M
        k_lo = math.floor((y_min + half) / LANE_WIDTH_M + 1e-9)
        k_hi = max(k_lo, math.ceil((y_max + half) / LANE_WIDTH_M - 1e-9) - 1)
        x0 = self.track.x_start_m - 100.0
        x1 = self.track.x_finish_m + 200.0
        net = RoadNetwork()
        for k in range(k_lo, k_hi + 1):
            yc = k * LANE_WIDTH_M
            # highway-env's side 0 is at negative lateral offset, i.e. smaller screen-world y,
            # i.e. larger track Y: the left side.
            left = LineType.CONTINUOUS_LINE if k == k_hi else LineType.STRIPED
            right = LineType.CONTINUOUS_LINE if k == k_lo else LineType.NONE
            lane = StraightLane([x0, -yc], [x1, -yc], width=LANE_WIDTH_M,
                                line_types=(left, right))
            net.add_lane("start", "finish", lane)
        return k_lo * LANE_WIDTH_M - half, k_hi * LANE_WIDTH_M + half, net

    def _choose_scale(self) -> float:
        """Pixels per metre: the largest gap between gates (plus half the car and a margin)
        fits ahead of the car; the whole road fits the height below the HUD."""
        gates = self.track.gates
        gap = max((b.x_start_m - a.x_end_m for a, b in itertools.pairwise(gates)), default=10.0)
        ahead_m = float(np.clip(gap, 10.0, MAX_LOOKAHEAD_M))
        ahead_m += 0.5 * self.vehicle.length_m + 3.0
        by_width = (1.0 - CAMERA_X_FRACTION) * self.width_px / ahead_m
        by_height = (self.height_px - self._hud_px) / (self._y_hi - self._y_lo + 1.5)
        return float(np.clip(min(by_width, by_height), 4.0, 40.0))

    def _cone_positions(self) -> list[tuple[float, float]]:
        """Cones along both sides of every gate, at most CONE_SPACING_M apart, ends included."""
        cones: list[tuple[float, float]] = []
        for g in self.track.gates:
            n = max(2, math.ceil((g.x_end_m - g.x_start_m) / CONE_SPACING_M) + 1)
            for x in np.linspace(g.x_start_m, g.x_end_m, n):
                cones.append((float(x), g.y_right_m))
                cones.append((float(x), g.y_left_m))
        return cones

    # ------------------------------------------------------------------ drawing helpers

    def _pix(self, x: float, y: float) -> tuple[int, int]:
        """Track (X, Y) [m] to a pixel of the world surface."""
        return self._surface.pos2pix(x, -y)

    def _polygon(self, points: list[tuple[float, float]], color: tuple[int, ...]) -> None:
        """A filled, anti-aliased polygon from track-frame points."""
        pix = [self._pix(x, y) for x, y in points]
        pygame.gfxdraw.filled_polygon(self._surface, pix, color)
        pygame.gfxdraw.aapolygon(self._surface, pix, color)

    def _box(self, cx: float, cy: float, heading: float, length: float, width: float
             ) -> list[tuple[float, float]]:
        """Corners of a length x width rectangle centred on (cx, cy) with the given heading,
        counter-clockwise from the front left."""
        c, s = math.cos(heading), math.sin(heading)
        hl, hw = 0.5 * length, 0.5 * width
        return [(cx + c * dx - s * dy, cy + s * dx + c * dy)
                for dx, dy in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))]

    def _draw_road(self) -> None:
        """Grass, the asphalt between the road's edges, and each lane's markings.

        The markings come from ``LaneGraphics``' line methods, given the stripes that cover
        the view: ``LaneGraphics.display`` picks its stripe range around the view's top-left
        corner, which on a wide, low view like this one falls short of the right edge.
        """
        surf = self._surface
        surf.fill(GRASS)
        x0 = surf.origin[0] - 1.0
        x1 = surf.origin[0] + self.width_px / surf.scaling + 1.0
        self._polygon([(x0, self._y_lo), (x1, self._y_lo), (x1, self._y_hi), (x0, self._y_hi)],
                      ASPHALT)
        spacing = LaneGraphics.STRIPE_SPACING
        count = math.ceil((x1 - x0) / spacing) + 3
        for lane in self._network.lanes_list():
            s_view, _ = lane.local_coordinates(np.array([x0, 0.0]))
            s0 = (math.floor(s_view / spacing) - 1) * spacing
            for side in (0, 1):
                kind = lane.line_types[side]
                if kind == LineType.STRIPED:
                    LaneGraphics.striped_line(lane, surf, count, s0, side)
                elif kind == LineType.CONTINUOUS:
                    LaneGraphics.continuous_curve(lane, surf, count, s0, side)
                elif kind == LineType.CONTINUOUS_LINE:
                    LaneGraphics.continuous_line(lane, surf, count, s0, side)

    def _draw_road_edges(self) -> None:
        """Non-gate segments: red-and-white kerbs along their right and left bounds."""
        width = max(2, self._surface.pix(KERB_WIDTH_M))
        for seg in self.track.segments:
            if seg.is_gate:
                continue
            n = max(1, math.ceil((seg.x_end_m - seg.x_start_m) / KERB_DASH_M))
            xs = np.linspace(seg.x_start_m, seg.x_end_m, n + 1)
            for y in (seg.y_right_m, seg.y_left_m):
                for i in range(n):
                    if not (self._visible(xs[i]) or self._visible(xs[i + 1])):
                        continue
                    color = KERB_RED if i % 2 == 0 else KERB_WHITE
                    pygame.draw.line(self._surface, color, self._pix(xs[i], y),
                                     self._pix(xs[i + 1], y), width)

    def _visible(self, x: float) -> bool:
        px = self._surface.pix(x - self._surface.origin[0])
        return -50 <= px <= self.width_px + 50

    def _draw_cones(self) -> None:
        r = max(3, self._surface.pix(CONE_RADIUS_M))
        for x, y in self._cones:
            if not self._visible(x):
                continue
            px, py = self._pix(x, y)
            pygame.gfxdraw.filled_circle(self._surface, px, py, r, CONE)
            pygame.gfxdraw.aacircle(self._surface, px, py, r, CONE_DARK)
            if r >= 4:
                pygame.gfxdraw.filled_circle(self._surface, px, py, max(1, r // 3), KERB_WHITE)

    def _draw_trail(self) -> None:
        if len(self._trail) >= 2:
            pts = [self._pix(x, y) for x, y in self._trail]
            pygame.draw.lines(self._surface, TRAIL, False, pts, 2)

    def _draw_car(self, f: RenderFrame) -> None:
        v = self.vehicle
        yaw = f.yaw_rad
        c, s = math.cos(yaw), math.sin(yaw)

        def at(dx: float, dy: float) -> tuple[float, float]:
            """A point of the body frame (dx forward, dy left of the CG) in the track frame."""
            return f.x_m + c * dx - s * dy, f.y_m + s * dx + c * dy

        color = VehicleGraphics.RED if f.failure else VehicleGraphics.EGO_COLOR
        self._polygon(self._box(f.x_m, f.y_m, yaw, v.length_m, v.width_m),
                      VehicleGraphics.darken(color, 0.55))
        self._polygon(self._box(f.x_m, f.y_m, yaw, v.length_m - 0.12, v.width_m - 0.12), color)
        # windscreen and rear window, from the front of the body backwards
        front = 0.5 * v.length_m
        hw = 0.5 * v.width_m
        self._polygon([at(front - 1.55, hw - 0.22), at(front - 2.15, hw - 0.15),
                       at(front - 2.15, -hw + 0.15), at(front - 1.55, -hw + 0.22)], GLASS)
        self._polygon([at(-front + 0.45, hw - 0.25), at(-front + 0.8, hw - 0.18),
                       at(-front + 0.8, -hw + 0.18), at(-front + 0.45, -hw + 0.25)], GLASS)
        light = VehicleGraphics.lighten(color)
        for side in (1.0, -1.0):
            lx, ly = at(front - 0.08, side * (hw - 0.3))
            self._polygon(self._box(lx, ly, yaw, 0.14, 0.4), light)
        # wheels: rear ones along the body, front ones steered by phi (exaggerated), amber
        # with their axle while stuck
        track_half = hw - 0.12
        front_color = STUCK if f.stuck else TYRE
        if f.stuck:
            pygame.draw.line(self._surface, STUCK, self._pix(*at(v.l_front_m, track_half)),
                             self._pix(*at(v.l_front_m, -track_half)),
                             max(2, self._surface.pix(0.12)))
        for dx, steer, tyre in ((-v.l_rear_m, 0.0, TYRE),
                                (v.l_front_m, self.steer_exaggeration * f.phi_rad, front_color)):
            for side in (1.0, -1.0):
                wx, wy = at(dx, side * track_half)
                self._polygon(self._box(wx, wy, yaw + steer, TYRE_LENGTH_M, TYRE_WIDTH_M), tyre)

    def body(self, f: RenderFrame) -> list[tuple[float, float]]:
        """The body rectangle's corners [m] (track frame, counter-clockwise)."""
        return self._box(f.x_m, f.y_m, f.yaw_rad, self.vehicle.length_m, self.vehicle.width_m)

    def contact(self, f: RenderFrame) -> Contact | None:
        """The deepest contact to highlight: on a boundary failure or while d < 0 (a violation
        that does not end the episode), else None."""
        if f.failure != "boundary" and not f.d_m < 0.0:
            return None
        return deepest_contact(self.track, self.body(f))

    def _draw_contact(self, c: Contact) -> None:
        """The offending edge in red, a red ring round the contact point."""
        pygame.draw.line(self._surface, CONTACT, self._pix(*c.edge[0]), self._pix(*c.edge[1]),
                         max(3, self._surface.pix(0.15)))
        for end in c.edge:
            px, py = self._pix(*end)
            pygame.draw.circle(self._surface, CONTACT, (px, py), max(4, self._surface.pix(0.3)))
        px, py = self._pix(*c.point)
        r = max(7, self._surface.pix(0.6))
        pygame.draw.circle(self._surface, CONTACT, (px, py), r, max(2, r // 4))

    def _hud_text(self, f: RenderFrame) -> str:
        jw = "-" if math.isnan(f.jw_so_far) else f"{f.jw_so_far:.4f}"
        d = f"{f.d_m:+.2f} m" if math.isfinite(f.d_m) else "-"
        return (f"t {f.t_s:5.2f} s   v {f.speed_kmh:5.1f} km/h   Jw {jw}   d {d}   "
                f"a_y {f.a_y_mps2:+5.2f} m/s^2   psi {math.degrees(f.psi_rad):+6.1f} deg   "
                f"phi {math.degrees(f.phi_rad):+5.2f} deg   {f.failure or 'ok'}")

    def _episode_text(self, f: RenderFrame, contact: Contact | None) -> str:
        """The HUD's second line: the episode's steering parameters, the stick / slip state,
        the wheel drawing scale and, on a violation, the contact."""
        fp = "-" if math.isnan(f.freeplay_rad) else f"{f.freeplay_rad:.3f} rad"
        fr = "-" if math.isnan(f.friction_nm) else f"{f.friction_nm:.2f} Nm"
        wheels = {None: "-", True: "STUCK", False: "slipping"}[f.stuck]
        text = (f"freeplay {fp}  friction {fr}  wheels {wheels} (drawn at "
                f"{self.steer_exaggeration:g}x phi)")
        if contact is not None:
            cm = 100 * contact.depth_m
            kind = "gate" if contact.is_gate else "road"
            text += f"  contact X {contact.point[0]:.1f} m: " + (
                f"{'cone' if contact.is_gate else 'road edge end'} {cm:.1f} cm inside the body"
                if contact.cone_inside else f"body {cm:.1f} cm past the {kind} edge")
        return text

    def _draw_steering_wheel(self, f: RenderFrame) -> None:
        """A steering-wheel gauge in the bottom-right corner, turned by psi (counter-clockwise
        for a positive, leftward, angle), with a mark at its top."""
        r = max(10, self.height_px // 9)
        cx, cy = self.width_px - r - 10, self.height_px - r - 10
        a = f.psi_rad

        def rim(theta: float, rad: float) -> tuple[int, int]:
            # theta from the wheel's top, counter-clockwise on screen
            return (round(cx - rad * math.sin(theta + a)), round(cy - rad * math.cos(theta + a)))

        back = pygame.Surface((2 * r + 8, 2 * r + 8), pygame.SRCALPHA)
        pygame.draw.circle(back, HUD_BG, (r + 4, r + 4), r + 4)
        self._surface.blit(back, (cx - r - 4, cy - r - 4))
        pygame.draw.circle(self._surface, HUD_TEXT, (cx, cy), r, max(2, r // 6))
        for theta in (0.5 * math.pi, -0.5 * math.pi, math.pi):
            pygame.draw.line(self._surface, HUD_TEXT, (cx, cy), rim(theta, r), max(2, r // 8))
        pygame.draw.circle(self._surface, CONE, rim(0.0, r - max(1, r // 12)), max(2, r // 6))

    def _draw_hud(self, f: RenderFrame, contact: Contact | None) -> None:
        bar = pygame.Surface((self.width_px, self._hud_px), pygame.SRCALPHA)
        bar.fill(HUD_BG)
        self._surface.blit(bar, (0, 0))
        text = self._font.render(self._hud_text(f), True, HUD_FAIL if f.failure else HUD_TEXT)
        self._surface.blit(text, (6, 3))
        second = self._episode_text(f, contact)
        color = HUD_FAIL if contact is not None else STUCK if f.stuck else HUD_TEXT
        self._surface.blit(self._font.render(second, True, color), (6, 3 + self._line_px))

    # ------------------------------------------------------------------ public API

    def draw(self, frame: RenderFrame) -> pygame.Surface:
        """Draw ``frame`` on the off-screen world surface and return that surface."""
        if frame.t_s < self._last_t:
            self._trail.clear()
        self._last_t = frame.t_s
        self._trail.append((frame.x_m, frame.y_m))
        if len(self._trail) > MAX_TRAIL_POINTS:
            del self._trail[: len(self._trail) - MAX_TRAIL_POINTS]

        surf = self._surface
        visible_half_m = 0.5 * (self.height_px - self._hud_px) / surf.scaling
        y_cam = 0.5 * (self._y_lo + self._y_hi)
        slack = max(0.0, visible_half_m - 0.5 * self.vehicle.width_m - 1.0)
        y_cam = float(np.clip(y_cam, frame.y_m - slack, frame.y_m + slack))
        surf.move_display_window_to(np.array([frame.x_m, -y_cam]))

        self._draw_road()
        self._draw_road_edges()
        self._draw_cones()
        self._draw_trail()
        self._draw_car(frame)
        contact = self.contact(frame)
        if contact is not None:
            self._draw_contact(contact)
        self._draw_steering_wheel(frame)
        self._draw_hud(frame, contact)
        return surf

    def render(self, frame: RenderFrame) -> NDArray[np.uint8] | None:
        """``"rgb_array"``: the frame as an (H, W, 3) uint8 array. ``"human"``: show it in a
        window (opened on the first call), keep the window responsive and wait to hold
        ``fps``; returns None."""
        surf = self.draw(frame)
        if self.render_mode == "rgb_array":
            return np.ascontiguousarray(
                np.transpose(pygame.surfarray.array3d(surf), (1, 0, 2)), dtype=np.uint8
            )
        if self._window is None:
            _headless_video_driver()
            pygame.display.init()
            self._window = pygame.display.set_mode((self.width_px, self.height_px))
            pygame.display.set_caption(f"steer-env: {self.track.name}")
            self._clock = pygame.time.Clock()
        for event in pygame.event.get():
            surf.handle_event(event)
        self._window.blit(surf, (0, 0))
        pygame.display.flip()
        self._clock.tick(self.fps)
        return None

    def close(self) -> None:
        """Close the window if one is open (fonts stay initialised for other renderers)."""
        if self._window is not None:
            pygame.display.quit()
            self._window = None
            self._clock = None
