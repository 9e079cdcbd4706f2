"""``steer-env render``: run one episode of an env and write it as a GIF or MP4, or with
``--compare`` several controllers' paths on one cell as a PNG."""

from __future__ import annotations

import argparse
import errno
import importlib.util
import shlex
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from experiments.cli.common import CliError, add_value, controller_names
from steer_env.quantities import FREEPLAY, FRICTION

POLICIES = ("signal", "zero", "random")
SB3_ALGOS = ("PPO", "SAC", "TD3", "RECURRENT_PPO")
VIDEO_SUFFIXES = (".gif", ".mp4")
DEFAULT_ENV_ID = "steer_env/ISO3888-2-Paper-v0"
# steer_env.render.topdown.STEER_EXAGGERATION (not imported here: it pulls in pygame)
STEER_EXAGGERATION = 5.0

Policy = Callable[[np.ndarray, int], np.ndarray]


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "render",
        help="render one episode of an env to a GIF or MP4",
        description="Run one episode of a steer_env environment with a simple policy (or an "
        "SB3 model) and write the top-down rendering as a GIF or MP4 (by --out's suffix; MP4 "
        "needs imageio-ffmpeg). Policy 'signal' replays the track's default two-pulse signal "
        "(experiments.cli.simulate.DEFAULT_SIGNALS) in angle action mode: a successful run on "
        "the model without freeplay and friction. With --compare: each controller's path "
        "over the --env-id's track on one cell (--freeplay-rad, --friction-nm, the track's "
        "default speed), played as steer-env grid plays it, as a PNG.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--env-id", default=DEFAULT_ENV_ID,
                   help="one of the steer_env ids; with --model from a steer-env train run: "
                   "the run's env id; with --compare: the track")
    p.add_argument("--compare", nargs="+", default=None, metavar="CONTROLLER",
                   help="controllers to draw on one picture instead of a video: names of "
                   f"steer-env grid ({controller_names()}) or steer-env train run directories; "
                   "--out must be a .png")
    p.add_argument("--signals-dir", default=None,
                   help="with --compare: the cache of optimised signals (default "
                   "results/grid/<track>/signals, as steer-env grid writes it)")
    p.add_argument("--steer-exaggeration", type=float, default=STEER_EXAGGERATION,
                   help="draw the front wheels at this many times the steered angle phi "
                   "(stated in the picture), in [1, 20]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--policy", default="signal", choices=POLICIES,
                   help="ignored with --model")
    p.add_argument("--model", default=None,
                   help="a steer-env train run directory (or its params.pt) to act with its "
                   "deterministic policy, loaded from the weights alone; the run's env "
                   "keywords and normalisation statistics are used too. A foreign SB3 .zip "
                   "needs --trust-pickle")
    p.add_argument("--trust-pickle", action="store_true",
                   help="allow --model to be an SB3 .zip: SB3's loader unpickles parts of it, "
                   "which runs any code a crafted file holds; only for files you trust")
    p.add_argument("--algo", default="auto", choices=("auto", *SB3_ALGOS),
                   help="the SB3 class of a --trust-pickle .zip (auto: try each)")
    p.add_argument("--action-mode", default=None, choices=("rate", "angle", "torque"),
                   help="env action mode (default: angle for 'signal', else the env's)")
    add_value(p, FREEPLAY, 0.0)
    add_value(p, FRICTION, 0.0)
    p.add_argument("--max-steps", type=int, default=None,
                   help="stop after this many steps (default: the end of the episode)")
    p.add_argument("--fps", type=int, default=None,
                   help="frames per second of the video (default: the env's render_fps)")
    p.add_argument("--out", default="render.gif", help="output .gif or .mp4")
    p.set_defaults(func=run)


def check_out(out: str | Path) -> Path:
    """The output path, if its suffix is a supported video format and its writer is there."""
    path = Path(out)
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise CliError(f"--out {str(out)!r}: the suffix must be one of {VIDEO_SUFFIXES}")
    if suffix == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise CliError("writing .mp4 needs the imageio-ffmpeg package, which is not installed "
                       "(pip install imageio-ffmpeg); or write a .gif")
    return path


