"""README's "Use it from your RL library" snippets, extracted from README.md by their
``<!-- snippet: NAME; test: A -> B; ... -->`` markers and run with only the listed
replacements (tiny budgets), so the README and these tests cannot drift apart."""

from __future__ import annotations

import math
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from steer_env.envs.config import failure_name

ROOT = Path(__file__).resolve().parents[1]
MARKER = re.compile(r"<!-- snippet: ([\w-]+)(?:; test: (.*?))? -->\n```(\w+)\n(.*?)```", re.S)


def snippets() -> dict[str, tuple[str, str]]:
    """{name: (language, code with the marker's test replacements applied)}."""
    out = {}
    for name, rules, lang, code in MARKER.findall((ROOT / "README.md").read_text()):
        for rule in filter(None, (r.strip() for r in (rules or "").split(";"))):
            old, new = (x.strip() for x in rule.split(" -> "))
            assert old in code, f"snippet {name}: {old!r} is not in its code"
            code = code.replace(old, new)
        out[name] = (lang, code)
    return out


SNIPPETS = snippets()


def _run(name: str) -> dict[str, Any]:
    lang, code = SNIPPETS[name]
    assert lang == "python"
    ns: dict[str, Any] = {"__name__": f"readme_{name}"}
    exec(compile(code, f"README.md:{name}", "exec"), ns)
    return ns


def test_every_library_has_a_marked_snippet():
    assert sorted(SNIPPETS) == ["cleanrl", "gymnasium", "gymnasium-vector", "rl-zoo3", "rllib",
                                "sb3", "torchrl"]


def test_gymnasium_snippet():
    ns = _run("gymnasium")
    assert ns["done"] and ns["info"]["freeplay_rad"] == 0.05
    assert not ns["info"]["is_success"] and math.isinf(ns["info"]["jw"])
    assert failure_name(ns["info"]["failure_code"]) == "boundary"  # as the snippet's comment says
    # the replay: the same episode parameters
    assert ns["env"].unwrapped.get_params() == {k: ns["info"][k] for k in ns["PARAM_NAMES"]}
    assert ns["obs"].shape == (64, 40) and type(ns["venv"].unwrapped).__name__ == \
        "LaneChangeVectorEnv"


def test_gymnasium_vector_snippet(tmp_path, monkeypatch):
    pytest.importorskip("moviepy", reason="RecordVideo needs moviepy")
    pytest.importorskip("pygame", reason="rendering needs the render extra")
    monkeypatch.chdir(tmp_path)
    ns = _run("gymnasium-vector")
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
    assert type(ns["sync"]).__name__ == "SyncVectorEnv"


def test_sb3_snippet():
    pytest.importorskip("stable_baselines3")
    ns = _run("sb3")
    assert ns["model"].num_timesteps == 16 * 256  # one rollout of the tiny budget
    assert np.isfinite(ns["venv"].ret_rms.var).all()


def _commands(code: str) -> list[list[str]]:
    """A bash block's command lines (continuations joined), split as the shell would."""
    return [shlex.split(line) for line in code.replace("\\\n", " ").splitlines()
            if line.strip()]


