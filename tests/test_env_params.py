"""Episode parameters (issue 8 item 3, issue 10 item 3): one table, info keys = reset options,
get_params / set_params on every front end, the visible context, the uncertainty set; and the
SB3 adapter's attributes and frames (issue 8 item 6)."""

import copy
import pickle
from dataclasses import fields

import gymnasium as gym
import numpy as np
import pytest

import steer_env  # noqa: F401  (registers the ids)
from steer_env.envs import EpisodeParams, UncertaintySet
from steer_env.envs.config import EnvConfig
from steer_env.envs.episode import DRAWN_PARAMS, FAST_COLUMNS
from steer_env.physics import layout
from steer_env.quantities import EPISODE_PARAMS, PARAM_NAMES

ID = "steer_env/ISO3888-2-v1"


def rollout(env, options=None, seed=0, n=8):
    obs, info = env.reset(seed=seed, options=options)
    out = [obs]
    for k in range(n):
        obs, _, term, trunc, info = env.step(np.array([0.3 * np.sin(k)], dtype=np.float32))
        out.append(obs)
        if term or trunc:
            break
    return np.array(out), info


def test_the_table_drives_the_dataclass_options_info_and_kernel_columns():
    assert tuple(f.name for f in fields(EpisodeParams)) == PARAM_NAMES
    env = gym.make(ID)
    _, info = env.reset(seed=0)
    assert set(PARAM_NAMES) <= set(info)
    assert "friction_kinetic_nm" not in info  # one name: the reset option's
    cols = dict(FAST_COLUMNS)
    assert cols[PARAM_NAMES.index("freeplay_rad")] == layout.P_FREEPLAY
    assert cols[PARAM_NAMES.index("friction_nm")] == layout.P_MK
    cfg = EnvConfig(freeplay_rad=0.01, friction_range_nm=(1.0, 2.0), speed_range_kmh=(30, 50))
    for p in EPISODE_PARAMS:  # every keyword the table names exists
        for name in (p.fixed_field, p.range_field):
            assert name is None or hasattr(cfg, name)
    # the draw plan reads each drawn parameter's keywords, in the table's order
    plan = cfg.draw_plan
    assert plan.fixed == tuple(getattr(cfg, p.fixed_field) for p in DRAWN_PARAMS)
    assert plan.ranges == tuple(getattr(cfg, p.range_field) for p in DRAWN_PARAMS)


@pytest.mark.parametrize("kwargs", [
    {},
    {"freeplay_range_rad": (0.0, 0.1), "friction_range_nm": (0.0, 8.1)},
    {"freeplay_range_rad": (0.01, 0.2), "friction_nm": 3.0, "speed_range_kmh": (40.0, 70.0),
     "friction_static_ratio": 1.7},
    {"friction_range_nm": (10.0, 250.0), "friction_static_ratio": 2.0},  # up to the 500 Nm cap
])
def test_the_vectorised_draw_is_the_per_episode_draw(kwargs):
    from steer_env.envs.episode import draw_episodes, draw_values

    cfg = EnvConfig.from_kwargs(kwargs)
    a = [np.random.default_rng(s) for s in range(40)]
    b = [np.random.default_rng(s) for s in range(40)]
    for _ in range(3):  # later episodes of the same generators too
        one = np.array([draw_values(r, cfg.draw_plan) for r in a])
        many = draw_episodes(b, cfg.draw_plan)
        assert many.dtype == np.float64 and np.array_equal(one, many)
    assert all(x.bit_generator.state == y.bit_generator.state for x, y in zip(a, b, strict=True))
    if "friction_static_ratio" in kwargs:
        fr, st = (PARAM_NAMES.index(k) for k in ("friction_nm", "friction_static_nm"))
        assert np.all(many[:, st] >= many[:, fr]) and np.all(many[:, st] <= 500.0)
        assert np.any(many[:, st] > many[:, fr])


def test_info_entries_replay_the_episode_as_reset_options():
    """reset(options={k: info[k]}) with another seed gives the same episode."""
    env = gym.make(ID, speed_range_kmh=(35.0, 45.0), friction_static_ratio=1.5)
    a, info = rollout(env, seed=3)
    params = {k: info[k] for k in PARAM_NAMES}
    b, info_b = rollout(env, options=params, seed=99)
    np.testing.assert_array_equal(a, b)
    assert {k: info_b[k] for k in PARAM_NAMES} == params


