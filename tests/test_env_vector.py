"""Native vector env and SB3 adapter: bitwise parity with the single env, autoreset, per-sub-env
parameters, and a long random run with parameters at the ends of their ranges."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import steer_env  # noqa: F401  (registers the ids)
from steer_env.envs.config import INFO_FLOAT_KEYS
from steer_env.envs.lane_change import LaneChangeEnv
from steer_env.envs.vector import LaneChangeVectorEnv

SEED = 11


def action_stream(n_envs: int, n: int, seed: int = 5) -> np.ndarray:
    """Per sub-env action sequences (n_envs, n, 1) float32, smooth enough to live a while."""
    rng = np.random.default_rng(seed)
    a = np.cumsum(rng.normal(0.0, 0.35, (n_envs, n)), axis=1)
    return np.clip(np.sin(a) * 0.8, -1, 1).astype(np.float32)[..., None]


def single_trajectories(env_id, n_envs, steps_per_env, actions, **kwargs):
    """Reference: one single env per sub-env (seed SEED + i), resetting without a seed after
    every episode end. Returns per env a list of (obs, reward, terminated, truncated) with the
    reset observations as (obs, None, None, None)."""
    out = []
    for i in range(n_envs):
        env = gym.make(env_id, **kwargs)
        obs, _ = env.reset(seed=SEED + i)
        traj = [(obs, None, None, None)]
        for k in range(steps_per_env[i]):
            obs, r, term, trunc, _ = env.step(actions[i, k])
            traj.append((obs, r, term, trunc))
            if term or trunc:
                obs, _ = env.reset()
                traj.append((obs, None, None, None))
        out.append(traj)
    return out


def assert_same(traj_a, traj_b, reward_dtype=np.float64):
    # an episode that ended on the very last step: the reference has its reset already
    if len(traj_b) == len(traj_a) + 1 and traj_b[-1][1] is None:
        traj_b = traj_b[:-1]
    assert len(traj_a) == len(traj_b)
    for (oa, ra, ta, ua), (ob, rb, tb, ub) in zip(traj_a, traj_b, strict=True):
        assert oa.dtype == ob.dtype == np.float32
        assert np.array_equal(oa, ob)  # bitwise
        if ra is None or rb is None:
            assert ra is None and rb is None
            continue
        assert reward_dtype(ra) == reward_dtype(rb)
        assert (bool(ta), bool(ua)) == (bool(tb), bool(ub))


def vector_next_step_trajectories(venv, n_steps, actions):
    n = venv.num_envs
    obs, _ = venv.reset(seed=SEED)
    trajs = [[(obs[i], None, None, None)] for i in range(n)]
    k = np.zeros(n, dtype=np.int64)
    pending = np.zeros(n, dtype=np.bool_)
    for _ in range(n_steps):
        acts = actions[np.arange(n), k]
        obs, rew, term, trunc, _ = venv.step(acts)
        for i in range(n):
            if pending[i]:  # this step was the autoreset: the action was not used
                trajs[i].append((obs[i], None, None, None))
            else:
                trajs[i].append((obs[i], rew[i], term[i], trunc[i]))
                k[i] += 1
        pending = term | trunc
    return trajs, k


@pytest.mark.parametrize("n_envs, kwargs", [
    (4, {}),
    (3, {"action_mode": "angle", "privileged": True, "speed_range_kmh": (35.0, 45.0)}),
    (70, {"action_mode": "torque"}),  # with num_threads=2: the threaded kernel
    # every parameter drawn, a start offset: the autoreset's vectorised draw (> FEW_ROWS rows)
    (40, {"freeplay_range_rad": (0.0, 0.1), "friction_range_nm": (0.0, 8.1),
          "speed_range_kmh": (35.0, 45.0), "start_offset_range_m": 0.2}),
])
def test_native_vector_env_matches_single_envs_bitwise(n_envs, kwargs):
    env_id = "steer_env/ISO3888-2-Paper-v0"
    n_steps = 150 if n_envs < 64 else 60
    actions = action_stream(n_envs, n_steps)
    threads = {"num_threads": 2} if n_envs >= 64 else {}  # opt-in (the default is serial)
    venv = gym.make_vec(env_id, num_envs=n_envs, **kwargs, **threads)
    assert isinstance(venv.unwrapped, LaneChangeVectorEnv)
    vec, used = vector_next_step_trajectories(venv, n_steps, actions)
    ref = single_trajectories(env_id, n_envs, used, actions, **kwargs)
    if n_envs < 64:
        assert sum(t[1] is None for tr in ref for t in tr) > n_envs  # autoresets happened
    if "start_offset_range_m" in kwargs:
        from steer_env.envs.resets import FEW_ROWS

        at_once = [sum(vec[i][t][1] is None for i in range(n_envs)) for t in range(n_steps)]
        assert max(at_once) > FEW_ROWS
    for i in range(n_envs):
        assert_same(vec[i], ref[i])


def test_serial_by_default_and_the_threaded_kernel_gives_the_same_numbers(monkeypatch):
    """Serial unless asked (issue 24: threads oversubscribed two processes on two cores);
    ``num_threads=2`` or ``$STEER_ENV_NUM_THREADS`` takes the threaded kernel, bitwise the
    same episodes, and leaves numba's own thread setting as it was."""
    import numba

    from steer_env import threads
    from steer_env.batch import threaded

    n_envs, n_steps = 16, 80
    actions = action_stream(n_envs, n_steps)
    monkeypatch.delenv(threads.ENV_VAR, raising=False)
    monkeypatch.setattr(threads, "_DEFAULT", [None])  # a train(threads=...) in this process
    assert not threaded(n_envs) and threaded(n_envs, 2) == (numba.config.NUMBA_NUM_THREADS > 1)
    assert gym.make_vec("steer_env/ISO3888-2-Paper-v0", num_envs=n_envs).unwrapped.num_threads \
        == 1
    monkeypatch.setenv(threads.ENV_VAR, "auto")
    assert threads.resolve() == min(threads.available_cores(), numba.config.NUMBA_NUM_THREADS)
    monkeypatch.setenv(threads.ENV_VAR, "two")
    with pytest.raises(ValueError, match="STEER_ENV_NUM_THREADS"):
        threads.resolve()
    monkeypatch.delenv(threads.ENV_VAR)
    with pytest.raises(ValueError, match="num_threads"):
        gym.make_vec("steer_env/ISO3888-2-Paper-v0", num_envs=2, num_threads=0)
    before = numba.get_num_threads()
    runs = []
    for n in (None, 2):
        venv = gym.make_vec("steer_env/ISO3888-2-Paper-v0", num_envs=n_envs, num_threads=n)
        runs.append(vector_next_step_trajectories(venv, n_steps, actions))
        assert numba.get_num_threads() == before
    (serial, used_serial), (threads_run, used_threads) = runs
    np.testing.assert_array_equal(used_serial, used_threads)
    for i in range(n_envs):
        assert_same(serial[i], threads_run[i])


