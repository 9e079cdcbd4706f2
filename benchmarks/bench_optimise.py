"""Wall time of one ISO 3888-2 optimisation and of the Fig. 12 reproduction (both manoeuvres).

Targets on 2 cores (issue 9): <= 2 s and <= 45 s. Run: ``python benchmarks/bench_optimise.py``
(``--quick`` skips the reproduction). The reproduction runs from scratch in a temporary
directory (no cache), exactly as ``steer-env reproduce-paper --parts fig12`` does; Fig. 10 and
the speed check are extra parts, timed with ``--fig10``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="only the single optimisation")
    ap.add_argument("--fig10", action="store_true", help="also time Fig. 10 and the speeds")
    ap.add_argument("--repeats", type=int, default=3, help="single-optimisation repeats")
    args = ap.parse_args()

    from baselines.optimise import OptimiseConfig, optimise
    from experiments import paper

    optimise("iso3888-2", config=OptimiseConfig(max_generations=1, n_screen=4))  # JIT warm-up
    times, jws = [], []
    for seed in range(args.repeats):
        t0 = time.perf_counter()
        r = optimise("iso3888-2", config=OptimiseConfig(seed=seed))
        times.append(time.perf_counter() - t0)
        jws.append(r.jw)
    print(f"cores: {os.cpu_count()}; load average before the reproduction: "
          f"{os.getloadavg()[0]:.2f}")
    print(f"one ISO 3888-2 optimisation (default budget, {r.evaluations} simulations): "
          f"median {sorted(times)[len(times) // 2]:.2f} s over {args.repeats} seeds "
          f"(min {min(times):.2f}, max {max(times):.2f}); Jw "
          + ", ".join(f"{j:.3f}" for j in jws) + "   [target <= 2 s]")
    if args.quick:
        return
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        for m in ("avoiding", "overtaking"):
            res = paper.run_fig12(m, tmp, seed=0, log=lambda _s: None)
            print(f"  fig12 {m}: {res.wall_s:.1f} s")
        total = time.perf_counter() - t0
        print(f"Fig. 12 reproduction, both manoeuvres (9 optimisations + polish + 9x9 "
              f"each): {total:.1f} s   [target <= 45 s]")
        if args.fig10:
            pts, w10 = paper.run_fig10(tmp, log=lambda _s: None)
            _, ws = paper.run_speed_check(tmp, log=lambda _s: None)
            print(f"Fig. 10 ({len(pts)} points): {w10:.1f} s; speed check: {ws:.1f} s")


if __name__ == "__main__":
    main()
