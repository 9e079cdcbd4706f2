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
    assert not [p for p in run.iterdir() if p.name.startswith(".") and p.name != ".lock"]
    # the renderer picks up the run's env, action mode and observation statistics
    pytest.importorskip("pygame")
    gif = tmp_path / "ppo.gif"
    assert main(["render", "--model", str(run), "--out", str(gif), "--max-steps", "3"]) == 0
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


@pytest.mark.parametrize("algo", ["ppo", "sac", "recurrent_ppo"])
def test_tiny_run_per_algorithm_saves_loads_and_evaluates_without_pickle(tmp_path, algo):
    """Each algorithm on a v1 id: trains a few steps, writes only pickle-free files, reloads
    the weights bitwise, and evaluates on a 1x2 grid with random draws."""
    import torch

    from agents.policy_io import load_run_policy
    from steer_env.envs.sb3 import make_sb3_vec_env

    tiny = {"ppo": TINY, "recurrent_ppo": TINY,
            "sac": {"n_envs": 2, "learning_starts": 16, "buffer_size": 1000, "batch_size": 16}}
    run = tmp_path / algo
    train(algo, "steer_env/Overtaking-v1", run, timesteps=128, overrides=tiny[algo],
          eval_every=64, eval_episodes=2, progress=False)
    names = sorted(p.name for p in run.iterdir())
    assert names == [".lock", "curves.csv", "params.pt", "train.json", "vecnormalize.npz"]
    state = torch.load(run / "params.pt", weights_only=True)  # raises on pickled objects
    venv = make_sb3_vec_env("steer_env/Overtaking-v1", n_envs=1)
    model = load_run_policy(run, venv)
    for k, v in model.policy.state_dict().items():
        assert torch.equal(v, state["policy"][k]), k
    rows = (run / "curves.csv").read_text().splitlines()
    assert rows[0].startswith("timesteps,") and len(rows) >= 3
    cells = evaluate(run, freeplay_grid=(0.0,), friction_grid=(0.0, 8.1), draws=3, plot=False)
    assert len(cells) == 2
    data = json.loads((run / "eval.json").read_text())
    assert data["draws"]["draws"] == 3 and len(data["cells"]) == 2


def test_resume_takes_everything_from_the_run_and_refuses_conflicts(tmp_path):
    run = tmp_path / "r"
    assert main(["train", "--run-dir", str(run), "--timesteps", "128", "--no-progress",
                 "--eval-every", "0", "--eval-episodes", "1", "--hyperparams", "n_envs=2",
                 "n_steps=64", "batch_size=64", "n_epochs=1"]) == 0
    meta = json.loads((run / "train.json").read_text())
    assert meta["env_id"] == "steer_env/Overtaking-v1" and meta["complete"]
    assert main(["train", "--resume", str(run), "--timesteps", "256", "--no-progress",
                 "--eval-every", "0", "--eval-episodes", "1"]) == 0
    assert json.loads((run / "train.json").read_text())["timesteps_done"] >= 256
    for bad in (["--seed", "5"], ["--timesteps", "64"], ["--algo", "sac"]):
        with pytest.raises(SystemExit) as exc:
            main(["train", "--resume", str(run), "--no-progress", *bad])
        assert exc.value.code == 2


def test_run_without_its_statistics_is_refused(tmp_path):
    run = tmp_path / "r"
    train("ppo", "steer_env/Overtaking-v1", run, timesteps=64, overrides=TINY, eval_every=0,
          eval_episodes=1, progress=False)
    (run / "vecnormalize.npz").unlink()
    with pytest.raises(ValueError, match=r"vecnormalize\.npz"):
        evaluate(run, plot=False)


def test_curriculum_config_is_checked():
    with pytest.raises(ValueError, match="curriculum"):
        load_config("ppo", "steer_env/ISO3888-1-v1",
                    overrides={"curriculum": {"gate_widen_m": 1.0}})
    cfg = load_config("ppo", "steer_env/ISO3888-1-v1")
    assert cfg.curriculum == {"gate_widen_m": 1.0, "success_threshold": 0.8, "step_m": 0.1}


def test_run_directory_is_a_grid_controller(tmp_path):
    """``steer-env grid --controllers RUN``: the run's policy on its own v1 id, one row per
    cell, the same outcome as ``steer-env evaluate`` on that cell."""
    from baselines import grid as G

    run = tmp_path / "ppo_ot"
    train("ppo", "steer_env/Overtaking-v1", run, timesteps=64, overrides=TINY, eval_every=0,
          eval_episodes=1, progress=False)
    spec = G.GridSpec("overtaking", (0.0, 0.1), (0.0,))
    res = G.run_grid(spec, [str(run)], tmp_path / "grid", progress=False)
    assert [r["controller"] for r in res.rows] == [str(run)] * 2
    cells = evaluate(run, freeplay_grid=(0.0, 0.1), friction_grid=(0.0,), plot=False)
    for row, cell in zip(res.rows, cells, strict=True):
        assert row["success_rate"] == cell.success_rate
        if cell.success_rate:
            assert row["jw"] == pytest.approx(cell.mean_jw_success, rel=1e-9)


class _Payload:
    """Unpickling this runs code: it must never be unpickled from a run directory."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        import os

        return (os.system, (f"touch {self.marker}",))


def test_crafted_run_files_run_no_code(tmp_path):
    """A run directory whose params.pt / vecnormalize.npz hold a malicious pickle: loading
    refuses with a message naming the file, and the payload never runs."""
    import pickle

    import torch

    run = tmp_path / "r"
    train("ppo", "steer_env/Overtaking-v1", run, timesteps=64, overrides=TINY, eval_every=0,
          eval_episodes=1, progress=False)
    marker = tmp_path / "pwned"
    torch.save({"policy": _Payload(str(marker))}, run / "params.pt")
    with pytest.raises(ValueError, match=r"params\.pt"):
        evaluate(run, plot=False)
    assert not marker.exists()
    train("ppo", "steer_env/Overtaking-v1", tmp_path / "r2", timesteps=64, overrides=TINY,
          eval_every=0, eval_episodes=1, progress=False)
    (tmp_path / "r2" / "vecnormalize.npz").write_bytes(pickle.dumps(_Payload(str(marker))))
    with pytest.raises(ValueError, match=r"vecnormalize\.npz"):
        evaluate(tmp_path / "r2", plot=False)
    assert not marker.exists()
