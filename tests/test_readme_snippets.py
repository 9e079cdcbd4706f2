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
    assert sorted(SNIPPETS) == ["cleanrl", "gymnasium", "rl-zoo3", "rllib", "sb3", "torchrl"]


def test_gymnasium_snippet():
    ns = _run("gymnasium")
    assert ns["done"] and ns["info"]["freeplay_rad"] == 0.05
    assert ns["info"]["is_success"] is False and math.isinf(ns["info"]["jw"])
    assert failure_name(ns["info"]["failure_code"]) == "boundary"  # as the snippet's comment says
    assert ns["obs"].shape == (64, 40) and type(ns["venv"].unwrapped).__name__ == \
        "LaneChangeVectorEnv"


def test_sb3_snippet():
    pytest.importorskip("stable_baselines3")
    ns = _run("sb3")
    assert ns["model"].num_timesteps == 16 * 256  # one rollout of the tiny budget
    assert np.isfinite(ns["venv"].ret_rms.var).all()


def test_cleanrl_snippet(capsys):
    pytest.importorskip("torch")
    ns = _run("cleanrl")
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split(":")[0] for ln in lines] == ["iteration 0", "iteration 1"]
    assert ns["finished"] and all(np.isfinite(ns["finished"]))
    assert np.isfinite(ns["loss"].item())


def test_rl_zoo3_snippet(tmp_path):
    """Each command of the bash block (with the ISO 3888-1 id, so rl-zoo3 also builds the
    curriculum callback from our YAML) in a fresh directory, from a source checkout."""
    pytest.importorskip("rl_zoo3", reason="rl_zoo3 is not installed (pip install "
                        "'steer-env[zoo]')")
    lang, code = SNIPPETS["rl-zoo3"]
    assert lang == "bash"
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    outs = []
    for line in code.replace("\\\n", " ").splitlines():
        argv = shlex.split(line.replace("agents/hyperparams/", f"{ROOT}/agents/hyperparams/"))
        assert argv[:2] == ["python", "-m"]
        res = subprocess.run([sys.executable, *argv[1:]], cwd=tmp_path, env=env,
                             capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
        outs.append(res.stdout)
    train, enjoy = outs
    assert "env_kwargs={'freeplay_rad': 0.05, 'friction_nm': 4.05}" in train
    assert "Normalization activated: {'norm_obs': False, 'norm_reward': True" in train
    # SB3's logger table: the "curriculum/" group with the callback's gate widening of 1 m
    assert "curriculum/" in train and re.search(r"\|\s+gate_widen_m\s+\|\s+1\s+\|", train)
    assert (tmp_path / "logs/ppo/steer_env-ISO3888-1-v1_1/steer_env-ISO3888-1-v1.zip").is_file()
    assert "Loading running average" in enjoy  # the run's VecNormalize statistics
    assert "Success rate:" in enjoy and "Mean reward" in enjoy


def test_rllib_snippet():
    pytest.importorskip("ray.rllib", reason="ray[rllib] is not installed (pip install "
                        "'steer-env[dist]')")
    ns = _run("rllib")
    assert ns["result"]["env_runners"]["num_env_steps_sampled"] >= 200


def test_torchrl_snippet():
    pytest.importorskip("torchrl", reason="torchrl is not installed (pip install "
                        "'steer-env[torchrl]')")
    ns = _run("torchrl")
    assert ns["rollout"]["next", "done"][-1].item()
    assert ns["venv"].batch_size == (4,)