def check_fps(fps: int) -> int:
    if not 1 <= fps <= 100:
        raise CliError(f"--fps = {fps} is out of range: allowed [1, 100]")
    return fps


def write_video(frames: Sequence[np.ndarray], out: str | Path, fps: int) -> Path:
    """Write (H, W, 3) uint8 frames as a GIF (Pillow, looping) or MP4 (ffmpeg, H.264)
    chosen by ``out``'s suffix, atomically."""
    from steer_env.io import atomic_write, atomic_write_bytes

    path = check_out(out)
    if not frames:
        raise CliError("no frames to write")
    check_fps(fps)
    stack = np.stack([np.asarray(f, dtype=np.uint8) for f in frames])
    if path.suffix.lower() == ".gif":
        import imageio.v3 as iio

        # encoded in memory: imageio's file writer retries a failed write when it is
        # garbage-collected and prints a second traceback
        data = iio.imwrite("<bytes>", stack, extension=".gif", plugin="pillow",
                           duration=round(1000 / fps), loop=0)
        return atomic_write_bytes(path, data)
    return atomic_write(path, lambda tmp: _ffmpeg_h264(stack, tmp, fps))


def _ffmpeg_h264(stack: np.ndarray, tmp: str, fps: int) -> None:
    """Encode frames with ffmpeg (imageio-ffmpeg's binary) to ``tmp``; ffmpeg's failure (e.g. a
    full disk while it writes the trailer, which imageio's writer ignores) is an OSError."""
    import subprocess

    import imageio_ffmpeg

    h, w = stack.shape[1:3]
    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error", "-f", "rawvideo",
           "-pix_fmt", "rgb24", "-s", f"{w}x{h}", "-r", str(fps), "-i", "-", "-an",
           "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-pix_fmt", "yuv420p",
           "-f", "mp4", tmp]
    proc = subprocess.run(cmd, input=np.ascontiguousarray(stack[..., :3]).tobytes(),
                          capture_output=True, check=False)
    if proc.returncode != 0:
        err = proc.stderr.decode(errors="replace").strip().splitlines()
        raise OSError(errno.EIO, f"ffmpeg: {err[-1] if err else f'exit {proc.returncode}'}")


def make_policy(args: argparse.Namespace, env: Any) -> Policy:
    """A function of (observation, step index) -> action for the chosen policy or model."""
    space = env.action_space
    if args.model:
        return _model_policy(args, env)
    if args.policy == "zero":
        return lambda obs, k: np.zeros(space.shape, dtype=np.float32)
    if args.policy == "random":
        space.seed(args.seed)
        return lambda obs, k: space.sample()
    # signal: angle mode, action = psi at the end of step k over the angle-mode scale
    from steer_env.signals import DEFAULT_SIGNALS, two_pulse_samples

    base = env.unwrapped
    if base.config.action_mode != "angle" or base.config.residual_signal is not None:
        raise CliError("--policy signal needs --action-mode angle (and no residual mode)")
    track = base.track.name
    if track not in DEFAULT_SIGNALS:
        raise CliError(f"no default signal for track {track!r}: choose --policy zero/random")
    dt, scale = base.config.control_dt, float(base.core.rows.scale[0])

    def act_signal(obs: np.ndarray, k: int) -> np.ndarray:
        psi_end = float(two_pulse_samples(DEFAULT_SIGNALS[track], (k + 1) * dt)[0])
        return np.array([np.clip(psi_end / scale, -1.0, 1.0)], dtype=np.float32)

    return act_signal


def _run_dir(model: str) -> Path:
    p = Path(model)
    return p if p.is_dir() else p.parent