def sb3_trajectories(venv, n_steps, actions):
    n = venv.num_envs
    venv.seed(SEED)
    obs = venv.reset()
    trajs = [[(obs[i], None, None, None)] for i in range(n)]
    for k in range(n_steps):
        obs, rew, done, infos = venv.step(actions[:, k])
        assert rew.dtype == np.float32
        for i in range(n):
            if done[i]:
                trunc = infos[i]["TimeLimit.truncated"]
                trajs[i].append((infos[i]["terminal_observation"], rew[i], not trunc, trunc))
                trajs[i].append((obs[i], None, None, None))
            else:
                trajs[i].append((obs[i], rew[i], False, False))
    return trajs


def test_sb3_adapter_matches_single_envs_bitwise():
    from steer_env.adapters.sb3 import make_sb3_vec_env

    n_envs, n_steps = 4, 150
    actions = action_stream(n_envs, n_steps, seed=9)
    venv = make_sb3_vec_env("steer_env/ISO3888-2-Paper-v0", n_envs=n_envs)
    vec = sb3_trajectories(venv, n_steps, actions)
    ref = single_trajectories("steer_env/ISO3888-2-Paper-v0", n_envs, [n_steps] * n_envs, actions)
    for i in range(n_envs):
        assert_same(vec[i], ref[i], reward_dtype=np.float32)


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_native_vector_env_matches_gymnasium_sync_vector_env(mode):
    env_id, n_envs, n_steps = "steer_env/ISO3888-1-Paper-v0", 3, 200
    actions = action_stream(n_envs, n_steps, seed=3)
    native = gym.make_vec(env_id, num_envs=n_envs, autoreset_mode=mode)
    sync = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": AutoresetMode.NEXT_STEP
                                       if mode == "next_step" else AutoresetMode.SAME_STEP})
    assert native.metadata["autoreset_mode"] == sync.metadata["autoreset_mode"]
    o1, i1 = native.reset(seed=SEED)
    o2, i2 = sync.reset(seed=SEED)
    assert np.array_equal(o1, o2)
    ends = 0
    for k in range(n_steps):
        o1, r1, t1, u1, i1 = native.step(actions[:, k])
        o2, r2, t2, u2, i2 = sync.step(actions[:, k])
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
        assert np.array_equal(t1, t2) and np.array_equal(u1, u2)
        assert set(i1) == set(i2)  # the same keys (numeric only: TorchRL reads them)
        for key in (*INFO_FLOAT_KEYS, "failure_code", "is_success"):
            assert np.array_equal(i1[key], i2[key]), key
            # Gymnasium batches np.bool_ scalars (not an np.number) into an object array
            assert i1[key].dtype == i2[key].dtype or key == "is_success", key
        if mode == "same_step" and "final_obs" in i2:
            ends += 1
            assert np.array_equal(i1["_final_obs"], i2["_final_obs"])
            for j in np.flatnonzero(i2["_final_obs"]):
                assert np.array_equal(i1["final_obs"][j], i2["final_obs"][j])
                assert i1["final_info"]["jw_so_far"][j] == i2["final_info"]["jw_so_far"][j]
                assert i1["final_info"]["failure_code"][j] == i2["final_info"]["failure_code"][j]
        elif mode == "same_step":
            assert "final_obs" not in i1
    if mode == "same_step":
        assert ends > 0


