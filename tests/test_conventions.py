"""The tools as their users run them (issue 24): threads that never oversubscribe, a compile
that announces itself, info dicts every library reads, Gymnasium's conventions (specs with
``max_episode_steps``, ``make_vec``'s keywords, the paper-exact ids under a name of their own
with the old ids as warning aliases), the constrained-MDP mode, and no noise.

The clients themselves run in ``test_readme_snippets.py`` (every README recipe),
``test_torchrl.py``, ``test_rllib.py`` and ``test_rlzoo.py``."""

from __future__ import annotations

import logging
import math
import os
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import steer_env
from steer_env.envs import FAILURE_NAMES, failure_name
from steer_env.envs.config import INFO_FLOAT_KEYS, EnvConfig
from steer_env.envs.ids import ID_NAMES, LEGACY_ALIASES
from steer_env.envs.registry import CURRENT_IDS, MAX_EPISODE_STEPS, env_kwargs, paper_id
from steer_env.physics import layout

ROOT = Path(__file__).resolve().parents[1]
KEYS = [*INFO_FLOAT_KEYS, "failure_code", "is_success"]


def _quiet(fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` and the warnings it raised (messages)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = fn(*args, **kwargs)
    return out, [str(w.message) for w in caught]


# --- threads -------------------------------------------------------------------------------------
def test_every_front_end_is_serial_by_default(monkeypatch):
    from steer_env import threads
    from steer_env.adapters.sb3 import make_sb3_vec_env
    from steer_env.batch import KernelBatch
    from steer_env.simulate import make_run_spec

    monkeypatch.delenv(threads.ENV_VAR, raising=False)
    assert gym.make_vec("steer_env/Overtaking-v2", num_envs=16).unwrapped.num_threads == 1
    assert make_sb3_vec_env("steer_env/Overtaking-v2", n_envs=16).num_threads == 1
    assert KernelBatch([make_run_spec("iso3888-2")] * 16).num_threads == 1
    monkeypatch.setenv(threads.ENV_VAR, "2")
    pool = threads.resolve("auto")
    assert gym.make_vec("steer_env/Overtaking-v2", num_envs=16).unwrapped.num_threads == \
        min(2, max(pool, 1))
    threads.set_default_num_threads(1)  # over the variable (steer-env train --threads 1)
    try:
        assert KernelBatch([make_run_spec("iso3888-2")] * 16).num_threads == 1
    finally:
        threads.set_default_num_threads(None)


def test_a_serial_process_never_starts_numba_threads():
    """The default runs no numba worker thread at all (so nothing spins on a core another
    process needs); num_threads=2 starts numba's pool."""
    code = ("import numpy as np, gymnasium as gym, steer_env\n"
            "import numba.np.ufunc.parallel as p\n"
            "for make in (lambda: gym.make_vec('steer_env/ISO3888-2-v2', num_envs=16),\n"
            "             lambda: steer_env.adapters.sb3.make_sb3_vec_env("
            "'steer_env/ISO3888-2-v2', n_envs=16)):\n"
            "    v = make(); v.reset()\n"
            "    for _ in range(3): v.step(np.zeros((16, 1), np.float32))\n"
            "steer_env.simulate_batch(np.zeros((16, 5)), [steer_env.make_run_spec('iso3888-2')] "
            "* 16, signal_dt=0.01, record=False)\n"
            "print(p._is_initialized)\n"
            "v = gym.make_vec('steer_env/ISO3888-2-v2', num_envs=16, num_threads=2)\n"
            "v.reset(seed=0); v.step(np.zeros((16, 1), np.float32))\n"
            "print(p._is_initialized)\n")
    code = code.replace("import numpy as np, gymnasium as gym, steer_env",
                        "import numpy as np, gymnasium as gym, steer_env, "
                        "steer_env.adapters.sb3")
    env = {k: v for k, v in os.environ.items() if k != "STEER_ENV_NUM_THREADS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env).stdout.split()
    import numba

    assert out == ["False", "True" if numba.config.NUMBA_NUM_THREADS > 1 else "False"]


# --- the first-use compile -----------------------------------------------------------------------
def test_the_compile_notice_logs_ours_once_per_top_level_compile(caplog, monkeypatch):
    """numba's compile events: one line when one of steer_env's functions starts compiling
    from a top-level call (a callee compiled inside it adds none), one when it ends; other
    modules' compiles and cache loads are silent."""
    from numba import njit

    from steer_env import compile_notice

    compile_notice.install()
    monkeypatch.setitem(compile_notice._STATE, "announced", False)

    ns = {"__name__": "steer_env.fake", "njit": njit}  # functions of a steer_env module
    exec("@njit\ndef inner(x):\n    return x + 1.0\n\n"
         "@njit\ndef outer(x):\n    return inner(x) * 2.0\n", ns)
    other = {"__name__": "someone_else", "njit": njit}
    exec("@njit\ndef foreign(x):\n    return x - 1.0\n", other)
    outer_j, foreign_j = ns["outer"], other["foreign"]
    with caplog.at_level(logging.WARNING, logger="steer_env"):
        assert outer_j(1.0) == 4.0 and foreign_j(1.0) == 0.0
        assert outer_j(2.0) == 6.0  # compiled already: nothing
    lines = [r.getMessage() for r in caplog.records if r.name == "steer_env"]
    assert len(lines) == 2, lines
    assert lines[0].startswith("steer_env: compiling the numba kernel (outer, first use")
    assert "steer-env warmup" in lines[0] and lines[1].startswith("steer_env: compiled in ")
    ns2 = {"__name__": "steer_env.fake2", "njit": njit}
    exec("@njit\ndef later(x):\n    return x * 3.0\n", ns2)
    with caplog.at_level(logging.WARNING, logger="steer_env"):
        assert ns2["later"](1.0) == 3.0
    lines = [r.getMessage() for r in caplog.records if r.name == "steer_env"][2:]
    assert lines[0] == "steer_env: compiling later (first use: up to a minute or two)", lines


def test_the_first_use_message_appears_from_an_empty_cache():
    """A fresh process with an empty numba cache (``NUMBA_CACHE_DIR``) says that it compiles;
    the next one, loading the cache, says nothing."""
    code = ("import steer_env as se\nfrom steer_env.batch import KernelBatch\n"
            "KernelBatch([se.make_run_spec('iso3888-2')])\n")
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        first = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                               check=True, env=env).stderr
        again = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                               check=True, env=env).stderr
    assert "steer_env: compiling the numba kernel (init_serial, first use" in first, first
    assert "steer_env: compiled in" in first and cache in first
    assert "compiling" not in again, again


def test_warmup_runs_every_entry_point_and_the_command_exists(capsys):
    from experiments.cli import main
    from steer_env.warmup import steps, warmup

    assert len(steps(threaded=True)) == len(steps()) + 1
    assert warmup(out=None) > 0.0
    assert main(["warmup"]) == 0
    out = capsys.readouterr().out
    assert "steer_env warmup: done in" in out and "simulate_batch" in out


# --- info dicts ----------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", ["steer_env/Overtaking-v2", "steer_env/ISO3888-2-Paper-v0",
                                    "steer_env/ISO3888-2-Torque-v2"])
def test_info_is_numpy_scalars_with_the_same_keys_everywhere(env_id):
    from steer_env.adapters.sb3 import make_sb3_vec_env

    env = gym.make(env_id)
    _, info = env.reset(seed=0)
    infos = [info]
    env.action_space.seed(0)
    done = False
    while not done:
        _, _, term, trunc, info = env.step(env.action_space.sample())
        infos.append(info)
        done = term or trunc
        if not done:  # the running criterion: finite while the episode runs
            assert math.isfinite(info["jw"])
    for info in infos:
        assert list(info) == KEYS
        assert all(type(info[k]) is np.float64 for k in INFO_FLOAT_KEYS)
        assert type(info["failure_code"]) is np.int64 and type(info["is_success"]) is np.bool_
    assert failure_name(infos[-1]["failure_code"]) in FAILURE_NAMES.values()
    native = gym.make_vec(env_id, num_envs=2)
    sync = gym.make_vec(env_id, num_envs=2, vectorization_mode="sync")
    for v in (native, sync):
        _, vi = v.reset(seed=0)
        _, *_, vi = v.step(v.action_space.sample())
        assert sorted(k for k in vi if not k.startswith("_")) == sorted(KEYS)
        assert all(vi[k].dtype != object for k in KEYS if k != "is_success" or v is native)
    sb3 = make_sb3_vec_env(env_id, n_envs=2, seed=0)
    sb3.reset()
    _, _, _, sb3_infos = sb3.step(np.zeros((2, 1), np.float32))
    assert [k for k in sb3_infos[0] if k in KEYS] == KEYS


def test_failure_code_names_the_cause_where_failure_was():
    env = gym.make("steer_env/ISO3888-2-Paper-v0", freeplay_rad=0.0, friction_nm=0.0)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, info = env.step(np.zeros(1, np.float32))
        done = term or trunc
    assert "failure" not in info
    assert info["failure_code"] == layout.FAIL_BOUNDARY
    assert failure_name(info["failure_code"]) == "boundary"
    assert env.unwrapped.FAILURE_NAMES is FAILURE_NAMES


# --- Gymnasium conventions -----------------------------------------------------------------------
@pytest.mark.parametrize("env_id", CURRENT_IDS)
def test_specs_hold_the_envs_own_time_limit(env_id):
    spec = gym.spec(env_id)
    cfg = EnvConfig.from_kwargs(env_kwargs(env_id))
    assert spec.max_episode_steps == MAX_EPISODE_STEPS[env_id] == cfg.max_episode_steps
    env = gym.make(env_id)
    kb = env.unwrapped.core.kb
    # the kernel ends a run at the first substep with t >= its time limit
    assert math.ceil((kb.P[0, layout.P_TMAX] - 1e-9) / cfg.control_dt) == spec.max_episode_steps
    assert isinstance(env, gym.wrappers.TimeLimit) or any(
        isinstance(w, gym.wrappers.TimeLimit) for w in _wrappers(env))


def _wrappers(env):
    while isinstance(env, gym.Wrapper):
        yield env
        env = env.env


def test_the_time_limit_wrapper_and_the_env_truncate_on_the_same_step():
    env = gym.make("steer_env/Overtaking-v2", max_episode_steps=3)  # a TimeLimit of 3 steps
    env.reset(seed=0)
    flags = [env.step(np.zeros(1, np.float32))[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]
    # the env's own limit at the id's speed equals the spec's: a longer TimeLimit never acts
    raw = env.unwrapped
    assert raw.max_episode_steps == gym.spec("steer_env/Overtaking-v2").max_episode_steps


def test_a_shorter_time_limit_than_the_configuration_warns_once():
    env, msgs = _quiet(gym.make, "steer_env/ISO3888-2-v2", speed_kmh=30.0)
    _, msgs = _quiet(env.reset, seed=0)
    assert any("max_episode_steps=74" in m for m in msgs), msgs
    _, msgs = _quiet(env.reset, seed=1)
    assert not msgs  # once
    for kwargs in ({"max_episode_steps": -1}, {"max_episode_steps": 74}, {}):
        speed = {"speed_kmh": 30.0} if kwargs else {}
        env = gym.make("steer_env/ISO3888-2-v2", **speed, **kwargs)
        _, msgs = _quiet(env.reset, seed=0)
        assert not msgs, (kwargs, msgs)


def test_native_vector_env_takes_max_episode_steps_as_sync_does():
    native = gym.make_vec("steer_env/ISO3888-1-v2", num_envs=3, max_episode_steps=4)
    sync = gym.make_vec("steer_env/ISO3888-1-v2", num_envs=3, vectorization_mode="sync",
                        max_episode_steps=4)
    assert native.unwrapped.core.max_episode_steps == 4
    rng = np.random.default_rng(0)
    o1, _ = native.reset(seed=5)
    o2, _ = sync.reset(seed=5)
    assert np.array_equal(o1, o2)
    truncations = 0
    for _ in range(14):
        a = rng.uniform(-1, 1, (3, 1)).astype(np.float32)
        r1, r2 = native.step(a), sync.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            assert np.array_equal(x, y)
        truncations += int(r1[3].sum())
    assert truncations >= 3
    # make_vec passes the spec's max_episode_steps to the vector entry point
    assert gym.make_vec("steer_env/ISO3888-1-v2", num_envs=2).unwrapped.core.max_episode_steps \
        == MAX_EPISODE_STEPS["steer_env/ISO3888-1-v2"]


def test_make_vec_renders_and_refuses_what_gymnasium_refuses_with_the_mode_that_works():
    pytest.importorskip("pygame", reason="rendering needs the render extra")
    venv = gym.make_vec("steer_env/Overtaking-v2", num_envs=3, render_mode="rgb_array")
    venv.reset(seed=0)
    frames = venv.render()
    assert isinstance(frames, tuple) and len(frames) == 3
    assert all(f.dtype == np.uint8 and f.ndim == 3 for f in frames)
    single = gym.make("steer_env/Overtaking-v2", render_mode="rgb_array")
    single.reset(seed=0)
    assert np.array_equal(frames[0], single.render())  # sub-env 0 is the single env seeded 0
    venv.close()
    with pytest.raises(ValueError, match="HumanRendering"):
        gym.make_vec("steer_env/Overtaking-v2", num_envs=2, render_mode="human")
    for kwargs in ({"wrappers": [gym.wrappers.ClipAction]}, {"vector_kwargs": {"copy": False}}):
        with pytest.raises(gym.error.Error):
            gym.make_vec("steer_env/Overtaking-v2", num_envs=2, **kwargs)
        v = gym.make_vec("steer_env/Overtaking-v2", num_envs=2, vectorization_mode="sync",
                         **kwargs)
        assert isinstance(v, gym.vector.SyncVectorEnv)


def test_paper_ids_make_without_warnings_and_the_old_ids_alias_them():
    for track in steer_env.tracks.TRACK_NAMES:
        new = paper_id(track)
        assert new == f"steer_env/{ID_NAMES[track]}-Paper-v0"
        env, msgs = _quiet(gym.make, new)
        assert not msgs, msgs
        old = next(o for o, n in LEGACY_ALIASES.items() if n == new)
        alias, msgs = _quiet(gym.make, old)
        assert any(isinstance(m, str) and new in m and "alias" in m for m in msgs), msgs
        assert env_kwargs(old) == env_kwargs(new)
        assert gym.spec(old).max_episode_steps == gym.spec(new).max_episode_steps
        # the same env, bitwise
        o1, _ = env.reset(seed=3)
        o2, _ = alias.reset(seed=3)
        assert np.array_equal(o1, o2)
        rng = np.random.default_rng(0)
        for _ in range(40):
            a = rng.uniform(-1, 1, 1).astype(np.float32)
            s1, s2 = env.step(a), alias.step(a)
            assert np.array_equal(s1[0], s2[0]) and s1[1:4] == s2[1:4]
            if s1[2] or s1[3]:
                break
    _, msgs = _quiet(gym.make_vec, "steer_env/Overtaking-v0", num_envs=2)
    assert any("steer_env/Overtaking-Paper-v0" in m for m in msgs)


def test_nothing_we_ship_names_a_legacy_id():
    """The packages, benchmarks and recipes use the current ids; the aliases live in
    ``steer_env/envs/ids.py`` alone."""
    hits = []
    for pkg in ("steer_env", "baselines", "agents", "experiments", "benchmarks", "recipes"):
        for path in (ROOT / pkg).rglob("*.py"):
            if path.name == "ids.py":
                continue
            text = path.read_text(encoding="utf-8")
            hits += [f"{path.relative_to(ROOT)}: {old}" for old in LEGACY_ALIASES if old in text]
    assert hits == []
    from baselines.rollout import grid_env_id

    assert grid_env_id("overtaking") == "steer_env:steer_env/Overtaking-Paper-v0"


def test_convenience_defaults_are_v2():
    import inspect

    from agents.train import train
    from steer_env.adapters.sb3 import make_sb3_vec_env

    assert inspect.signature(make_sb3_vec_env).parameters["env_id"].default == \
        "steer_env/ISO3888-2-v2"
    assert inspect.signature(train).parameters["env_id"].default == "steer_env/Overtaking-v2"
    assert make_sb3_vec_env().config == EnvConfig.from_kwargs(env_kwargs("steer_env/ISO3888-2-v2"))


# --- the constrained-MDP mode --------------------------------------------------------------------
def _straight(env_id: str, **kwargs) -> tuple[float, dict]:
    env = gym.make(env_id, freeplay_rad=0.0, friction_nm=0.0, **kwargs)
    env.reset(seed=0)
    ret, done = 0.0, False
    while not done:
        _, r, term, trunc, info = env.step(np.zeros(1, np.float32))
        ret += r
        done = term or trunc
    return ret, info


def test_without_termination_the_reward_option_decides_and_none_warns():
    """Overtaking straight ahead leaves the lane through the corridor's cones. CMDP mode:
    no penalty (it returns more than the optimum's -Jw): a warning unless said so;
    penalize_violation=True: the penalty once, the ordering of successes over violations."""
    env_id = "steer_env/Overtaking-v1"
    (ret_cmdp, info), msgs = _quiet(_straight, env_id, terminate_on_violation=False)
    assert ret_cmdp > -1.95 and not info["is_success"]  # better than the optimum: the footgun
    assert any("constrained-MDP mode" in m and "penalize_violation" in m for m in msgs)
    (ret_cmdp2, _), msgs = _quiet(_straight, env_id, terminate_on_violation=False,
                                  penalize_violation=False)
    assert ret_cmdp2 == ret_cmdp and not any("constrained-MDP" in m for m in msgs)
    ret_term, _ = _straight(env_id)
    (ret_pen, info), msgs = _quiet(_straight, env_id, terminate_on_violation=False,
                                   penalize_violation=True)
    assert not any("constrained-MDP" in m for m in msgs)
    bound = gym.make(env_id).unwrapped.success_bound
    assert ret_pen < -bound and ret_term < -bound  # below every successful episode's return
    assert ret_pen == pytest.approx(ret_term, rel=0.01)
    assert failure_name(info["failure_code"]) == "boundary" and info["t_s"] > 10.0  # went on
    for env_id in ("steer_env/Overtaking-v2", "steer_env/ISO3888-2-v2"):
        ret, _ = _straight(env_id, terminate_on_violation=False, penalize_violation=True)
        assert ret < -gym.make(env_id).unwrapped.success_bound
    with pytest.raises(ValueError, match="penalize_violation"):
        EnvConfig(penalize_violation="yes")


def test_defaults_and_terminating_episodes_are_unchanged_by_the_option():
    for env_id in ("steer_env/Overtaking-v2", "steer_env/Overtaking-Paper-v0"):
        a, ia = _straight(env_id)
        b, ib = _straight(env_id, penalize_violation=True)  # ignored when terminating
        assert a == b and ia["t_s"] == ib["t_s"]


# --- noise ---------------------------------------------------------------------------------------
def test_help_never_shows_a_second_default():
    from experiments.cli import COMMANDS

    for command in COMMANDS:
        res = subprocess.run([sys.executable, "-m", "experiments", command, "--help"],
                             capture_output=True, text=True, check=True,
                             env={**os.environ, "COLUMNS": "400"})
        for line in res.stdout.splitlines():
            assert "(default: None)" not in line, (command, line)
            assert line.count("default:") <= 1, (command, line)


def test_headless_human_render_prints_no_xdg_error():
    pytest.importorskip("pygame", reason="rendering needs the render extra")
    code = ("import gymnasium as gym, numpy as np, steer_env\n"
            "e = gym.make('steer_env/Overtaking-v2', render_mode='human')\n"
            "e.reset(seed=0); e.step(np.zeros(1, np.float32)); e.close()\n"
            "f = gym.make('steer_env/Overtaking-v2', render_mode='rgb_array')\n"
            "f.reset(seed=0); print(f.render().shape)\n")
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER", "XDG_RUNTIME_DIR")}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env)
    assert "XDG_RUNTIME_DIR" not in res.stderr, res.stderr
    assert "without a display" in res.stderr  # our one warning instead
    assert res.stdout.strip() == "(300, 900, 3)"


def test_acting_on_a_shipped_run_warns_nothing():
    """Loading a run to act (``steer-env evaluate``, the grid) built PPO on one sub-env, and
    SB3 warned that n_steps * 1 is no multiple of the batch size, twice a command."""
    pytest.importorskip("stable_baselines3")
    from agents.policy_io import acting_policy

    run = ROOT / "results" / "agents" / "ppo_overtaking_v2_s0"
    (meta, policy, _), msgs = _quiet(acting_policy, run)
    assert not [m for m in msgs if "mini-batch" in m], msgs
    assert policy(np.zeros(40, np.float32)).shape == (1,)
    assert meta["env_id"] == "steer_env/Overtaking-v2"