def _model_policy(args: argparse.Namespace, env: Any) -> Policy:
    """The policy of ``--model``: a run directory's weights (no unpickling,
    ``agents.policy_io.acting_policy``: observations normalised as in training), or with
    ``--trust-pickle`` an SB3 .zip."""
    try:
        from agents.policy_io import acting_policy, load_foreign_zip
    except ImportError as exc:
        raise CliError(f"--model needs stable-baselines3 (pip install 'steer-env[rl]'): {exc}"
                       ) from None
    path = Path(args.model)
    if not path.exists():
        raise CliError(f"--model {args.model!r}: no such file or directory")
    shape = env.action_space.shape
    if path.suffix != ".zip":
        _, policy, restart = acting_policy(_run_dir(args.model))

        def act_run(obs: np.ndarray, k: int) -> np.ndarray:
            if k == 0:
                restart()
            return np.asarray(policy(obs), dtype=np.float32).reshape(shape)

        return act_run
    if not args.trust_pickle:
        raise CliError(f"--model {args.model!r} is an SB3 .zip: loading it unpickles parts of "
                       "it, which can run code; use a steer-env train run directory, or pass "
                       "--trust-pickle if you trust the file's source")
    model = load_foreign_zip(path, None if args.algo == "auto" else args.algo.lower())
    state: list[Any] = [None]

    def act_zip(obs: np.ndarray, k: int) -> np.ndarray:
        action, state[0] = model.predict(obs[None], state=None if k == 0 else state[0],
                                         episode_start=np.array([k == 0]), deterministic=True)
        return np.asarray(action, dtype=np.float32).reshape(shape)

    return act_zip


def _training_run(model_path: str) -> dict[str, Any] | None:
    """The ``train.json`` of the run directory ``model_path`` (or that holds it), checked, or
    None for a bare model file."""
    run = _run_dir(model_path)
    if not (run / "train.json").is_file():
        return None
    from agents.policy_io import read_meta

    return read_meta(run)


def run_episode(env: Any, policy: Policy, seed: int, max_steps: int | None,
                steer_exaggeration: float = STEER_EXAGGERATION
                ) -> tuple[list[np.ndarray], dict[str, Any], float, int]:
    """Frames of one episode (the start and after every step), its last info, return and
    number of steps. Drawn from the env's batch (``frame_from_core``: with the stick / slip
    state and the episode's freeplay and friction) by a renderer of this command's own."""
    from steer_env.render.frames import frame_from_core
    from steer_env.render.topdown import LaneChangeRenderer

    base = env.unwrapped
    renderer = LaneChangeRenderer(base.track, base.config.vehicle, "rgb_array",
                                  fps=round(base.config.control_hz),
                                  steer_exaggeration=steer_exaggeration)
    obs, info = env.reset(seed=seed)
    frames = [renderer.render(frame_from_core(base.core))]
    total, k = 0.0, 0
    while max_steps is None or k < max_steps:
        obs, reward, terminated, truncated, info = env.step(policy(obs, k))
        total += float(reward)
        k += 1
        frames.append(renderer.render(frame_from_core(base.core)))
        if terminated or truncated:
            break
    return frames, info, total, k


def check_env_id(env_id: str) -> str:
    """``env_id`` if it is one of ours (``steer_env:`` prefix allowed), else a CliError
    naming the allowed ids."""
    from steer_env.envs import ENV_IDS

    name = env_id.removeprefix("steer_env:")
    if name not in ENV_IDS:
        raise CliError(f"--env-id {env_id!r} is not a steer_env id: use one of "
                       f"{sorted(ENV_IDS)}")
    return name


