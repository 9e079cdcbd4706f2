"""SB3 training and grid evaluation: tiny budgets, real code paths."""

import json

import pytest

pytest.importorskip("stable_baselines3")

from agents.config import load_config
from agents.evaluate import evaluate
from agents.train import train
from experiments.cli import main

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
    from steer_env.adapters.sb3 import make_sb3_vec_env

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
    assert rows[0].startswith("# made by: ") and "; commit: " in rows[0]  # provenance first
    assert rows[1].startswith("timesteps,") and len(rows) >= 4
    cells = evaluate(run, freeplay_grid=(0.0,), friction_grid=(0.0, 8.1), draws=3, plot=False)
    assert len(cells) == 2
    data = json.loads((run / "eval.json").read_text())
    assert data["draws"]["draws"] == 3 and len(data["cells"]) == 2
    head = (run / "eval.csv").read_text().splitlines()
    assert head[0].startswith("# made by: ") and head[1].startswith("freeplay_rad,")


def test_resume_takes_everything_from_the_run_and_refuses_conflicts(tmp_path):
    run = tmp_path / "r"
    assert main(["train", "--run-dir", str(run), "--timesteps", "128", "--no-progress",
                 "--eval-every", "0", "--eval-episodes", "1", "--hyperparams", "n_envs=2",
                 "n_steps=64", "batch_size=64", "n_epochs=1"]) == 0
    meta = json.loads((run / "train.json").read_text())
    assert meta["env_id"] == "steer_env/Overtaking-v2" and meta["complete"]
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
    from experiments import grid

    run = tmp_path / "ppo_ot"
    train("ppo", "steer_env/Overtaking-v1", run, timesteps=64, overrides=TINY, eval_every=0,
          eval_episodes=1, progress=False)
    spec = grid.GridSpec("overtaking", (0.0, 0.1), (0.0,))
    res = grid.run_grid(spec, [str(run)], tmp_path / "grid", progress=False)
    assert [r["controller"] for r in res.rows] == [str(run)] * 2
    cells = evaluate(run, freeplay_grid=(0.0, 0.1), friction_grid=(0.0,), plot=False)
    for row, cell in zip(res.rows, cells, strict=True):
        assert row["success_rate"] == cell.success_rate
        if cell.success_rate:
            assert row["jw"] == pytest.approx(cell.jw_feasible_mean, rel=1e-9)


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


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("tiny") / "r"
    train("ppo", "steer_env/Overtaking-v1", run, timesteps=64, overrides=TINY, eval_every=0,
          eval_episodes=1, progress=False)
    return run


def _exit_2(argv: list[str], capsys) -> str:
    """Run the CLI in-process; it must exit 2 with one line on stderr. Returns that line."""
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 2, err
    assert len(err.splitlines()) == 1, err
    return err


def _copy_with(tiny_run, tmp_path, name: str, data: bytes):
    import shutil

    run = tmp_path / "copy"
    shutil.copytree(tiny_run, run, ignore=shutil.ignore_patterns(".lock"))
    (run / name).write_bytes(data)
    return run


def _commands(run) -> list[list[str]]:
    """Every command that reads a run directory."""
    return [["evaluate", str(run), "--freeplay-rad", "0", "--friction-nm", "0", "--no-plot"],
            ["train", "--resume", str(run), "--no-progress"],
            ["render", "--model", str(run), "--max-steps", "1", "--out", str(run / "x.gif")]]


@pytest.mark.parametrize(("content", "words"), [
    (b'{"algo": "ppo", "env', "not valid JSON"),
    (b"", "not valid JSON"),
    (bytes(range(256)), "not valid JSON"),
    (b"[]", "expected a JSON object"),
    (b'{"algo": "ppo"}', "missing keys ['env_id'"),
])
def test_unusable_train_json_is_refused_naming_the_file(tiny_run, tmp_path, capsys, content,
                                                        words):
    run = _copy_with(tiny_run, tmp_path, "train.json", content)
    for argv in _commands(run):
        err = _exit_2(argv, capsys)
        assert f"{run / 'train.json'}: {words}" in err, (argv, err)


def test_train_json_keys_of_the_wrong_type_are_refused(tiny_run, tmp_path, capsys):
    meta = json.loads((tiny_run / "train.json").read_text())
    for key, bad in (("seed", "a"), ("seed", True), ("env_kwargs", [1]), ("timesteps_done", 1.5)):
        run = _copy_with(tiny_run, tmp_path / key / str(bad), "train.json",
                         json.dumps({**meta, key: bad}).encode())
        err = _exit_2(_commands(run)[0], capsys)
        assert f"train.json: {key} must be" in err, err