def test_set_params_is_checked_at_once_and_pins_later_episodes():
    env = gym.make(ID)
    u = env.unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        u.get_params()
    with pytest.raises(ValueError, match=r"freeplay_rad = 5.0 is out of range.*\[0.0, 0.5\]"):
        u.set_params(freeplay_rad=5.0)
    with pytest.raises(ValueError, match="freeplay_rad must be a number"):
        u.set_params(freeplay_rad="x")
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['friction_kinetic_nm'\]"):
        u.set_params(friction_kinetic_nm=1.0)
    u.set_params(freeplay_rad=0.07, friction_nm=2.0)
    env.reset(seed=0)
    assert u.get_params()["freeplay_rad"] == 0.07 and u.get_params()["friction_nm"] == 2.0
    env.reset()
    assert u.get_params()["freeplay_rad"] == 0.07  # pinned for every later episode
    env.reset(options={"freeplay_rad": 0.01})
    assert u.get_params()["freeplay_rad"] == 0.01  # a reset option wins for one episode
    u.set_params(freeplay_rad=None)
    drawn = {env.reset()[1]["freeplay_rad"] for _ in range(4)}
    assert len(drawn) == 4 and u.get_params()["friction_nm"] == 2.0


def test_a_bad_static_friction_names_its_limits():
    env = gym.make(ID)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"friction_static_nm = -1 is out of range: allowed "
                                         r"\[0.0, 500.0\]"):
        env.reset(options={"friction_static_nm": -1})
    with pytest.raises(ValueError, match="below the episode's kinetic friction friction_nm"):
        env.reset(options={"friction_nm": 3.0, "friction_static_nm": 2.0})


def test_vector_env_get_and_set_params():
    venv = gym.make_vec(ID, num_envs=3, vectorization_mode="vector_entry_point")
    u = venv.unwrapped
    u.set_params(freeplay_rad=[0.0, 0.05, 0.1], speed_kmh=42.0)
    with pytest.raises(ValueError, match="expected 1 or num_envs = 3"):
        u.set_params(friction_nm=[1.0, 2.0])
    with pytest.raises(ValueError, match=r"friction_nm = 900.0 is out of range"):
        u.set_params(friction_nm=[1.0, 2.0, 900.0])
    _, info = venv.reset(seed=0)
    p = u.get_params()
    np.testing.assert_array_equal(p["freeplay_rad"], [0.0, 0.05, 0.1])
    np.testing.assert_array_equal(p["speed_kmh"], [42.0] * 3)
    np.testing.assert_array_equal(p["friction_nm"], info["friction_nm"])
    assert np.all(p["friction_nm"] != 900.0)  # the refused call pinned nothing


def test_the_visible_context_is_the_episode_parameters_alone():
    env = gym.make(ID, observe_context=True, speed_range_kmh=(35.0, 45.0))
    u = env.unwrapped
    names = u.observation_names
    assert names[-4:] == [f"context_{k}" for k in PARAM_NAMES]
    assert "phi_rad" not in names  # no hidden state: that is privileged's
    obs, info = env.reset(seed=1)
    ctx = obs[-4:] * u.observation_scale[-4:]
    np.testing.assert_allclose(ctx, [info[k] for k in PARAM_NAMES], rtol=1e-6)
    for _ in range(3):
        nxt = env.step(np.array([0.1], dtype=np.float32))[0]
        np.testing.assert_array_equal(nxt[-4:], obs[-4:])  # constant over the episode
    assert env.observation_space.contains(obs)
    plain = gym.make(ID)
    assert plain.observation_space.shape[0] == env.observation_space.shape[0] - 4
    from gymnasium.utils.env_checker import check_env

    check_env(gym.make(ID, observe_context=True, privileged=True).unwrapped,
              skip_render_check=True)


def test_the_uncertainty_set_gives_training_keywords_and_its_evaluation_grid():
    s = UncertaintySet(freeplay_rad=(0.0, 0.1), friction_nm=(0.0, 8.1))
    assert s.env_kwargs() == {"freeplay_range_rad": (0.0, 0.1), "friction_range_nm": (0.0, 8.1)}
    grid = s.grid(3)
    assert len(grid) == 9 and {"freeplay_rad": 0.05, "friction_nm": 4.05} in grid
    assert all(v in grid for v in s.vertices()) and len(s.vertices()) == 4
    inner = s.inner(0.5)
    assert inner.freeplay_rad == pytest.approx((0.025, 0.075))
    assert not all(inner.contains(g) for g in grid) and all(s.contains(g) for g in grid)
    env = gym.make(ID, **inner.env_kwargs())
    for opts in s.vertices():  # the grid points are reset options
        _, info = env.reset(seed=0, options=opts)
        assert {k: info[k] for k in opts} == opts
    with pytest.raises(ValueError, match=r"freeplay_rad\[1\] = 0.9 is out of range"):
        UncertaintySet(freeplay_rad=(0.0, 0.9))
    with pytest.raises(ValueError, match="n = 1"):
        s.grid(1)


