"""Throughput of ``steer-env grid`` on the local and the Ray backend, and the wall time of the
11x11 Overtaking grid for every controller.

1. Throughput: ISO 3888-2 at 40 km/h, an 11x11 grid (freeplay 0:0.1:11 rad x friction 0:8.1:11 Nm)
   with driver, optimum-nominal and robust-worst (signals read from the committed caches, so
   only episodes are timed): units (cells x controllers) x episodes per second, local vs Ray
   (a local Ray on ``--cpus`` CPUs started here: its start-up, a first sweep on fresh worker
   processes and a second on warm ones). The tables must be equal (checked).
2. The 11x11 Overtaking grid (freeplay 0:0.1:11 x friction 0:8.1:11, 80 km/h) for
   optimum-nominal, optimum-cell, robust-worst, robust-mean, driver and the shipped Overtaking
   agents of ``experiments.reproduce.REPRESENTATIVE_AGENTS`` (with the rl extra): the preparation
   (the per-cell optimum of every cell that neither results/paper nor the committed caches
   have: CMA-ES, default budget, concurrently), then the sweep on each backend.

Run: ``python benchmarks/bench_grid.py`` (``--quick``: part 1 only; ``--no-ray``). Everything is
written to a temporary directory; the repository is only read.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _table(result):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in result.rows]


def _row(label: str, backend: str, units: int, episodes: int, wall: float) -> str:
    return (f"| {label} | {backend} | {units} | {episodes} | {wall:.1f} | "
            f"{episodes / wall:.1f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="throughput only (no 11x11 grid)")
    ap.add_argument("--no-ray", action="store_true", help="local backend only")
    ap.add_argument("--cpus", type=int, default=2, help="CPUs of the local Ray")
    args = ap.parse_args()
    warnings.filterwarnings("ignore", message=".*mini-batch size.*")

    from experiments import grid
    from experiments.reproduce import REPRESENTATIVE_AGENTS, find_agents, register_agents

    lines = ["| sweep | backend | units | episodes | wall [s] | episodes / s |",
             "|---|---|---:|---:|---:|---:|"]
    notes = [f"cores: {os.cpu_count()}; load average at the start: {os.getloadavg()[0]:.2f}"]
    ray = None
    tmp = Path(tempfile.mkdtemp(prefix="bench_grid_"))
    try:
        # JIT / import warm-up, not timed
        grid.run_grid(grid.GridSpec("iso3888-2", (0.0,), (0.0,)), ["driver", "optimum-nominal"],
                   tmp / "warm", progress=False)
        spec = grid.GridSpec("iso3888-2", grid.parse_axis("f", ["0:0.1:11"], 0, 0.5),
                          grid.parse_axis("f", ["0:8.1:11"], 0, 500))
        names = ["driver", "optimum-nominal", "robust-worst"]
        signals = ROOT / "results" / "grid" / "iso3888-2" / "signals"
        label = "ISO 3888-2 11x11, 3 controllers"
        t0 = time.perf_counter()
        local = grid.run_grid(spec, names, tmp / "t_local", progress=False, signals_dir=signals)
        wall = time.perf_counter() - t0
        n_ep = sum(r["n_episodes"] for r in local.rows)
        lines.append(_row(label, "local", len(local.rows), n_ep, wall))
        if not args.no_ray:
            import ray

            t0 = time.perf_counter()
            ray.init(address="local", num_cpus=args.cpus, include_dashboard=False,
                     configure_logging=False, log_to_driver=False)
            notes.append(f"Ray start-up ({args.cpus} CPUs): {time.perf_counter() - t0:.1f} s")
            for k, what in enumerate(("ray, fresh workers", "ray, warm workers")):
                t0 = time.perf_counter()
                res = grid.run_grid(spec, names, tmp / f"t_ray{k}", backend="ray", progress=False,
                                 signals_dir=signals)
                wall = time.perf_counter() - t0
                assert _table(res) == _table(local), "ray and local tables differ"
                lines.append(_row(label, f"{what} ({args.cpus} CPUs)", len(res.rows), n_ep,
                                  wall))
            notes.append("ray tables == local table: checked")
        if not args.quick:
            agents, skipped = find_agents(REPRESENTATIVE_AGENTS, ROOT / "results" / "agents")
            agents = [a for a in agents if a.track == "overtaking"]
            notes += skipped
            register_agents(agents)
            names = ["optimum-nominal", "optimum-cell", "robust-worst", "robust-mean", "driver",
                     *(a.name for a in agents)]
            spec = grid.GridSpec("overtaking", grid.parse_axis("f", ["0:0.1:11"], 0, 0.5),
                              grid.parse_axis("f", ["0:8.1:11"], 0, 500))
            signals = tmp / "signals"
            shutil.copytree(ROOT / "results" / "grid" / "overtaking" / "signals", signals)
            label = f"Overtaking 11x11, {len(names)} controllers"
            t0 = time.perf_counter()
            local = grid.run_grid(spec, names, tmp / "o_local", progress=False,
                               signals_dir=signals)
            total = time.perf_counter() - t0
            n_ep = sum(r["n_episodes"] for r in local.rows)
            lines.append(f"| {label}: preparation (per-cell optima) | local | - | - | "
                         f"{local.prepare_s:.1f} | - |")
            lines.append(_row(f"{label}: sweep", "local", len(local.rows), n_ep,
                              total - local.prepare_s))
            lines.append(f"| {label}: total | local | {len(local.rows)} | {n_ep} | "
                         f"{total:.1f} | - |")
            if not args.no_ray:
                t0 = time.perf_counter()
                res = grid.run_grid(spec, names, tmp / "o_ray", backend="ray", progress=False,
                                 signals_dir=signals)
                wall = time.perf_counter() - t0
                assert _table(res) == _table(local), "ray and local tables differ"
                lines.append(_row(f"{label}: sweep (signals prepared)",
                                  f"ray ({args.cpus} CPUs)", len(res.rows), n_ep, wall))
            per = {n: sum(r["success_rate"] >= 1.0 for r in local.rows if r["controller"] == n)
                   for n in names}
            notes.append("11x11 cells finished: " + ", ".join(f"{n} {k}/121"
                                                               for n, k in per.items()))
    finally:
        if ray is not None and ray.is_initialized():
            ray.shutdown()
        shutil.rmtree(tmp, ignore_errors=True)
    print("\n".join(lines))
    print()
    print("\n".join(notes))


if __name__ == "__main__":
    main()
