"""Fault injection on the CLI as a subprocess: SIGINT / SIGTERM save a checkpoint and exit 130 /
143, SIGKILL loses at most the steps since the last checkpoint, a resumed run reaches its
budget, a second trainer on the same run directory is refused while the first holds it; every
writing command on a read-only or full file system, and on a symlink or special-file output."""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

TINY = ["--hyperparams", "n_envs=2", "n_steps=64", "batch_size=64", "n_epochs=1"]


def _train(run: Path, steps: int, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "experiments.cli", "train", "--run-dir", str(run), "--timesteps",
           str(steps), "--no-progress", "--eval-every", "0", "--eval-episodes", "1",
           "--checkpoint-every", "128", *extra]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)


def _wait_for_checkpoint(run: Path, proc: subprocess.Popen, timeout_s: float = 120.0) -> None:
    t0 = time.monotonic()
    while not (run / "params.pt").is_file():
        if proc.poll() is not None:
            raise AssertionError(f"trainer exited early: {proc.communicate()}")
        if time.monotonic() - t0 > timeout_s:
            proc.kill()
            raise AssertionError("no checkpoint within the timeout")
        time.sleep(0.2)


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_saves_a_checkpoint_and_resume_completes(tmp_path, sig, code):
    run = tmp_path / "r"
    proc = _train(run, 10_000_000, *TINY)
    _wait_for_checkpoint(run, proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert "interrupted at" in err and "--resume" in err
    meta = json.loads((run / "train.json").read_text())
    done = meta["timesteps_done"]
    assert not meta["complete"] and done >= 128
    assert "Traceback" not in err
    # resume with a small budget above what was done: completes, nothing else given
    resumed = _train(run, done + 128, "--resume")
    _, err = resumed.communicate(timeout=180)
    assert resumed.returncode == 0, err
    meta = json.loads((run / "train.json").read_text())
    assert meta["complete"] and meta["timesteps_done"] >= done + 128


def test_second_trainer_on_the_same_run_is_refused(tmp_path):
    run = tmp_path / "r"
    first = _train(run, 10_000_000, *TINY)
    _wait_for_checkpoint(run, first)
    second = _train(run, 256, "--resume")
    _, err = second.communicate(timeout=120)
    first.send_signal(signal.SIGINT)
    first.communicate(timeout=120)
    assert second.returncode == 2
    assert "in use by another trainer" in err and str(first.pid) in err


def _weights_checksum(run: Path) -> str:
    """SHA-256 over the policy's tensors in params.pt (names and raw bytes, in order)."""
    import torch

    state = torch.load(run / "params.pt", map_location="cpu", weights_only=True)
    h = hashlib.sha256()
    for name, tensor in state["policy"].items():
        h.update(name.encode())
        h.update(tensor.detach().contiguous().numpy().tobytes())
    return h.hexdigest()


def _adam_steps(run: Path) -> int:
    import torch

    state = torch.load(run / "params.pt", map_location="cpu", weights_only=True)
    steps = {int(p["step"]) for p in state["policy.optimizer"]["state"].values()}
    assert len(steps) == 1, steps
    return steps.pop()


def test_sigkill_then_resume_reaches_the_budget_and_is_deterministic(tmp_path):
    """SIGKILL gives no chance to save: the run keeps its last checkpoint (intact, loadable,
    train.json never ahead of the weights: checkpoints are taken between an update and the
    next rollout) and ``--resume`` completes the same total, with as many optimiser updates, as
    an uninterrupted run with the same seed.

    Bitwise: two resumes of the same checkpoint end with identical weights (a resume is a
    deterministic function of the checkpoint and the seed, one thread). Not bitwise: the
    resumed run against the uninterrupted one. A checkpoint holds the weights, the optimiser
    and the normalisation statistics, not the random generators' states (SB3 re-seeds them
    from the run's seed at construction), the sub-envs' episodes in progress (they restart)
    or the rollout collected so far, so after the resume the run draws other actions and
    sees other episodes than the uninterrupted one would."""
    budget = 2048
    straight = _train(tmp_path / "straight", budget, "--seed", "3", *TINY)
    killed = _train(tmp_path / "killed", 10_000_000, "--seed", "3", *TINY)
    _wait_for_checkpoint(tmp_path / "killed", killed)
    killed.send_signal(signal.SIGKILL)
    killed.communicate(timeout=60)
    assert killed.returncode == -signal.SIGKILL
    # a reader settles a checkpoint the kill cut short (its staged files are then committed
    # or dropped, as train.json says)
    from agents.policy_io import read_meta

    meta = read_meta(tmp_path / "killed")
    assert not list((tmp_path / "killed").glob("*.next"))
    done = meta["timesteps_done"]
    assert not meta["complete"] and 0 < done < budget, meta
    # the checkpoint loads weights-only, and train.json names the steps its weights hold: TINY
    # makes 2 optimiser steps per 128-step rollout (2 minibatches of 64, 1 epoch)
    assert _adam_steps(tmp_path / "killed") == 2 * done // 128
    shutil.copytree(tmp_path / "killed", tmp_path / "copy")
    resumed = [_train(tmp_path / name, budget, "--resume") for name in ("killed", "copy")]
    for proc in (straight, *resumed):
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
    metas = [json.loads((tmp_path / n / "train.json").read_text())
             for n in ("straight", "killed", "copy")]
    assert all(m["complete"] for m in metas)
    assert [m["timesteps_done"] for m in metas] == [metas[0]["timesteps_done"]] * 3
    assert metas[0]["timesteps_done"] >= budget
    assert _weights_checksum(tmp_path / "killed") == _weights_checksum(tmp_path / "copy")
    updates = [_adam_steps(tmp_path / n) for n in ("straight", "killed", "copy")]
    assert updates == [2 * metas[0]["timesteps_done"] // 128] * 3


@functools.cache
def _private_mounts() -> str | None:
    """None if this process may mount a tmpfs in a private mount namespace (``unshare -m``),
    else why not. Root ignores chmod, so a read-only folder needs a read-only mount."""
    if shutil.which("unshare") is None:
        return "no unshare(1) to make a private mount namespace"
    probe = subprocess.run(["unshare", "-m", "sh", "-c", "mount -t tmpfs -o ro,size=4k tmpfs "
                            "/mnt"], capture_output=True, text=True)
    if probe.returncode != 0:
        return f"cannot mount a tmpfs in a private namespace: {probe.stderr.strip()}"
    return None


def _cli_on_tmpfs(mount: Path, options: str, *args: str) -> subprocess.CompletedProcess:
    """``steer-env ARGS`` with a fresh tmpfs (mount options ``options``) on ``mount``, in a
    mount namespace of its own: the mount is gone when the command exits."""
    reason = _private_mounts()
    if reason is not None:
        pytest.skip(reason)
    mount.mkdir(exist_ok=True)
    script = 'mount -t tmpfs -o "$1" tmpfs "$2" && shift 2 && exec "$@"'
    return subprocess.run(["unshare", "-m", "sh", "-c", script, "sh", options, str(mount),
                           sys.executable, "-m", "experiments.cli", *args],
                          capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("trained") / "r"
    proc = _train(run, 128, *TINY)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    return run


def _writing_commands(out: Path, run: Path) -> dict[str, list[str]]:
    """One cheap invocation of each writing command, its output inside ``out``."""
    train = ["--timesteps", "128", "--no-progress", "--eval-every", "0", "--eval-episodes", "1",
             *TINY]
    return {
        "simulate": ["simulate", "--out", str(out / "s.png")],
        "optimise": ["optimise", "--generations", "1", "--popsize", "4", "--starts", "1",
                     "--screen", "4", "--no-progress", "--out-dir", str(out / "o")],
        "render-gif": ["render", "--max-steps", "3", "--out", str(out / "r.gif")],
        "render-mp4": ["render", "--max-steps", "30", "--out", str(out / "r.mp4")],
        "evaluate": ["evaluate", str(run), "--freeplay-rad", "0", "--friction-nm", "0",
                     "--out-dir", str(out / "e")],
        "train": ["train", "--run-dir", str(out / "t"), *train],
        "reproduce-paper": ["reproduce-paper", "--parts", "speeds", "--manoeuvres", "avoiding",
                            "--no-progress", "--out", str(out / "p")],
    }


def _needs(case: str) -> None:
    if case.startswith("render") and importlib.util.find_spec("pygame") is None:
        pytest.skip("render needs the render extra (pygame)")
    if case == "render-mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        pytest.skip("MP4 needs imageio-ffmpeg")


def _assert_one_line_error(proc: subprocess.CompletedProcess, command: str, *words: str
                           ) -> None:
    """Exit 2, no traceback (not even an ignored one), the last line the CLI's error naming
    ``words``."""
    err = proc.stderr
    assert proc.returncode == 2, err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"steer-env {command}: error: "), err
    for w in words:
        assert w in last, (w, last)


@pytest.mark.parametrize("case", ["simulate", "optimise", "render-gif", "render-mp4",
                                  "evaluate", "train", "reproduce-paper"])
def test_read_only_output_folder_is_a_message(tmp_path, trained_run, case):
    _needs(case)
    mount = tmp_path / "ro"
    args = _writing_commands(mount, trained_run)[case]
    proc = _cli_on_tmpfs(mount, "ro,size=16k", *args)
    _assert_one_line_error(proc, args[0], str(mount), "Read-only file system")


@pytest.mark.parametrize("case", ["simulate", "optimise", "render-gif", "render-mp4",
                                  "evaluate", "train"])
def test_full_disk_is_a_message(tmp_path, trained_run, case):
    """16 kB of space: every command's output is larger (train's params.pt, written by
    torch.save, which reports a full disk as a RuntimeError; ffmpeg, whose failure imageio's
    MP4 writer ignores)."""
    _needs(case)
    mount = tmp_path / "full"
    args = _writing_commands(mount, trained_run)[case]
    proc = _cli_on_tmpfs(mount, "size=16k", *args)
    _assert_one_line_error(proc, args[0], str(mount), "No space left on device")


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "experiments.cli", *args], capture_output=True,
                          text=True, timeout=300)