def test_next_step_autoreset_semantics():
    venv = LaneChangeVectorEnv(num_envs=2, track="iso3888-2", freeplay_rad=0.0, friction_nm=0.0)
    venv.reset(seed=0)
    straight = np.zeros((2, 1), dtype=np.float32)
    for _ in range(200):
        _, rew, term, trunc, info = venv.step(straight)
        if term.any():
            break
    assert term.all() and (info["failure_code"] == 1).all()  # boundary
    _obs, rew, term, trunc, info = venv.step(straight)  # the autoreset step
    assert not term.any() and not trunc.any() and (rew == 0.0).all()
    assert (info["t_s"] == 0.0).all() and (info["progress"] == 0.0).all()


def test_every_sub_env_has_its_own_parameters_and_options():
    n = 6
    venv = LaneChangeVectorEnv(num_envs=n, track="overtaking")
    _, info = venv.reset(seed=0)
    assert len(set(info["freeplay_rad"].tolist())) == n
    assert np.array_equal(venv.core.kb.P[:, 2], info["freeplay_rad"])  # P_FREEPLAY
    fp = np.linspace(0.0, 0.1, n)
    _, info = venv.reset(seed=0, options={"freeplay_rad": fp, "friction_nm": 4.05})
    assert np.array_equal(info["freeplay_rad"], fp)
    assert (info["friction_nm"] == 4.05).all()
    before = info["freeplay_rad"].copy()
    mask = np.array([True, False] * 3)
    _, info = venv.reset(options={"reset_mask": mask})
    assert np.array_equal(info["freeplay_rad"][~mask], before[~mask])
    assert not np.any(info["freeplay_rad"][mask] == before[mask])
    # sub-env i seeded with seed + i equals a single env seeded with seed + i
    single = LaneChangeEnv(track="overtaking")
    _, info = venv.reset(seed=100)
    assert single.reset(seed=103)[1]["freeplay_rad"] == info["freeplay_rad"][3]


