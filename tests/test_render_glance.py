"""Pictures read at a glance: steered wheels at (an exaggerated) phi, the stick marker, the
episode's freeplay and friction in the HUD, the violation's contact highlighted (geometry of
``deepest_contact``), ``render --compare`` and ``render --env-id`` naming the allowed ids."""

from __future__ import annotations

import math
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
pytest.importorskip("pygame")
pytest.importorskip("highway_env")

import steer_env  # noqa: F401  (registers the ids)
from experiments.cli import main
from steer_env.params import VehicleParams
from steer_env.render.frames import RenderFrame, deepest_contact, frame_from_core
from steer_env.render.topdown import CONTACT, STUCK, LaneChangeRenderer
from steer_env.tracks import Segment, Track, iso3888_2

# one gate from X = 10 to 20 m, edges at Y = -1 and +1 (a 2 m corridor)
GATE = Track("test", (Segment(10.0, 20.0, -1.0, 1.0),), width_m=1.8, default_speed_kmh=40.0)


def _body(cx: float, cy: float, length: float = 4.0, width: float = 1.8
          ) -> list[tuple[float, float]]:
    hl, hw = 0.5 * length, 0.5 * width
    return [(cx + hl, cy + hw), (cx - hl, cy + hw), (cx - hl, cy - hw), (cx + hl, cy - hw)]


def _frame(**changes: object) -> RenderFrame:
    f = RenderFrame(x_m=6.0, y_m=0.0, yaw_rad=0.0, phi_rad=0.0, psi_rad=0.0, t_s=0.5,
                    speed_kmh=40.0, jw_so_far=0.12, d_m=0.3, a_y_mps2=0.0, failure=None,
                    phi_dot_rad_s=0.3, freeplay_rad=0.05, friction_nm=4.05)
    return replace(f, **changes)


def _count(img: np.ndarray, color: tuple[int, int, int]) -> int:
    return int(np.all(img == np.array(color, dtype=np.uint8), axis=-1).sum())


def test_deepest_contact_body_beyond_an_edge_within_its_x_range():
    c = deepest_contact(GATE, _body(15.0, 0.3))  # left side at Y 1.2: 0.2 m past the edge
    assert c is not None and not c.cone_inside and c.is_gate
    assert c.depth_m == pytest.approx(0.2) and c.point[1] == pytest.approx(1.2)
    assert c.edge == ((10.0, 1.0), (20.0, 1.0))
    assert deepest_contact(GATE, _body(15.0, 0.0)).depth_m == pytest.approx(-0.1)
    # beyond the edge line but wholly before the gate's x-range: no contact
    assert deepest_contact(GATE, _body(7.0, 2.0)).depth_m < 0.0
    # partly in the range, wholly beyond the line (no cone inside): the clipped part counts
    c = deepest_contact(GATE, _body(9.0, 2.2))
    assert not c.cone_inside and c.point[0] >= 10.0 and c.depth_m == pytest.approx(2.1)


def test_deepest_contact_cone_inside_the_body():
    # a body over the gate's last left cone (20, 1): the cone is 0.4 m inside its left side
    # (as far as the body is past the edge line at X = 20): the cone is what was hit
    c = deepest_contact(GATE, _body(21.5, 0.5))
    assert c.cone_inside and c.point == (20.0, 1.0) and c.depth_m == pytest.approx(0.4)
    c = deepest_contact(GATE, _body(21.0, 1.0))
    assert c.cone_inside and c.point == (20.0, 1.0) and c.depth_m == pytest.approx(0.9)


def test_front_wheels_drawn_at_the_stated_exaggeration():
    vehicle = VehicleParams()
    pics = {}
    for k in (1.0, 5.0):
        r = LaneChangeRenderer(iso3888_2(), vehicle, "rgb_array", steer_exaggeration=k)
        hud = r._hud_px
        pics[k] = [r.render(_frame(phi_rad=phi))[hud:] for phi in (0.0, 0.06)]
        assert f"drawn at {k:g}x phi" in r._episode_text(_frame(), None)
        r.close()
    assert np.array_equal(pics[1.0][0], pics[5.0][0])  # no steer: the same wheels
    moved = {k: int(np.any(p[1] != p[0], axis=-1).sum()) for k, p in pics.items()}
    assert 0 < moved[1.0] < moved[5.0]
    with pytest.raises(ValueError, match="steer_exaggeration"):
        LaneChangeRenderer(iso3888_2(), vehicle, "rgb_array", steer_exaggeration=0.5)


def test_stick_marker_and_episode_parameters_in_the_hud():
    r = LaneChangeRenderer(iso3888_2(), VehicleParams(), "rgb_array")
    hud = r._hud_px
    stuck = r.render(_frame(phi_dot_rad_s=0.0))
    slipping = r.render(_frame(phi_dot_rad_s=1e-12))
    unknown = r.render(_frame(phi_dot_rad_s=math.nan))
    assert _count(stuck[hud:], STUCK) > 50
    assert _count(slipping[hud:], STUCK) == 0 and _count(unknown[hud:], STUCK) == 0
    text = r._episode_text(_frame(phi_dot_rad_s=0.0), None)
    assert "freeplay 0.050 rad" in text and "friction 4.05 Nm" in text
    assert "wheels STUCK" in text
    assert "wheels slipping" in r._episode_text(_frame(), None)
    assert "freeplay -  friction -  wheels -" in r._episode_text(
        _frame(phi_dot_rad_s=math.nan, freeplay_rad=math.nan, friction_nm=math.nan), None)
    r.close()


