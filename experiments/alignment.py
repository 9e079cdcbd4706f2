"""The alignment check of the v2 reward (issue 22): on feasible episodes of a spread of
policies, does the return rank them as -Jw does?

Policies (``SOURCES``), each played through the env itself on cells drawn from the id's
training distribution (freeplay and friction uniform over their default ranges; no freeplay
for the open loops, which it mostly breaks):

- ``signals``: the track's stored two-pulse signal with amplitudes and frequencies perturbed
  (most of them feasible, at all clearances), as steering-wheel angle actions;
- ``driver``: the preview driver (``baselines.driver``);
- ``random``: a perturbed signal plus coloured random noise on the action (``_ar1``);
- ``agents``: every finished shipped run of the id (``agents.shipped``), deterministic.

``python -m experiments.alignment`` writes ``results/alignment.md``: per id the number of
feasible episodes per source, Spearman's rank correlation between return and -Jw, the pairs
whose returns tie although their Jw differ, and the smallest clearance among them.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

SOURCES = ("signals", "driver", "random", "agents")
ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Episode:
    source: str
    jw: float
    ret: float
    d_min_m: float


def signal_variants(track: str, n: int, rng: np.random.Generator) -> list[np.ndarray]:
    """The track's stored signal with amplitudes x U(0.97, 1.03) and frequencies x U(0.99,
    1.01)."""
    from steer_env.signals import DEFAULT_SIGNALS

    base = np.array(DEFAULT_SIGNALS[track])
    out = []
    for _ in range(n):
        x = base.copy()
        x[[1, 4]] *= rng.uniform(0.97, 1.03, 2)
        x[[2, 5]] *= rng.uniform(0.99, 1.01, 2)
        out.append(x)
    return out


def _play(env: Any, act: Callable[[Any, int], Any], seed: int,
          options: dict[str, float] | None,
          on_reset: Callable[[dict[str, Any]], None] | None = None
          ) -> tuple[float, dict[str, Any]]:
    obs, info = env.reset(seed=seed, options=options)
    if on_reset is not None:
        on_reset(info)
    total, step, done = 0.0, 0, False
    while not done:
        obs, r, term, trunc, info = env.step(np.atleast_1d(np.asarray(act(obs, step),
                                                                      dtype=np.float32)))
        total += float(r)
        step += 1
        done = term or trunc
    return total, info


def _ar1(rng: np.random.Generator, n: int, rho: float = 0.9, sd: float = 0.01) -> np.ndarray:
    """Coloured action noise: x_{k+1} = rho x_k + N(0, sd^2) (about 0.023 of the scale)."""
    e = rng.normal(0.0, sd, n)
    x = np.empty(n)
    acc = 0.0
    for k in range(n):
        acc = rho * acc + e[k]
        x[k] = acc
    return x


def _cells(rng: np.random.Generator, n: int) -> list[dict[str, float]]:
    from steer_env.quantities import FREEPLAY, FRICTION

    (f0, f1), (r0, r1) = FREEPLAY.default_range, FRICTION.default_range
    return [{"freeplay_rad": float(rng.uniform(f0, f1)), "friction_nm": float(rng.uniform(r0, r1))}
            for _ in range(n)]


def _source_episodes(env_id: str, source: str, n: int, rng: np.random.Generator,
                     agents_dir: Path) -> Iterator[tuple[float, dict[str, Any]]]:
    import gymnasium as gym

    import steer_env  # noqa: F401  (registers the ids)
    from steer_env.signals import two_pulse_samples

    env = gym.make(env_id)
    u = env.unwrapped
    cells = _cells(rng, n)
    if source in ("signals", "random"):
        if u.config.action_mode != "angle":
            return
        for c in cells:  # an open loop rarely survives freeplay (the paper's finding)
            c["freeplay_rad"] = 0.0
        h, scale = u.config.control_dt, float(u.core.rows.scale[0])
        for k, x in enumerate(signal_variants(u.config.track, n, rng)):
            walk = _ar1(rng, 4096) if source == "random" else None

            def act(obs: Any, step: int, x: Any = x, walk: Any = walk) -> float:
                a = float(two_pulse_samples(x, (step + 1) * h)[0]) / scale
                return a + (0.0 if walk is None else float(walk[step]))

            yield _play(env, act, k, cells[k])
    elif source == "driver":
        if u.config.action_mode != "angle":
            return
        from baselines.driver import PreviewDriver

        driver = PreviewDriver()
        for k in range(n):
            yield _play(env, lambda obs, step: driver.act(obs), k, cells[k],
                        lambda info: driver.reset(env, info))
    elif source == "agents":
        from agents.policy_io import acting_policy
        from agents.shipped import RUNS

        for r in RUNS:
            run = agents_dir / r.name
            meta = run / "train.json"
            if r.env_id != env_id or not meta.is_file() or not json.loads(
                    meta.read_text()).get("complete"):
                continue
            _, policy, restart = acting_policy(run)
            for k in range(n):
                restart()
                yield _play(env, lambda obs, step, policy=policy: policy(obs), k, cells[k])
    else:
        raise ValueError(f"source = {source!r} is unknown: allowed {list(SOURCES)}")


def episodes(env_id: str, n: int, rng: np.random.Generator,
             sources: Sequence[str] = SOURCES,
             agents_dir: Path = ROOT / "results" / "agents") -> list[Episode]:
    """The feasible episodes of ``n`` plays per source (per run for ``agents``)."""
    out = []
    for source in sources:
        for ret, info in _source_episodes(env_id, source, n, rng, agents_dir):
            if info["is_success"]:
                out.append(Episode(source, float(info["jw"]), ret, float(info["d_min_m"])))
    return out


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman's rank correlation (average ranks for ties)."""
    from scipy.stats import spearmanr

    return float(spearmanr(a, b).statistic)