def test_symlink_output_is_written_through_and_special_files_are_kept(tmp_path):
    real = tmp_path / "real.png"
    real.write_bytes(b"old")
    link = tmp_path / "link.png"
    link.symlink_to(real)
    proc = _cli("simulate", "--out", str(link))
    assert proc.returncode == 0, proc.stderr
    assert link.is_symlink() and real.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    fifo = tmp_path / "fifo.png"
    os.mkfifo(fifo)
    for special in ("/dev/null", str(fifo)):
        proc = _cli("simulate", "--out", special)
        _assert_one_line_error(proc, "simulate", special, "not a regular file")
    assert Path("/dev/null").is_char_device() and fifo.is_fifo()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo.png", "link.png", "real.png"]


def test_a_checkpoint_cut_short_is_committed_or_dropped_as_train_json_says(tmp_path):
    """The staged files of a checkpoint replace the previous ones only if train.json was
    written for them (their stamp equals its timesteps_done); otherwise they are removed."""
    import torch

    from agents.policy_io import NORM, PARAMS, STAGED, params_timesteps, settle_checkpoint

    run = tmp_path / "run"
    run.mkdir()
    torch.save({"w": torch.zeros(1), "stamp:timesteps_done": torch.tensor(128)}, run / PARAMS)
    (run / NORM).write_bytes(b"old")
    def stage(value: bytes) -> None:
        torch.save({"w": torch.ones(1), "stamp:timesteps_done": torch.tensor(256)},
                   run / (PARAMS + STAGED))
        (run / (NORM + STAGED)).write_bytes(value)

    stage(b"new")
    settle_checkpoint(run, 256)  # train.json was written for them: committed
    assert not list(run.glob("*" + STAGED))
    assert params_timesteps(run / PARAMS) == 256 and (run / NORM).read_bytes() == b"new"
    stage(b"newer")
    settle_checkpoint(run, 128)  # killed before train.json: dropped, the previous ones kept
    assert not list(run.glob("*" + STAGED))
    assert params_timesteps(run / PARAMS) == 256 and (run / NORM).read_bytes() == b"new"