def test_violation_highlights_the_contact():
    r = LaneChangeRenderer(iso3888_2(), VehicleParams(), "rgb_array")
    gate = iso3888_2().gates[1]  # 25.5 to 36.5 m
    # the car's right side 0.1 m past the second gate's right edge, wholly inside its range
    y = gate.y_right_m + 0.5 * VehicleParams().width_m - 0.1
    f = _frame(x_m=gate.x_start_m + 4.0, y_m=y, d_m=-0.1)
    ok = r.render(replace(f, y_m=y + 0.3, d_m=0.2))
    bad = r.render(replace(f, failure="boundary"))
    assert _count(ok, CONTACT) == 0 and _count(bad, CONTACT) > 100
    c = r.contact(replace(f, failure="boundary"))
    assert not c.cone_inside and c.depth_m == pytest.approx(0.1, abs=1e-9)
    assert c.edge == ((gate.x_start_m, gate.y_right_m), (gate.x_end_m, gate.y_right_m))
    assert "body 10.0 cm past the gate edge" in r._episode_text(f, c)
    assert r.contact(replace(f, d_m=0.05)) is None  # no violation, nothing highlighted
    # the car's nose over the gate's first right cone: that cone is the contact
    c = r.contact(replace(f, x_m=gate.x_start_m + 1.0, failure="boundary"))
    assert c.cone_inside and c.point == (gate.x_start_m, gate.y_right_m)
    assert "cone 10.0 cm inside the body" in r._episode_text(f, c)
    r.close()


def test_frame_from_core_carries_rate_and_episode_parameters():
    import gymnasium as gym

    env = gym.make("steer_env/ISO3888-2-v1")
    env.reset(seed=0, options={"freeplay_rad": 0.07, "friction_nm": 6.0})
    f = frame_from_core(env.unwrapped.core)
    assert (f.freeplay_rad, f.friction_nm) == (0.07, 6.0)
    assert f.stuck  # at rest at the start: the wheels are stuck (phi_dot == 0.0)
    env.step(np.array([1.0], dtype=np.float32))
    f = frame_from_core(env.unwrapped.core)
    from steer_env.physics.layout import S_PHI_DOT

    assert f.phi_dot_rad_s == env.unwrapped.core.kb.S[0, S_PHI_DOT]
    env.close()


def test_cli_render_names_the_allowed_env_ids(tmp_path: Path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["render", "--env-id", "CartPole-v1", "--out", str(tmp_path / "x.gif")])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "'steer_env/Overtaking-v1'" in err
    assert "Traceback" not in err and not list(tmp_path.iterdir())


def test_cli_render_compare_writes_a_png(tmp_path: Path, capsys):
    """The nominal optimum and the robust (worst-case) signal on a freeplay cell of ISO
    3888-2: the nominal optimum hits a cone there, the robust signal finishes
    (results/grid/iso3888-2/grid.json; its signal from the committed cache)."""
    out = tmp_path / "cmp.png"
    signals = Path(__file__).resolve().parents[1] / "results/grid/iso3888-2/signals"
    assert main(["render", "--compare", "optimum", "robust-worst", "--env-id",
                 "steer_env/ISO3888-2-v1", "--freeplay-rad", "0.1", "--friction-nm", "0",
                 "--signals-dir", str(signals), "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("optimum-nominal: Jw inf, failure: boundary")
    assert lines[1].startswith("robust-worst: Jw ") and lines[1].endswith("failure: None")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(SystemExit) as exc:
        main(["render", "--compare", "driver", "--out", str(tmp_path / "x.gif")])
    assert exc.value.code == 2 and ".png" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["render", "--compare", "nonsense", "--out", str(out)])
    assert exc.value.code == 2 and "unknown" in capsys.readouterr().err


def test_compare_runs_an_agent_run_directory():
    """A shipped agent (its own -v1 id and keywords, 5 Hz) beside the nominal optimum on the
    same cell: both paths start at the track's start, the agent's ends past the finish."""
    pytest.importorskip("stable_baselines3")
    from experiments.compare import compare_runs

    root = Path(__file__).resolve().parents[1]
    agent = root / "results/agents/ppo_iso3888-2_residual_s0"
    opt, run = compare_runs(["optimum", str(agent)], "iso3888-2", 0.1, 4.05)
    assert (opt.name, opt.control_hz, opt.failure) == ("optimum-nominal", 100.0, "boundary")
    assert (run.name, run.control_hz, run.failure) == (agent.name, 5.0, None)
    assert math.isfinite(run.jw) and run.x_m[-1] > iso3888_2().x_finish_m
    assert opt.x_m[0] == run.x_m[0] and len(run.x_m) == len(run.y_m) == len(run.yaw_rad)