def false_ties(eps: Sequence[Episode]) -> int:
    """Pairs of episodes whose returns are equal although their Jw differ."""
    by_ret: dict[float, set[float]] = {}
    for e in eps:
        by_ret.setdefault(e.ret, set()).add(e.jw)
    return sum(len(v) * (len(v) - 1) // 2 for v in by_ret.values())


def report(env_ids: Sequence[str], n: int, seed: int = 0) -> str:
    from steer_env.provenance import provenance

    command = f"python -m experiments.alignment --episodes {n} --seed {seed}"
    prov = provenance(command, seed)
    lines = [f"<!-- made by: {command}; commit {prov['commit']}; {prov['created_utc']} -->",
             "# Alignment of the v2 return with -Jw", "",
             f"`{command}` (`experiments/alignment.py`): {n} episodes per source (per run for "
             "the agents) on cells drawn from the training distribution; only feasible "
             "episodes count. Spearman's rank correlation between return and -Jw (the issue "
             "asks >= 0.99), the pairs whose returns tie although their Jw differ (v1 had "
             "them below 10 cm), and the smallest clearance among the episodes.", "",
             "| id | " + " | ".join(f"feasible: {s}" for s in SOURCES)
             + " | Spearman | false ties | min d_min [cm] | Jw range |",
             "|---|" + "---:|" * len(SOURCES) + "---:|---:|---:|---|"]
    for env_id in env_ids:
        eps = episodes(env_id, n, np.random.default_rng(seed))
        jw = np.array([e.jw for e in eps])
        ret = np.array([e.ret for e in eps])
        counts = [sum(e.source == s for e in eps) for s in SOURCES]
        rho = spearman(ret, -jw) if len(eps) > 1 else float("nan")
        lines.append(f"| `{env_id}` | " + " | ".join(str(c) for c in counts)
                     + f" | {rho:.6f} | {false_ties(eps)} | "
                     f"{100 * min(e.d_min_m for e in eps):.2f} | "
                     f"{jw.min():.4g}-{jw.max():.4g} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    from steer_env.envs.registry import ENV_IDS
    from steer_env.io import atomic_write_text

    p = argparse.ArgumentParser(prog="python -m experiments.alignment", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=40, help="per source (per run: agents)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=str(ROOT / "results" / "alignment.md"))
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error(f"--episodes = {args.episodes}: allowed >= 1")
    ids = [i for i in ENV_IDS if i.endswith("-v2")]
    text = report(ids, args.episodes, args.seed)
    print(text)
    atomic_write_text(Path(args.out), text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
