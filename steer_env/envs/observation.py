"""The observation layout, described once: one spec per block (sensors, preview, privileged
state, context) of ``ObsEntry`` (name, clip bounds, scale, the docstring table's text), from
which ``EnvConfig`` derives the names, bounds and scales and ``observation_table`` the
``LaneChangeEnv`` docstring's table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from steer_env.quantities import EPISODE_PARAMS, FREEPLAY, FRICTION, FRICTION_STATIC, SPEED


@dataclass(frozen=True)
class ObsEntry:
    """One observation entry: its name, its (low, high) clip bounds in SI units (a name
    instead: a bound the configuration sets, see ``EnvConfig.observation_bounds``), its scale
    (SI units per unit of observation with ``observation_scaling``), and the docstring table's
    description and unit."""

    name: str
    bounds: tuple[float, float] | str
    scale: float
    label: str
    unit: str


SENSOR_SPEC: tuple[ObsEntry, ...] = (
    ObsEntry("psi_rad", "psi", 1.0, "steering-wheel angle psi", "rad"),
    ObsEntry("psi_dot_rad_s", "psi_dot", 5.0, "steering-wheel rate psi_dot", "rad/s"),
    ObsEntry("yaw_rate_rad_s", (-3.0, 3.0), 0.5, "yaw rate r", "rad/s"),
    ObsEntry("a_y_mps2", (-20.0, 20.0), 4.0, "lateral acceleration a_y", "m/s^2"),
    ObsEntry("heading_rad", (-0.5 * math.pi, 0.5 * math.pi), 0.25,
             "heading (yaw to the track's X axis)", "rad"),
    ObsEntry("y_m", (-20.0, 20.0), 3.5, "lateral position Y of the CG (track frame)", "m"),
    ObsEntry("speed_mps", (0.0, SPEED.limits[1] / 3.6), 25.0, "forward speed V", "m/s"),
    ObsEntry("progress", (0.0, 1.0), 1.0, "progress along the track (furthest, 0..1)", "-"),
)
# per preview distance s: the bounds in force at X + s, then (preview_features "bounds+gate")
# the next gate's; the name's {s} is the distance
PREVIEW_SPEC: tuple[ObsEntry, ...] = (
    ObsEntry("preview_{s}m_right_m", (-25.0, 25.0), 3.5, "preview: y_right - Y of the bounds",
             "m"),
    ObsEntry("preview_{s}m_left_m", (-25.0, 25.0), 3.5, "preview: y_left - Y of the bounds", "m"),
    ObsEntry("preview_{s}m_gate_right_m", (-25.0, 25.0), 3.5,
             "preview (F = 4): y_right - Y of the next gate", "m"),
    ObsEntry("preview_{s}m_gate_left_m", (-25.0, 25.0), 3.5,
             "preview (F = 4): y_left - Y of the next gate", "m"),
)
PRIVILEGED_SPEC: tuple[ObsEntry, ...] = (
    ObsEntry("phi_rad", (-1.0, 1.0), 0.05, "privileged: steered-wheel angle phi", "rad"),
    ObsEntry("phi_dot_rad_s", (-20.0, 20.0), 1.0, "privileged: phi_dot", "rad/s"),
    ObsEntry("v_y_mps", (-20.0, 20.0), 1.0, "privileged: lateral velocity v_y", "m/s"),
    ObsEntry("m_phi_nm", (-500.0, 500.0), 50.0, "privileged: aligning moment M_phi", "Nm"),
    ObsEntry("d_m", (-5.0, 10.0), 5.0, "privileged: boundary distance d (inf clipped)", "m"),
    *(ObsEntry(p.name, p.limits, p.obs_scale, f"privileged: {p.label}", p.unit)
      for p in (FREEPLAY, FRICTION, FRICTION_STATIC)),
    ObsEntry("stuck", (0.0, 1.0), 1.0, "privileged: stuck flag (phi_dot == 0 exactly)", "-"),
)
CONTEXT_SPEC: tuple[ObsEntry, ...] = tuple(
    ObsEntry(f"context_{p.name}", p.limits, p.obs_scale, f"context: {p.label}", p.unit)
    for p in EPISODE_PARAMS)
SENSOR_NAMES = tuple(e.name for e in SENSOR_SPEC)
PRIVILEGED_NAMES = tuple(e.name for e in PRIVILEGED_SPEC)
N_SENSOR = len(SENSOR_SPEC)
N_PRIVILEGED = len(PRIVILEGED_SPEC)
N_CONTEXT = len(CONTEXT_SPEC)  # the context block: every episode parameter, in table order


def _fmt_bound(v: float) -> str:
    return "π/2" if abs(abs(v) - 0.5 * math.pi) < 1e-12 else f"{abs(v):.3g}"


def observation_table() -> str:
    """The observation table of the ``LaneChangeEnv`` docstring, from the specs above (a test
    checks the docstring holds it)."""
    rows = ["| index | observation | unit | bounds | v1 scale |",
            "|-------|-------------|------|--------|----------|"]

    def bounds_text(e: ObsEntry) -> str:
        if isinstance(e.bounds, str):
            return "±psi_max" if e.bounds == "psi" else "see below"
        lo, hi = e.bounds
        if lo == -hi:
            return f"±{_fmt_bound(hi)}"
        return f"[{'-' if lo < 0 else ''}{_fmt_bound(lo)}, {_fmt_bound(hi)}]"

    blocks = (("{i}", SENSOR_SPEC), ("{i} + Fj", PREVIEW_SPEC), ("+{i}", PRIVILEGED_SPEC),
              ("+{i}", CONTEXT_SPEC))
    for index, spec in blocks:
        first = N_SENSOR if spec is PREVIEW_SPEC else 0
        for j, e in enumerate(spec):
            rows.append(f"| {index.format(i=first + j)} | {e.label} | {e.unit} | "
                        f"{bounds_text(e)} | {e.scale:g} |")
    return "\n".join(rows)