@pytest.mark.parametrize("n", [3, 12])  # the few-rows and the vectorised parameter writes
def test_vector_parameter_rows_equal_pack_params(n):
    venv = LaneChangeVectorEnv(num_envs=n, track="iso3888-1", action_mode="torque",
                               friction_static_ratio=1.5)
    speeds = [None, 55.0] * (n // 2) + [None] * (n % 2)  # mixed fast and slow paths
    for seed in (0, 1):
        venv.reset(seed=seed, options={"speed_kmh": speeds})
        core = venv.core
        for i in range(n):
            assert np.array_equal(core.kb.P[i], core.rows.packed_params(i))
            assert core.kb.T_nominal[i] == core.rows.spec_for(core.episode_params(i)).nominal_time_s
            assert np.array_equal(core.kb.W[i], core.rows.spec_for(core.episode_params(i)).weights)


def test_vector_errors():
    venv = LaneChangeVectorEnv(num_envs=3)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((2, 1), dtype=np.float32))
    bad = np.zeros((3, 1), dtype=np.float32)
    bad[1] = np.nan
    with pytest.raises(ValueError, match="sub-env 1"):
        venv.step(bad)
    with pytest.raises(ValueError, match="num_envs = 3"):
        venv.reset(options={"friction_nm": [1.0, 2.0]})
    with pytest.raises(ValueError, match="unknown"):
        venv.reset(options={"friction": 1.0})
    with pytest.raises(ValueError, match="autoreset_mode"):
        LaneChangeVectorEnv(num_envs=2, autoreset_mode="disabled")
    with pytest.raises(TypeError, match="allowed"):
        gym.make_vec("steer_env/ISO3888-2-Paper-v0", num_envs=2, frictoin_nm=1.0)


@pytest.mark.parametrize("mode", ["rate", "angle", "torque"])
def test_random_steps_at_range_ends_stay_finite(mode):
    """1e5 random steps in total (3 modes x 4 corners x 8 envs x 350 steps, plus extreme
    speeds), parameters at the ends of their ranges: no NaN or inf anywhere in the obs or
    rewards, and every observation inside the Box."""
    rng = np.random.default_rng(0)
    corners = [(0.0, 0.0), (0.0, 8.1), (0.1, 0.0), (0.1, 8.1)]
    total = 0
    for (fp, fr), speed, track in zip(corners, (5.0, 200.0, 40.0, 120.0),
                                      ("iso3888-2", "iso3888-1", "overtaking", "iso3888-2"),
                                      strict=True):
        venv = LaneChangeVectorEnv(num_envs=8, track=track, action_mode=mode, freeplay_rad=fp,
                                   friction_nm=fr, speed_kmh=speed, privileged=True)
        obs, _ = venv.reset(seed=1)
        acts = rng.uniform(-1.0, 1.0, (1050, 8, 1)).astype(np.float32)
        for a in acts:
            obs, rew, *_ = venv.step(a)
            assert np.isfinite(obs).all() and np.isfinite(rew).all()
            assert venv.observation_space.contains(obs)
        total += acts.shape[0] * acts.shape[1]
        assert np.isfinite(venv.core.kb.S).sum() >= venv.core.kb.S.size - 8 * 2  # d may be inf
    assert total * 3 >= 1e5


def test_module_id_form_in_subprocess_vector_env_matches_native():
    """``"steer_env:<id>"`` imports steer_env in every worker process (AsyncVectorEnv)."""
    sub = gym.make_vec("steer_env:steer_env/Overtaking-Paper-v0", num_envs=2,
                       vectorization_mode="async")
    native = gym.make_vec("steer_env/Overtaking-Paper-v0", num_envs=2)
    try:
        a = action_stream(2, 20, seed=4)
        assert np.array_equal(sub.reset(seed=3)[0], native.reset(seed=3)[0])
        for k in range(20):
            o1, r1, *_ = sub.step(a[:, k])
            o2, r2, *_ = native.step(a[:, k])
            assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    finally:
        sub.close()


def test_a_bad_option_in_one_row_consumes_no_draw():
    """A reset refused for one row's option leaves every generator as it was: the next
    episodes equal those of a clean run."""
    a = gym.make_vec("steer_env/Overtaking-v1", num_envs=3, vectorization_mode="vector_entry_point")
    b = gym.make_vec("steer_env/Overtaking-v1", num_envs=3, vectorization_mode="vector_entry_point")
    a.reset(seed=4)
    b.reset(seed=4)
    with pytest.raises(ValueError, match="friction_static_nm"):
        a.reset(options={"friction_static_nm": [None, None, -1.0]})
    _, ia = a.reset()
    _, ib = b.reset()
    assert np.array_equal(ia["freeplay_rad"], ib["freeplay_rad"])
    assert np.array_equal(ia["friction_nm"], ib["friction_nm"])