def test_env_config_errors_name_the_env_and_the_field():
    with pytest.raises(ValueError, match=r"LaneChangeEnv\.dt = 5.0 is out of range"):
        gym.make(ID, dt=5.0)
    with pytest.raises(ValueError, match=r"LaneChangeEnv\.observe_context must be a bool"):
        gym.make(ID, observe_context="yes")
    with pytest.raises(ValueError, match=r"LaneChangeEnv\.reward_mode = 'x' is not allowed"):
        gym.make(ID, reward_mode="x")
    with pytest.raises(ValueError, match=r"LaneChangeEnv\.freeplay_range_rad\[1\] = 0.7"):
        gym.make(ID, freeplay_range_rad=(0.0, 0.7))


def test_a_rendered_env_pickles_and_deep_copies():
    env = gym.make(ID, render_mode="rgb_array").unwrapped
    env.reset(seed=0)
    assert env.render().ndim == 3
    twins = (pickle.loads(pickle.dumps(env)), copy.deepcopy(env))
    a = env.step(np.array([0.2], dtype=np.float32))[0]
    for twin in twins:
        np.testing.assert_array_equal(twin.step(np.array([0.2], dtype=np.float32))[0], a)
        assert twin.render().shape == env.render().shape  # the renderer comes back


def test_sb3_adapter_reaches_every_public_attribute_and_renders():
    pytest.importorskip("stable_baselines3")
    from steer_env.adapters.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(ID, n_envs=2, seed=0, render_mode="rgb_array")
    single = gym.make(ID).unwrapped
    assert venv.get_attr("observation_names") == [single.observation_names] * 2
    assert venv.get_attr("track")[0].name == "iso3888-2"
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        venv.get_attr("nope")
    venv.reset()
    frames = venv.get_images()
    assert len(frames) == 2 and frames[0].ndim == 3
    big = venv.render()
    assert big.shape[0] >= frames[0].shape[0] and big.shape[2] == 3
    assert venv.env_method("get_params")[0].keys() == set(PARAM_NAMES)
    venv.close()


def test_the_observation_table_is_derived_from_the_spec():
    """Names, bounds and scales come from one spec per block; the docstring holds its table."""
    import inspect

    from steer_env.envs.lane_change import LaneChangeEnv
    from steer_env.envs.observation import observation_table

    assert observation_table() in inspect.cleandoc(LaneChangeEnv.__doc__)
    cfg = EnvConfig(privileged=True, observe_context=True, observation_scaling=True,
                    preview_features="bounds+gate")
    lo, hi = cfg.observation_bounds
    names = cfg.observation_names
    assert len(names) == len(lo) == len(cfg.observation_scale) == cfg.obs_dim
    assert len(set(names)) == len(names)
    k = names.index("speed_mps")
    assert (lo[k], hi[k]) == (0.0, 200.0 / 3.6)
    assert names.index("context_speed_kmh") == cfg.obs_dim - 1


def test_the_keyword_table_is_derived_from_the_config():
    """Each keyword's default, v1 and v2 values and allowed values come from EnvConfig's
    declarations and VERSION_KWARGS; the docstring holds the table, one row per keyword."""
    import inspect
    from dataclasses import fields

    from steer_env.envs.keywords import keyword_table
    from steer_env.envs.lane_change import LaneChangeEnv

    table = keyword_table()
    assert table in inspect.cleandoc(LaneChangeEnv.__doc__)
    rows = {r.split(" | ")[0].strip("| `"): r for r in table.splitlines()[2:]}
    assert list(rows) == [f.name for f in fields(EnvConfig)]
    assert rows["d_floor_m"] == "| `d_floor_m` | 0.05 | 0.1 | 0.0001 | [1e-06, 1] |"
    assert rows["freeplay_range_rad"].split(" | ")[1] == "(0, 0.1)"


def test_sb3_video_recorder_records_the_adapter(tmp_path):
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("moviepy", reason="VecVideoRecorder writes with moviepy (the zoo extra)")
    from stable_baselines3.common.vec_env import VecVideoRecorder

    from steer_env.adapters.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(ID, n_envs=2, seed=0, render_mode="rgb_array")
    rec = VecVideoRecorder(venv, str(tmp_path), record_video_trigger=lambda step: step == 0,
                           video_length=4, name_prefix="lane")
    rec.reset()
    for _ in range(5):
        rec.step(np.zeros((2, 1), dtype=np.float32))
    rec.close()
    videos = list(tmp_path.glob("lane*.mp4"))
    assert videos and videos[0].stat().st_size > 1000
