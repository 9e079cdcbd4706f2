"""Fault injection on ``steer-env train`` as a subprocess: SIGINT / SIGTERM save a checkpoint
and exit 130 / 143, a resumed run reaches its budget, and a second trainer on the same run
directory is refused while the first holds it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

TINY = ["--hyperparams", "n_envs=2", "n_steps=64", "batch_size=64", "n_epochs=1"]


def _train(run: Path, steps: int, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "steer_env.cli", "train", "--run-dir", str(run), "--timesteps",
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
