"""Output paths never surprise and every bad input is a message (issue 23, findings 2, 7, 8):
one output-path rule for every command (an empty path, a file where a folder is expected, a
name that leaves its folder: exit 2 naming the option and the path, nothing written, no
fallback to a committed results folder); hyperparameters checked against the algorithm's
signature and ranges before anything is built; a YAML with Python tags, duplicate tracks and
duplicate evaluation values refused with a message."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from agents.config import load_config
from experiments.cli import main

ROOT = Path(__file__).resolve().parents[1]
AGENT = ROOT / "results" / "agents" / "ppo_overtaking_rand_s0"
HAVE_RL = importlib.util.find_spec("stable_baselines3") is not None


def _exit_2(argv: list[str], capsys) -> str:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err


def _results_untouched() -> dict[str, int]:
    """Every file under the committed results folders this test touches, with its mtime."""
    out = {}
    for sub in ("grid", "paper", "scores", "optimise"):
        for p in (ROOT / "results" / sub).rglob("*"):
            if p.is_file():
                out[str(p)] = p.stat().st_mtime_ns
    return out


A_FILE = "a_file.txt"
CASES = [
    (["grid", "--track", "iso3888-2", "--controllers", "driver", "--out-dir", ""],
     "--out-dir: the path is empty"),
    (["grid", "--track", "iso3888-2", "--controllers", "driver", "--out-dir", A_FILE],
     f"--out-dir {A_FILE!r} is a file, not a folder"),
    (["grid", "--track", "iso3888-2", "--controllers", "driver", "--signals-dir", "",
      "--out-dir", "g"], "--signals-dir: the path is empty"),
    (["reproduce", "--out", "", "--skip-paper"], "--out: the path is empty"),
    (["reproduce", "--out", "r", "--agents-dir", "", "--skip-paper"],
     "--agents-dir: the path is empty"),
    (["reproduce", "--out", "r", "--tracks", "iso3888-2", "iso3888-2", "--skip-paper"],
     "--tracks: ['iso3888-2'] given twice"),
    (["reproduce-paper", "--out", ""], "--out: the path is empty"),
    (["reproduce-paper", "--out", A_FILE], f"--out {A_FILE!r} is a file, not a folder"),
    (["reproduce-paper", "--out", "p", "--parts", "fig10", "fig10"],
     "--parts: ['fig10'] given twice"),
    (["train", "--run-dir", "", "--timesteps", "64", "--no-progress"],
     "--run-dir: the path is empty"),
    (["train", "--resume", ""], "--resume: the path is empty"),
    (["score", "driver", "--task", "iso3888-2", "--out-dir", ""], "--out-dir: the path is empty"),
    (["leaderboard", "--out", "", "--no-score"], "--out: the path is empty"),
    (["optimise", "--out-dir", ""], "--out-dir: the path is empty"),
    (["optimise", "--out-dir", A_FILE], f"--out-dir {A_FILE!r} is a file, not a folder"),
    (["optimise", "--out-dir", "o", "--name", "../x"], "--name '../x' is outside 'o'"),
    (["optimise", "--out-dir", "o", "--name", "/tmp/x"], "--name '/tmp/x' is outside 'o'"),
    (["optimise", "--out-dir", "o", "--name", "a/b"], "--name 'a/b' must be a file stem"),
    (["optimise", "--out-dir", "o", "--name", ""], "--name: the name is empty"),
    (["simulate", "--out", ""], "output path is empty"),
    (["simulate", "--out", "."], "output path '.' is a directory"),
    (["render", "--compare", "driver", "--signals-dir", "", "--out", "c.png"],
     "--signals-dir: the path is empty"),
]


@pytest.mark.parametrize(("argv", "words"), CASES, ids=lambda v: " ".join(v) if
                         isinstance(v, list) else None)
def test_every_command_refuses_an_unusable_output_path(argv, words, tmp_path, monkeypatch,
                                                       capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / A_FILE).write_text("keep")
    before = _results_untouched()
    err = _exit_2(argv, capsys)
    assert words in err
    # nothing written: not here (the current directory), not in the committed results
    assert sorted(p.name for p in tmp_path.iterdir()) == [A_FILE]
    assert (tmp_path / A_FILE).read_text() == "keep"
    assert _results_untouched() == before


@pytest.mark.skipif(not (HAVE_RL and (AGENT / "train.json").is_file()),
                    reason="needs the rl extra and the shipped runs")
@pytest.mark.parametrize(("extra", "words"), [
    (["--out-dir", ""], "--out-dir: the path is empty"),
    (["--freeplay-rad", "0", "0"], "--freeplay-rad: [0.0] given twice"),
    (["--friction-nm", "4.05", "0", "4.05"], "--friction-nm: [4.05] given twice"),
])
def test_evaluate_refuses_bad_outputs_and_duplicate_values(extra, words, tmp_path, monkeypatch,
                                                           capsys):
    monkeypatch.chdir(tmp_path)
    stamps = {p: p.stat().st_mtime_ns for p in AGENT.iterdir()}
    err = _exit_2(["evaluate", str(AGENT), *extra], capsys)
    assert words in err
    assert {p: p.stat().st_mtime_ns for p in AGENT.iterdir()} == stamps  # nothing rewritten
    assert list(tmp_path.iterdir()) == []


# --- hyperparameters ----------------------------------------------------------------------------
@pytest.mark.parametrize(("overrides", "words"), [
    ({"device": "cuda"}, "ppo hyperparameter device is set by steer-env train"),
    ({"verbose": 2}, "ppo hyperparameter verbose is set by steer-env train"),
    ({"seed": 5}, "ppo hyperparameter seed is set by steer-env train: use --seed"),
    ({"tensorboard_log": "/elsewhere"}, "tensorboard_log is set by steer-env train: use "
                                        "--tensorboard (its logs go to RUN/tb"),
    ({"_init_setup_model": False}, "_init_setup_model is a private keyword of PPO"),
    ({"n_steps": 0}, "ppo hyperparameter n_steps = 0 is out of range: allowed [1, "),
    ({"gamma": 2.0}, "ppo hyperparameter gamma = 2.0 is out of range: allowed [0, 1]"),
    ({"learning_rate": 0.0}, "learning_rate = 0.0 is out of range: allowed (0, 1]"),
    ({"batch_size": 1}, "batch_size = 1 is out of range: allowed [2, 1e7]"),
    ({"clip_range_vf": "abc"}, "clip_range_vf = 'abc' must be a finite number"),
    ({"rollout_buffer_class": "x"}, "rollout_buffer_class takes a Python object"),
    ({"policy_kwargs": {"activation_fn": "torch.nn.Tanh"}},
     "activation_fn = 'torch.nn.Tanh' is not allowed: use one of ['elu', 'gelu'"),
    ({"policy_kwargs": {"net_arch": [0]}}, "net_arch = [0] must be a list of layer sizes"),
    ({"policy_kwargs": {"bogus": 1}}, "policy_kwargs: unknown key 'bogus'; allowed: ["),
    ({"policy_kwargs": {"optimizer_class": "Adam"}}, "optimizer_class takes a Python class"),
    ({"policy_kwargs": {"ortho_init": 1}}, "ortho_init = 1 must be true or false"),
    ({"policy": "CnnLstmPolicy"}, "policy = 'CnnLstmPolicy' is not a policy of ppo"),
])
def test_hyperparameters_are_checked_against_the_algorithm(overrides, words):
    with pytest.raises(ValueError) as exc:
        load_config("ppo", "steer_env/Overtaking-v1", overrides=overrides)
    assert words in str(exc.value)


@pytest.mark.parametrize(("overrides", "words"), [
    ({"ent_coef": "autox"}, "ent_coef = 'autox' is not allowed"),
    ({"tau": 0.0}, "tau = 0.0 is out of range: allowed (0, 1]"),
    ({"train_freq": 0}, "train_freq = 0 is out of range"),
    ({"gradient_steps": 0}, "gradient_steps = 0 is out of range"),
    ({"target_entropy": "x"}, "target_entropy = 'x' must be 'auto' or a finite number"),
    ({"action_noise": "normal"}, "action_noise takes a Python object"),
])
def test_off_policy_hyperparameters_are_checked(overrides, words):
    with pytest.raises(ValueError) as exc:
        load_config("sac", "steer_env/Overtaking-v1", overrides=overrides)
    assert words in str(exc.value)


def test_the_shipped_hyperparameter_files_pass_and_activation_names_build(tmp_path):
    for algo in ("ppo", "sac", "td3", "recurrent_ppo"):
        for env_id in ("steer_env/Overtaking-v1", "steer_env/ISO3888-2-v2"):
            load_config(algo, env_id)
    cfg = load_config("ppo", "steer_env/Overtaking-v1",
                      overrides={"policy_kwargs": {"activation_fn": "relu", "net_arch": [8]}})
    pytest.importorskip("stable_baselines3")
    import torch

    from agents.policy_io import build_model
    from steer_env.adapters.sb3 import make_sb3_vec_env

    meta = {"algo": "ppo", "config": {"n_envs": 1, "policy": "MlpPolicy", **cfg.algo_kwargs}}
    model = build_model(meta, make_sb3_vec_env("steer_env/Overtaking-v1", n_envs=1),
                        for_training=False)
    assert any(isinstance(m, torch.nn.ReLU) for m in model.policy.modules())


@pytest.mark.skipif(not HAVE_RL, reason="needs the rl extra")
def test_bad_hyperparameters_exit_2_before_anything_is_built(tmp_path, capsys):
    run = tmp_path / "run"
    err = _exit_2(["train", "--run-dir", str(run), "--timesteps", "64", "--no-progress",
                   "--hyperparams", "device=cuda"], capsys)
    assert "ppo hyperparameter device is set by steer-env train" in err
    assert not run.exists()  # no run directory, no lock: nothing was built


def test_a_yaml_with_python_tags_is_a_message(tmp_path, capsys):
    marker = tmp_path / "ran"
    bad = tmp_path / "bad.yml"
    bad.write_text(f'default:\n  n_envs: !!python/object/apply:os.system ["touch {marker}"]\n',
                   encoding="utf-8")
    with pytest.raises(ValueError) as exc:
        load_config("ppo", "steer_env/Overtaking-v1", bad)
    assert f"{bad}: not a hyperparameter file steer-env train reads (" in str(exc.value)
    assert "tags such as !!python/object are refused" in str(exc.value)
    if HAVE_RL:
        err = _exit_2(["train", "--run-dir", str(tmp_path / "run"), "--hyperparams-file",
                       str(bad), "--no-progress"], capsys)
        assert "!!python/object are refused" in err
    assert not marker.exists()  # nothing of the file ran
