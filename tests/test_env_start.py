"""Episodes start feasible (issue 23, finding 3): a start offset beyond the first gate's
clearance is refused at construction, and every allowed start, on every id and track, begins
with the body inside the first gate and keeps it there through the gate under a zero action."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import steer_env
from steer_env.envs.config import EnvConfig, failure_name
from steer_env.envs.lane_change import LaneChangeEnv
from steer_env.params import VehicleParams
from steer_env.tracks import TRACK_NAMES

# the offset draw is U(-r, r) = r (2u - 1): u = 0 is the left-most start, u -> 1 the right-most
U_GRID = (0.0, 1e-12, 0.25, 0.5, 0.75, 1.0 - 1e-12)


class _FixedU:
    """A row generator whose scalar ``random()`` (the start offset's draw) returns ``u``; every
    other draw comes from the real generator."""

    def __init__(self, rng: np.random.Generator, u: float) -> None:
        self._rng, self.u = rng, u

    def random(self, size: Any = None) -> Any:
        return self.u if size is None else self._rng.random(size)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._rng, name)


@pytest.mark.parametrize("track", TRACK_NAMES)
def test_start_offset_beyond_the_first_gate_is_refused(track):
    limit = EnvConfig(track=track).start_offset_limit_m
    with pytest.raises(ValueError, match=r"start_offset_range_m = .* out of range: allowed "
                                         rf"\[0, {limit:.6g}\) on track '{track}'"):
        LaneChangeEnv(track=track, start_offset_range_m=limit)
    LaneChangeEnv(track=track, start_offset_range_m=np.nextafter(limit, 0.0))
    # the limit follows the body's width: the ISO gates widen with it (1.1 w + 0.25), the
    # overtaking lane does not (3.5 m)
    wide = EnvConfig(track=track, vehicle=VehicleParams(width_m=2.2)).start_offset_limit_m
    assert wide == pytest.approx(0.65 if track == "overtaking" else 0.5 * (0.1 * 2.2 + 0.25))


def test_the_issue_s_case_is_refused():
    """ISO 3888-2-v1 with 0.5 m (15 of 20 seeds started over the edge, reward 0 at step 1)."""
    with pytest.raises(ValueError, match=r"allowed \[0, 0.215\)"):
        gym.make("steer_env/ISO3888-2-v1", start_offset_range_m=0.5)


def _ids_per_track() -> list[tuple[str, str]]:
    out = []
    for env_id in sorted(steer_env.CURRENT_IDS):
        track = gym.spec(env_id).kwargs.get("track")
        out.append((env_id, track))
    return out


@pytest.mark.parametrize(("env_id", "track"), _ids_per_track())
def test_every_allowed_start_is_feasible(env_id, track):
    """Both extremes and the inside of the allowed range, on every registered id: the body
    starts inside the first gate (its clearance is the limit less |offset|), and under a zero
    action stays inside it until its rear has left the gate."""
    assert track in TRACK_NAMES
    limit = EnvConfig(track=track).start_offset_limit_m
    r = limit * (1.0 - 1e-9)
    env = gym.make(env_id, start_offset_range_m=r)
    core = env.unwrapped.core
    gate = core.track.segments[0]
    for u in U_GRID:
        env.reset(seed=0)  # seeds the env's generator; the next reset draws the offset from u
        env.unwrapped.np_random = _FixedU(env.unwrapped.np_random, u)
        _, info = env.reset(options={"freeplay_rad": 0.05, "friction_nm": 4.05})
        offset = r * (2.0 * u - 1.0)
        assert info["d_m"] > 0.0, (env_id, u)
        assert info["d_m"] == pytest.approx(limit - abs(offset), abs=1e-9)
        v = info["speed_kmh"] / 3.6
        t_gate = (gate.x_end_m - gate.x_start_m) / v  # the rear leaves the gate
        zero = np.zeros(env.action_space.shape, dtype=np.float32)
        while True:
            _, _, term, trunc, info = env.step(zero)
            assert info["d_m"] > 0.0 and not trunc, (env_id, u, info["t_s"])
            assert not term or info["t_s"] > t_gate, (env_id, u, failure_name(info["failure_code"]))
            if term or info["t_s"] > t_gate:
                break