def run_compare(args: argparse.Namespace) -> int:
    """``--compare``: the controllers' paths on one cell as a PNG."""
    from experiments.compare import compare_runs, plot_compare
    from steer_env.envs import ENV_IDS
    from steer_env.params import VehicleParams
    from steer_env.tracks import DEFAULT_SPEED_KMH, get_track

    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise CliError(f"--out {args.out!r}: --compare writes a picture, the suffix must be .png")
    track = ENV_IDS[check_env_id(args.env_id)]
    if args.signals_dir is not None and str(args.signals_dir).strip() == "":
        raise CliError("--signals-dir: the path is empty; give a folder")
    signals = Path(f"results/grid/{track}/signals" if args.signals_dir is None
                   else args.signals_dir)
    try:
        runs = compare_runs(args.compare, track, args.freeplay_rad, args.friction_nm,
                            signals if signals.is_dir() else None, args.seed)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    title = (f"{track} at {DEFAULT_SPEED_KMH[track]:g} km/h: freeplay {args.freeplay_rad:g} rad, "
             f"kinetic = static friction {args.friction_nm:g} Nm")
    command = "steer-env " + shlex.join(sys.argv[1:]) if sys.argv[1:2] == ["render"] \
        else "steer-env render --compare (called from Python)"
    path = plot_compare(runs, get_track(track), VehicleParams(), title, out, command)
    for r in runs:
        print(f"{r.name}: Jw {r.jw:.4g}, failure: {r.failure}")
    print(f"wrote {path}")
    return 0


def run(args: argparse.Namespace) -> int:
    import gymnasium

    import steer_env  # noqa: F401  (registers the env ids)

    check_env_id(args.env_id)
    if not 1.0 <= args.steer_exaggeration <= 20.0:
        raise CliError(f"--steer-exaggeration = {args.steer_exaggeration} is out of range: "
                       "allowed [1, 20]")
    if args.compare:
        return run_compare(args)
    out = check_out(args.out)
    if args.fps is not None:
        check_fps(args.fps)
    if args.max_steps is not None and args.max_steps < 1:
        raise CliError(f"--max-steps = {args.max_steps} must be >= 1")
    action_mode = args.action_mode or ("angle" if args.policy == "signal" and not args.model
                                       else None)
    kwargs: dict[str, Any] = {}
    meta = _training_run(args.model) if args.model else None
    if meta is not None:
        from agents.policy_io import RANDOMISED_KEYS

        # the env the model was trained on (observation layout, action mode), with this
        # command's freeplay and friction
        if meta["env_id"] != args.env_id and args.env_id != DEFAULT_ENV_ID:
            raise CliError(f"--model was trained on {meta['env_id']}, not {args.env_id}")
        args.env_id = meta["env_id"]
        kwargs.update({k: v for k, v in meta["env_kwargs"].items()
                       if k not in RANDOMISED_KEYS})
        if action_mode and kwargs.get("action_mode", "rate") != action_mode:
            raise CliError(f"--action-mode {action_mode}: the model was trained with "
                           f"{kwargs.get('action_mode', 'rate')!r}")
    kwargs.update({"freeplay_rad": args.freeplay_rad, "friction_nm": args.friction_nm})
    if action_mode:
        kwargs["action_mode"] = action_mode
    try:
        env = gymnasium.make(args.env_id, max_episode_steps=-1, **kwargs)  # the env's own limit
    except gymnasium.error.Error as exc:
        raise CliError(f"--env-id {args.env_id!r}: {exc}") from None
    try:
        policy = make_policy(args, env)
        frames, info, total, steps = run_episode(env, policy, args.seed, args.max_steps,
                                                 args.steer_exaggeration)
        fps = args.fps if args.fps is not None else int(env.metadata.get("render_fps", 20))
    finally:
        env.close()
    path = write_video(frames, out, fps)
    from steer_env.envs.config import failure_name

    jw = info.get("jw_so_far", float("nan"))
    who = args.model or args.policy
    print(f"{args.env_id} ({who}, seed {args.seed}, freeplay {args.freeplay_rad:g} rad, "
          f"friction {args.friction_nm:g} Nm): {steps} steps, return {total:.3f}, "
          f"Jw so far {jw:.4f}, failure: {failure_name(info.get('failure_code', 0))}, success: "
          f"{info.get('is_success')}; wrote {len(frames)} frames at {fps} fps to {path}")
    return 0
