"""Rendering: LaneChangeRenderer frames, human mode headless, the envs' render(), the CLI."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
pytest.importorskip("pygame")
pytest.importorskip("highway_env")

from steer_env.envs.config import failure_name
from steer_env.params import VehicleParams
from steer_env.render.frames import RenderFrame, frames_from_result
from steer_env.render.topdown import LaneChangeRenderer
from steer_env.tracks import get_track, iso3888_2

ENV_IDS = ("steer_env/ISO3888-2-Paper-v0", "steer_env/ISO3888-1-Paper-v0",
           "steer_env/Overtaking-Paper-v0")
EGO_GREEN = (50, 200, 0)  # highway-env's VehicleGraphics.EGO_COLOR: the car's fill


def _frame(**changes: object) -> RenderFrame:
    f = RenderFrame(x_m=6.0, y_m=0.0, yaw_rad=0.0, phi_rad=0.0, psi_rad=0.0, t_s=0.5,
                    speed_kmh=40.0, jw_so_far=0.12, d_m=0.3, a_y_mps2=0.0, failure=None)
    return replace(f, **changes)


@pytest.fixture
def renderer() -> Iterator[LaneChangeRenderer]:
    r = LaneChangeRenderer(iso3888_2(), VehicleParams(), "rgb_array")
    yield r
    r.close()


def _car_pixels(img: np.ndarray) -> np.ndarray:
    """(row, col) of every pixel in the car's fill colour."""
    return np.argwhere(np.all(img == np.array(EGO_GREEN, dtype=np.uint8), axis=-1))


def test_rgb_array_frame_shape_and_content(renderer: LaneChangeRenderer) -> None:
    img = renderer.render(_frame())
    assert isinstance(img, np.ndarray)
    assert img.shape == (300, 900, 3) and img.dtype == np.uint8
    colours = np.unique(img.reshape(-1, 3), axis=0)
    assert len(colours) > 20  # road, grass, markings, cones, car, HUD text: not blank
    car = _car_pixels(img)
    # the car body (4.6 m x 1.8 m, minus its outline) at the renderer's scale
    scale = renderer._surface.scaling
    assert len(car) > 0.5 * (4.6 * 1.8) * scale**2
    # centred where the world-to-pixel transform puts the CG (Y flipped: left is up)
    col, row = renderer._surface.pos2pix(6.0, -0.0)
    assert abs(car[:, 1].mean() - col) < 0.3 * scale
    assert abs(car[:, 0].mean() - row) < 0.3 * scale


def test_frame_size_follows_arguments() -> None:
    r = LaneChangeRenderer(get_track("iso3888-1"), VehicleParams(), "rgb_array",
                           width_px=320, height_px=200)
    assert r.render(_frame()).shape == (200, 320, 3)


def test_car_moves_left_is_up(renderer: LaneChangeRenderer) -> None:
    a = renderer.render(_frame(y_m=0.0))
    b = renderer.render(_frame(y_m=1.0, t_s=0.6))
    assert not np.array_equal(a, b)
    rows_a, rows_b = _car_pixels(a)[:, 0].mean(), _car_pixels(b)[:, 0].mean()
    assert rows_b < rows_a - 0.5 * renderer._surface.scaling  # 1 m to the left: higher up


def test_yaw_and_steer_change_the_picture(renderer: LaneChangeRenderer) -> None:
    base = renderer.render(_frame())
    yawed = renderer.render(_frame(yaw_rad=0.2))
    steered = renderer.render(_frame(phi_rad=0.3))
    assert not np.array_equal(base, yawed)
    # only the front wheels (and the HUD's phi) change
    diff = np.any(base != steered, axis=-1)
    assert diff.any()
    col, _ = renderer._surface.pos2pix(6.0, 0.0)
    changed_cols = np.argwhere(diff[renderer._hud_px:])[:, 1]
    assert changed_cols.mean() > col  # ahead of the CG: the front axle


def test_failure_turns_the_car_red(renderer: LaneChangeRenderer) -> None:
    img = renderer.render(_frame(failure="boundary"))
    assert len(_car_pixels(img)) == 0
    red = np.all(img == np.array((255, 100, 100), dtype=np.uint8), axis=-1)
    assert red.sum() > 1000


def test_non_finite_hud_values_render(renderer: LaneChangeRenderer) -> None:
    img = renderer.render(_frame(jw_so_far=math.nan, d_m=math.inf))
    assert img.shape == (300, 900, 3)
    assert "Jw -" in renderer._hud_text(_frame(jw_so_far=math.nan))


def test_every_track_renders_cones_and_kerbs() -> None:
    for name in ("iso3888-2", "iso3888-1", "overtaking"):
        track = get_track(name)
        r = LaneChangeRenderer(track, VehicleParams(), "rgb_array")
        img = r.render(_frame(x_m=track.x_start_m + 2.3))
        cone = np.all(img == np.array((255, 120, 0), dtype=np.uint8), axis=-1)
        assert cone.sum() > 20, name  # the first gate's cones are in view at the start


def test_bad_arguments_raise() -> None:
    with pytest.raises(ValueError, match="render_mode"):
        LaneChangeRenderer(iso3888_2(), VehicleParams(), "ansi")
    with pytest.raises(ValueError, match="fps"):
        LaneChangeRenderer(iso3888_2(), VehicleParams(), "rgb_array", fps=0)
    with pytest.raises(ValueError, match="width_px"):
        LaneChangeRenderer(iso3888_2(), VehicleParams(), "rgb_array", width_px=10)