@pytest.mark.parametrize(("name", "make", "words"), [
    ("vecnormalize.npz", lambda b: b[:300], "unreadable normalisation statistics"),
    ("vecnormalize.npz", lambda b: b"\x93NUMPY garbage" * 20, "unreadable normalisation"),
    ("params.pt", lambda b: b[: len(b) // 2], "not a weights-only torch file, or truncated"),
    ("params.pt", lambda b: bytes(range(256)) * 4,
     "not a weights-only torch file, or truncated (refused to unpickle anything but tensors"),
    ("params.pt", lambda b: b"", "not a weights-only torch file"),
])
def test_corrupt_weights_or_statistics_are_one_line_naming_the_file(tiny_run, tmp_path, capsys,
                                                                    name, make, words):
    run = _copy_with(tiny_run, tmp_path, name, make((tiny_run / name).read_bytes()))
    for argv in _commands(run):
        err = _exit_2(argv, capsys)
        assert f"{run / name}: {words}" in err, (argv, err)


def test_weights_of_another_architecture_do_not_fit(tiny_run, tmp_path, capsys):
    other = tmp_path / "other"
    train("ppo", "steer_env/Overtaking-v1", other, timesteps=64, eval_every=0, eval_episodes=1,
          overrides={**TINY, "policy_kwargs": {"net_arch": [8]}}, progress=False)
    run = _copy_with(tiny_run, tmp_path, "params.pt", (other / "params.pt").read_bytes())
    err = _exit_2(_commands(run)[0], capsys)
    assert f"{run / 'params.pt'}: the weights do not fit the run's model" in err


@pytest.mark.parametrize(("extra", "words"), [
    (["--env-kwargs", "foo=1"], "env_kwargs (--env-kwargs): LaneChangeEnv.__init__() got an "
                                "unexpected keyword argument 'foo'"),
    (["--env-kwargs", "x=[1"], "--env-kwargs 'x=[1': the value is not valid YAML"),
    (["--hyperparams", "learning_rate=abc"],
     "ppo hyperparameter learning_rate = 'abc' must be a finite number"),
    (["--hyperparams", "gamma=abc"], "ppo hyperparameter gamma = 'abc' must be a finite number"),
    (["--hyperparams", "n_steps=6.5"], "ppo hyperparameter n_steps = 6.5 must be an integer"),
    (["--hyperparams", "normalize_advantage=1"], "normalize_advantage = 1 must be true or false"),
    (["--hyperparams", "policy_kwargs=64"], "policy_kwargs = 64 must be a mapping"),
    (["--checkpoint-every", "0"], "checkpoint_every = 0 is out of range"),
])
def test_bad_train_options_exit_2_naming_the_field(tmp_path, capsys, extra, words):
    err = _exit_2(["train", "--run-dir", str(tmp_path / "r"), "--timesteps", "64",
                   "--no-progress", *extra], capsys)
    assert words in err
    assert not (tmp_path / "r" / "train.json").exists()


def test_key_value_pairs_read_exponents_as_numbers():
    from experiments.cli.rl import parse_pairs

    pairs = parse_pairs(["learning_rate=1e-4", "n=2E3", "name=e5", "train_freq=[1, episode]"],
                        "--hyperparams")
    assert pairs == {"learning_rate": 1e-4, "n": 2000.0, "name": "e5",
                     "train_freq": [1, "episode"]}
    assert load_config("sac", "steer_env/Overtaking-v1",
                       overrides={"train_freq": [1, "episode"]}).algo_kwargs["train_freq"] == [
        1, "episode"]


def test_an_incomplete_run_is_evaluated_with_a_warning(tiny_run, tmp_path):
    meta = json.loads((tiny_run / "train.json").read_text())
    run = _copy_with(tiny_run, tmp_path, "train.json",
                     json.dumps({**meta, "complete": False, "timesteps_total": 1000}).encode())
    done = meta["timesteps_done"]
    with pytest.warns(UserWarning, match=rf"incomplete \({done} of 1000 steps\)"):
        evaluate(run, freeplay_grid=(0.0,), friction_grid=(0.0,), plot=False)


def test_shipped_runs_load_from_their_weights_alone(monkeypatch):
    """Every run in results/agents: pickle-free files only, and its policy loads through
    ``torch.load(weights_only=True)`` and ``np.load(allow_pickle=False)``."""
    from pathlib import Path

    import numpy as np
    import torch

    from agents.policy_io import acting_policy

    loads: list[tuple[str, object]] = []
    torch_load, np_load = torch.load, np.load

    def checked_torch_load(*args, **kwargs):
        loads.append(("torch", kwargs.get("weights_only")))
        return torch_load(*args, **kwargs)

    def checked_np_load(*args, **kwargs):
        loads.append(("numpy", kwargs.get("allow_pickle")))
        return np_load(*args, **kwargs)

    monkeypatch.setattr(torch, "load", checked_torch_load)
    monkeypatch.setattr(np, "load", checked_np_load)
    root = Path(__file__).resolve().parents[1] / "results" / "agents"
    runs = sorted(p for p in root.iterdir() if (p / "train.json").is_file())
    assert len(runs) >= 10
    for run in runs:
        assert not [p for p in run.rglob("*") if p.suffix in (".zip", ".pkl", ".pickle")], run
        meta, _, _ = acting_policy(run)
        assert meta["complete"], run
    assert ("torch", True) in loads and ("numpy", False) in loads
    assert all(flag is True for kind, flag in loads if kind == "torch")
    assert all(flag is False for kind, flag in loads if kind == "numpy")


def test_resuming_a_finished_run_keeps_its_budget(tiny_run, tmp_path):
    """PPO ends on a whole rollout, past a small budget (64 -> 128 steps): ``--resume`` without
    ``--timesteps`` is not 'a budget below the steps done', it finds nothing left to do."""
    run = _copy_with(tiny_run, tmp_path, "curves.csv", (tiny_run / "curves.csv").read_bytes())
    before = json.loads((run / "train.json").read_text())
    assert before["timesteps_total"] < before["timesteps_done"]
    assert main(["train", "--resume", str(run), "--no-progress"]) == 0
    after = json.loads((run / "train.json").read_text())
    assert after["complete"] and after["timesteps_done"] == before["timesteps_done"]


def test_missing_statistics_are_refused_by_every_reader(tiny_run, tmp_path, capsys):
    """Evaluate, resume and render of a run trained with normalisation, without its
    vecnormalize.npz: exit 2 naming the file (never raw observations or fresh statistics)."""
    run = _copy_with(tiny_run, tmp_path, "vecnormalize.npz", b"")
    (run / "vecnormalize.npz").unlink()
    for argv in _commands(run):
        err = _exit_2(argv, capsys)
        assert f"{run / 'vecnormalize.npz'}: missing" in err, (argv, err)


def test_a_foreign_zip_needs_trust_pickle(tmp_path, capsys):
    """SB3's own .zip unpickles parts of itself on load: refused unless --trust-pickle."""
    foreign = tmp_path / "model.zip"
    foreign.write_bytes(b"PK\x05\x06" + bytes(18))  # never opened: refused before loading
    err = _exit_2(["render", "--model", str(foreign), "--out", str(tmp_path / "x.gif")], capsys)
    assert "is an SB3 .zip" in err and "--trust-pickle" in err
    assert sorted(tmp_path.iterdir()) == [foreign]


def test_no_v2_run_changes_the_task():
    """Issue 22: every shipped v2 run trains on its id's task; what a method may switch on
    (nominal training, the residual action, the curriculum via hyperparameters) is a method
    option, never a reward or feasibility keyword; the committed runs' train.json agree."""
    import json

    from agents.shipped import ROOT, V2_RUNS

    task_keys = {"reward_mode", "d_floor_m", "penalty_base", "penalty_progress",
                 "a_y_limit_mps2", "terminate_on_violation", "control_hz", "action_mode",
                 "track", "speed_kmh", "dt"}
    options = {"freeplay_rad", "friction_nm", "residual_signal"}
    assert len(V2_RUNS) >= 60
    for r in V2_RUNS:
        assert r.env_id.endswith("-v2"), r.name
        assert set(r.env_kwargs) <= options and not set(r.env_kwargs) & task_keys, r.name
        meta = ROOT / r.name / "train.json"
        if meta.is_file():
            assert json.loads(meta.read_text())["env_kwargs"] == r.env_kwargs, r.name


def test_building_a_model_leaves_the_runs_config_as_recorded():
    """SB3's SAC writes policy_kwargs["use_sde"] into the dict it is given; build_model hands
    it a copy, so the config train.json records is the YAML's."""
    from agents.policy_io import build_model
    from agents.train import make_training_env

    cfg = load_config("sac", "steer_env/Overtaking-v2", overrides={"n_envs": 1})
    meta = {"algo": "sac", "config": cfg.as_record()}
    venv = make_training_env("steer_env/Overtaking-v2", cfg, seed=0, env_kwargs={})
    try:
        model = build_model(meta, venv, for_training=False)
    finally:
        venv.close()
    assert model.policy_kwargs.get("use_sde") is False
    assert meta["config"] == load_config("sac", "steer_env/Overtaking-v2",
                                         overrides={"n_envs": 1}).as_record()


def test_the_shipped_v2_runs_trained_with_the_committed_hyperparameters():
    """Every committed v2 run's train.json config is what its id's YAML block and the run's
    method overrides give today: a tuned block retrains its runs, never leaves them stale."""
    import json

    from agents.shipped import ROOT, V2_RUNS

    checked = 0
    for r in V2_RUNS:
        meta = ROOT / r.name / "train.json"
        if not meta.is_file():
            continue
        want = load_config(r.algo, r.env_id, overrides=r.overrides or None).as_record()
        got = json.loads(meta.read_text())["config"]
        # records written before build_model copied the config hold the key SB3's off-policy
        # algorithms add to policy_kwargs: the run's own use_sde, which changes nothing
        pk = got.get("policy_kwargs", {})
        if r.algo == "sac" and pk.get("use_sde") == got.get("use_sde", False):
            got["policy_kwargs"] = {k: v for k, v in pk.items() if k != "use_sde"}
        assert got == want, r.name
        checked += 1
    assert checked >= 60
