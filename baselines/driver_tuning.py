"""How ``DriverConfig``'s defaults were chosen: a grid search on the NOMINAL model only.

Every candidate tuning drives the three tracks once each at their default speeds without
freeplay or friction; it is scored by ``sum_track log(Jw / Jw_opt)`` (Jw_opt: the nominal
open-loop optima: 78.41 and 1.947 from ``results/paper``, about 29 for ISO 3888-1 (the README's
CMA-ES figure)), and counts only if every run succeeds with a_ymax <= 3.9 m/s^2 (the 0.1 m/s^2
margin that the stored signals of ``steer_env.signals`` were optimised with). The best score
is the default. No freeplay or friction cell was used: the grid benchmark measures how the
frozen gains fare there.

Run: ``python -m baselines.driver_tuning`` (about 2 minutes on 2 cores); it prints the ten
best tunings. The search of 2026-12-15 (300 tunings) ranked preview_s 2.0, q_y 300, q_ay 0.2,
q_rate 1.0 first (score 0.400: Jw 2.007 / 31.19 / 105.5, a_ymax 0.85 / 3.49 / 3.884 on
overtaking / ISO 3888-1 / ISO 3888-2).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from baselines.driver import DriverConfig, PreviewDriver, nominal_path

NOMINAL_OPTIMUM_JW = {"overtaking": 1.947, "iso3888-1": 29.0, "iso3888-2": 78.41}
ENV_IDS = {"overtaking": "steer_env/Overtaking-Paper-v0",
           "iso3888-1": "steer_env/ISO3888-1-Paper-v0", "iso3888-2": "steer_env/ISO3888-2-Paper-v0"}
A_Y_MARGIN_MPS2 = 3.9
GRID = {"preview_s": (1.5, 2.0, 3.0), "q_y": (100.0, 300.0, 1000.0, 3000.0, 10000.0),
        "q_ay": (0.2, 0.5, 1.0, 2.0, 5.0), "q_rate": (0.03, 0.1, 0.3, 1.0)}


def nominal_score(cfg: DriverConfig, envs: dict[str, Any]) -> tuple[float, dict[str, float],
                                                                    dict[str, float]]:
    """(score, Jw per track (inf when failed or over the a_y margin), a_ymax per track)."""
    jw: dict[str, float] = {}
    ay: dict[str, float] = {}
    for track, env in envs.items():
        d = PreviewDriver(cfg, reference=nominal_path(track))
        obs, info = env.reset(seed=0, options={"freeplay_rad": 0.0, "friction_nm": 0.0})
        d.reset(env, info)
        a_max = 0.0
        while True:
            obs, _, terminated, truncated, info = env.step(d.act(obs))
            a_max = max(a_max, abs(info["a_y_mps2"]))
            if terminated or truncated:
                break
        ok = info["is_success"] and a_max <= A_Y_MARGIN_MPS2
        jw[track] = float(info["jw_so_far"]) if ok else math.inf
        ay[track] = a_max
    score = sum(math.log(jw[t] / NOMINAL_OPTIMUM_JW[t]) for t in envs)
    return score, jw, ay


def main() -> None:
    import gymnasium as gym

    import steer_env  # noqa: F401  (registers the ids)

    envs = {t: gym.make(i, action_mode="angle") for t, i in ENV_IDS.items()}
    results = []
    for values in itertools.product(*GRID.values()):
        cfg = DriverConfig(**dict(zip(GRID, values, strict=True)))
        score, jw, ay = nominal_score(cfg, envs)
        results.append((score, values, jw, ay))
    results.sort(key=lambda r: r[0])
    for score, values, jw, ay in results[:10]:
        print(f"{score:8.3f}  {dict(zip(GRID, values, strict=True))}  Jw "
              f"{ {t: round(v, 3) for t, v in jw.items()} }  a_ymax "
              f"{ {t: round(v, 3) for t, v in ay.items()} }")
    assert np.isfinite(results[0][0]), "no tuning succeeded on all three tracks"


if __name__ == "__main__":
    main()