def test_human_mode_headless() -> None:
    import pygame

    r = LaneChangeRenderer(iso3888_2(), VehicleParams(), "human", fps=240)
    try:
        assert r.render(_frame()) is None
        assert r.render(_frame(x_m=7.0, t_s=0.6)) is None
        window = pygame.display.get_surface()
        assert window is not None and window.get_size() == (900, 300)
        shown = np.transpose(pygame.surfarray.array3d(window), (1, 0, 2))
        assert len(np.unique(shown.reshape(-1, 3), axis=0)) > 20
    finally:
        r.close()
    assert pygame.display.get_surface() is None


def test_frames_from_simulation() -> None:
    from steer_env import simulate

    result = simulate(lambda t: 0.0, track="iso3888-2", dt=2e-3)
    frames = list(frames_from_result(result, fps=10))
    assert len(frames) >= 5
    assert frames[0].t_s == pytest.approx(0.0)
    assert frames[-1].t_s == pytest.approx(result.t[-1])
    r = LaneChangeRenderer(iso3888_2(), VehicleParams(), "rgb_array")
    imgs = [r.render(f) for f in frames[:3]]
    assert not np.array_equal(imgs[0], imgs[2])


def test_import_steer_env_stays_light() -> None:
    """Neither ``import steer_env`` nor an env made without a render mode loads pygame."""
    code = (
        "import sys, gymnasium, steer_env\n"
        "if 'steer_env/ISO3888-2-Paper-v0' in gymnasium.registry:\n"
        "    gymnasium.make('steer_env/ISO3888-2-Paper-v0').reset(seed=0)\n"
        "bad = [m for m in ('pygame', 'highway_env', 'imageio', 'steer_env.render.topdown')\n"
        "       if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# ---------------------------------------------------------------------- the envs


def _env_registered() -> bool:
    import gymnasium

    import steer_env  # noqa: F401  (registers the ids)

    return ENV_IDS[0] in gymnasium.registry


needs_env = pytest.mark.skipif(not _env_registered(), reason="steer_env envs not registered yet")


@needs_env
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_render_rgb_array(env_id: str) -> None:
    import gymnasium

    env = gymnasium.make(env_id, render_mode="rgb_array")
    try:
        env.reset(seed=0)
        img = env.render()
        assert isinstance(img, np.ndarray) and img.dtype == np.uint8
        assert img.ndim == 3 and img.shape[2] == 3
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20
        env.step(env.action_space.sample())
        assert env.render().shape == img.shape
    finally:
        env.close()


@needs_env
def test_cli_render_writes_gif(tmp_path: Path) -> None:
    import imageio.v3 as iio

    from experiments.cli import main

    out = tmp_path / "episode.gif"
    assert main(["render", "--policy", "signal", "--max-steps", "6", "--fps", "10",
                 "--out", str(out)]) == 0
    frames = iio.imread(out, index=None)
    assert frames.ndim == 4 and frames.shape[0] >= 5 and frames.shape[-1] in (3, 4)
    assert not np.array_equal(frames[0], frames[-1])
    assert not list(tmp_path.glob(".episode.gif.*"))  # no temporary file left behind


@needs_env
def test_env_render_human_headless() -> None:
    import gymnasium
    import pygame

    env = gymnasium.make(ENV_IDS[0], render_mode="human", control_hz=100.0)
    try:
        env.reset(seed=1)  # renders (opens the dummy window)
        env.step(env.action_space.sample())
        assert env.render() is None
        assert pygame.display.get_surface() is not None
    finally:
        env.close()
    assert pygame.display.get_surface() is None


@needs_env
def test_signal_policy_finishes_the_track() -> None:
    import argparse

    import gymnasium

    from experiments.cli.render import make_policy, run_episode

    env = gymnasium.make(ENV_IDS[0], render_mode="rgb_array", action_mode="angle",
                         freeplay_rad=0.0, friction_nm=0.0)
    try:
        args = argparse.Namespace(model=None, policy="signal", seed=0, algo="auto")
        frames, info, total, steps = run_episode(env, make_policy(args, env), 0, None)
    finally:
        env.close()
    assert info["is_success"] and failure_name(info["failure_code"]) is None
    assert len(frames) == steps + 1
    assert total == pytest.approx(-info["jw_so_far"], rel=1e-6)


@needs_env
@pytest.mark.parametrize("policy", ["zero", "random"])
def test_cli_render_other_policies(tmp_path: Path, policy: str) -> None:
    import imageio.v3 as iio

    from experiments.cli import main

    out = tmp_path / "p.gif"
    assert main(["render", "--policy", policy, "--env-id", ENV_IDS[2], "--max-steps", "3",
                 "--out", str(out)]) == 0
    assert iio.imread(out, index=None).shape[0] == 4


@pytest.mark.parametrize("fps", ["0", "-5", "101"])
def test_cli_render_refuses_a_frame_rate_out_of_range(tmp_path: Path, fps: str,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    from experiments.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["render", "--fps", fps, "--out", str(tmp_path / "x.gif")])
    assert exc.value.code == 2
    assert f"--fps = {fps} is out of range: allowed [1, 100]" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_cli_render_rejects_bad_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                       ) -> None:
    import importlib.util

    from experiments.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["render", "--out", str(tmp_path / "x.avi")])
    assert exc.value.code == 2 and ".gif" in capsys.readouterr().err
    if importlib.util.find_spec("imageio_ffmpeg") is None:
        with pytest.raises(SystemExit) as exc:
            main(["render", "--out", str(tmp_path / "x.mp4")])
        assert exc.value.code == 2 and "imageio-ffmpeg" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
