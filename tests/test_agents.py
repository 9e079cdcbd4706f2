"""SB3 training and grid evaluation: tiny budgets, real code paths."""

import json

import pytest

pytest.importorskip("stable_baselines3")

from agents.config import load_config
from agents.evaluate import evaluate
from agents.train import train
from steer_env.cli import main

TINY = {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1}


def test_train_resume_and_evaluate(tmp_path):
    run = tmp_path / "ppo"
    train("ppo", "steer_env/ISO3888-2-v0", run, timesteps=128, overrides=TINY, progress=False,
          env_kwargs={"freeplay_rad": 0.0, "friction_nm": 0.0})
    meta = json.loads((run / "train.json").read_text())
    assert meta["complete"] and meta["timesteps_done"] >= 128
    assert meta["provenance"]["seed"] == 0 and "commit" in meta["provenance"]
    with pytest.raises(ValueError, match="resume"):
        train("ppo", "steer_env/ISO3888-2-v0", run, timesteps=256, overrides=TINY)
    # resuming with no arguments keeps the run's budget, hyperparameters and env keywords
    (run / "train.json").write_text(json.dumps({**meta, "timesteps_total": 256,
                                                "complete": False}))
    train("ppo", "steer_env/ISO3888-2-v0", run, resume=True, progress=False)
    meta = json.loads((run / "train.json").read_text())
    assert meta["timesteps_done"] >= 256 and meta["timesteps_total"] == 256
    assert meta["config"]["n_envs"] == 2 and meta["config"]["n_steps"] == 64
    with pytest.raises(ValueError, match="resume"):
        train("ppo", "steer_env/ISO3888-2-v0", run, resume=True, overrides={"n_envs": 8})
    assert meta["env_kwargs"] == {"freeplay_rad": 0.0, "friction_nm": 0.0}  # kept on resume
    cells = evaluate(run, freeplay_grid=(0.0, 0.1), friction_grid=(0.0,))
    assert [c.freeplay_rad for c in cells] == [0.0, 0.1]
    assert all(c.episodes == 1 and 0.0 <= c.success_rate <= 1.0 for c in cells)
    text = (run / "eval.md").read_text()
    assert "| 0.1 | 0 |" in text and "Made by" in text
    assert not [p for p in run.iterdir() if p.name.startswith(".")]  # no temp files left
    # the renderer picks up the run's env, action mode and observation statistics
    pytest.importorskip("pygame")
    gif = tmp_path / "ppo.gif"
    assert main(["render", "--model", str(run / "model.zip"), "--out", str(gif),
                 "--max-steps", "3"]) == 0
    assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a")


def test_hyperparameters_are_checked():
    assert load_config("sac", "steer_env/ISO3888-2-v0").algo_kwargs["batch_size"] == 256
    with pytest.raises(ValueError, match="unknown ppo hyperparameter"):
        load_config("ppo", "steer_env/ISO3888-2-v0", overrides={"learning_rat": 1e-3})
    with pytest.raises(ValueError, match="algo"):
        load_config("dqn", "steer_env/ISO3888-2-v0")


def test_cli_errors(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["train", "--run-dir", str(tmp_path / "x"), "--timesteps", "0"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", str(tmp_path / "nothing")])
    assert exc.value.code == 2
    assert "holds no trained model" in capsys.readouterr().err