def test_rl_zoo3_snippet(tmp_path):
    """Each command of the bash block (with the ISO 3888-1 id, so rl-zoo3 also builds the
    curriculum callback from our YAML) in a fresh directory, from a source checkout:
    train, enjoy, and record_video through the Python line that imports steer_env."""
    pytest.importorskip("rl_zoo3", reason="rl_zoo3 is not installed (pip install "
                        "'steer-env[zoo]')")
    lang, code = SNIPPETS["rl-zoo3"]
    assert lang == "bash"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "SDL_VIDEODRIVER": "dummy",
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    outs = []
    for argv in _commands(code.replace("agents/hyperparams/", f"{ROOT}/agents/hyperparams/")):
        assert argv[0] == "python" and argv[1] in ("-m", "-c")
        res = subprocess.run([sys.executable, *argv[1:]], cwd=tmp_path, env=env,
                             capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
        outs.append(res.stdout + res.stderr)
    train, enjoy, video = outs
    assert "env_kwargs={'freeplay_rad': 0.05, 'friction_nm': 4.05}" in train
    assert "Normalization activated: {'norm_obs': False, 'norm_reward': True" in train
    # SB3's logger table: the "curriculum/" group with the callback's gate widening of 1 m
    assert "curriculum/" in train and re.search(r"\|\s+gate_widen_m\s+\|\s+1\s+\|", train)
    assert (tmp_path / "logs/ppo/steer_env-ISO3888-1-v2_1/steer_env-ISO3888-1-v2.zip").is_file()
    assert "Loading running average" in enjoy  # the run's VecNormalize statistics
    assert "Success rate:" in enjoy and "Mean reward" in enjoy
    assert "XDG_RUNTIME_DIR" not in enjoy + video
    assert list((tmp_path / "videos").glob("*.mp4")), video[-2000:]


def cleanrl_script(dest: Path) -> Path:
    """CleanRL's ``ppo_continuous_action.py`` at its HEAD, into ``dest/cleanrl/``: from
    ``$CLEANRL_DIR`` (a checkout), ``$CLEANRL_GIT_DIR`` (a clone's git directory: its HEAD), or
    GitHub's master branch; skips only when none of them can be read (no network)."""
    path = dest / "cleanrl" / "ppo_continuous_action.py"
    path.parent.mkdir(parents=True)
    if os.environ.get("CLEANRL_DIR"):
        path.write_text((Path(os.environ["CLEANRL_DIR"]) / "cleanrl" / path.name).read_text())
    elif os.environ.get("CLEANRL_GIT_DIR"):
        path.write_text(subprocess.run(
            ["git", "--git-dir", os.environ["CLEANRL_GIT_DIR"], "show",
             "HEAD:cleanrl/ppo_continuous_action.py"], capture_output=True, text=True,
            check=True).stdout)
    else:
        import urllib.request

        try:
            with urllib.request.urlopen(CLEANRL_URL, timeout=30) as r:
                path.write_bytes(r.read())
        except OSError as exc:
            pytest.skip(f"CleanRL's script is not reachable ({exc}); set CLEANRL_DIR or "
                        "CLEANRL_GIT_DIR to a clone")
    return path


CLEANRL_URL = ("https://raw.githubusercontent.com/vwxyzjn/cleanrl/master/cleanrl/"
               "ppo_continuous_action.py")


def test_cleanrl_snippet(tmp_path):
    """CleanRL's own script at its HEAD, with our patch (two lines of Gymnasium 1.x), run for
    a few thousand steps on the snippet's command line: its episode returns are printed and
    finite."""
    pytest.importorskip("tyro", reason="CleanRL's script needs tyro (the test extra)")
    pytest.importorskip("torch")
    lang, code = SNIPPETS["cleanrl"]
    assert lang == "bash"
    script = cleanrl_script(tmp_path)
    patch = ROOT / "recipes" / "cleanrl_ppo_continuous_action.patch"
    res = subprocess.run(["git", "apply", "-p1", str(patch)], cwd=tmp_path, capture_output=True,
                         text=True)
    assert res.returncode == 0, f"the patch no longer applies to CleanRL's HEAD: {res.stderr}"
    commands = _commands(code)
    assert any(c[:2] == ["git", "apply"] and c[2].endswith(patch.name) for c in commands)
    (run,) = [c for c in commands if c[0] == "python"]
    assert run[1] == "cleanrl/ppo_continuous_action.py" and script.is_file()
    env = {**os.environ, "OMP_NUM_THREADS": "1",
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    res = subprocess.run([sys.executable, *run[1:]], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=900)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    returns = [float(m) for m in re.findall(r"episodic_return=(\S+)", res.stdout)]
    assert returns and all(np.isfinite(returns)), res.stdout[-2000:]
    assert "SPS:" in res.stdout


def test_rllib_snippet():
    pytest.importorskip("ray.rllib", reason="ray[rllib] is not installed (pip install "
                        "'steer-env[dist]')")
    ns = _run("rllib")
    assert ns["result"]["env_runners"]["num_env_steps_sampled"] >= 200
    assert "register_rllib_envs" not in SNIPPETS["rllib"][1]  # the module:EnvId form alone


def test_torchrl_snippet():
    pytest.importorskip("torchrl", reason="torchrl is not installed (pip install "
                        "'steer-env[torchrl]')")
    ns = _run("torchrl")
    import torch

    rollout = ns["rollout"]
    assert rollout["next", "done"][-1].item()
    assert rollout["next", "is_success"].dtype == torch.bool
    assert rollout["next", "failure_code"].dtype == torch.int64
    assert rollout["next", "jw"].dtype == torch.float64
    assert ns["penv"].batch_size == (4,) and ns["venv"].batch_size == (4,)
