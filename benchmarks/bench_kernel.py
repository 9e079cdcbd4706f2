"""Kernel throughput: physics substeps/s and simulated vehicle-seconds per wall-second.

Full model (Magic Formula tyres, freeplay, stick-slip friction, aligning moment, boundary
distance and Jw accumulation) on ISO 3888-2 at 40 km/h, a two-pulse steering signal per row,
for batches of 1 and 4096, on one core and on all cores (numba threads), for each vehicle model
(``--vehicles``, names of ``steer_env.params.VEHICLES``), through the lanes kernel that
batches use (``lanes``) and the row-by-row reference (``kernel.run_serial`` /
``run_parallel``), alternately in each repeat so that load on the machine hits both alike.
Each figure is the median of ``--repeat`` timed runs after a warm-up run that compiles, with
the range over the repeats; "vs rows" is the rows path's median time over this path's.

    python benchmarks/bench_kernel.py --vehicles single_track twin_track
"""

from __future__ import annotations

import argparse
import os
import time

import numba
import numpy as np

from steer_env import SteeringParams
from steer_env.batch import KernelBatch, RunSpec
from steer_env.params import VEHICLES
from steer_env.physics import kernel, lanes, layout
from steer_env.tracks import iso3888_2

DT = 1e-3
N_SUB = 50  # 20 Hz control segments


def make_batch(b: int, vehicle: str = "single_track",
               seed: int = 0) -> tuple[KernelBatch, np.ndarray]:
    rng = np.random.default_rng(seed)
    track = iso3888_2()
    specs = [
        RunSpec(
            steering=SteeringParams(freeplay_rad=rng.uniform(0, 0.1),
                                    friction_nm=rng.uniform(0, 8.1)),
            vehicle=VEHICLES[vehicle],
            track=track,
            speed_kmh=40.0,
        )
        for _ in range(b)
    ]
    batch = KernelBatch(specs, dt=DT)
    n_seg = int(np.ceil(5.5 / (N_SUB * DT)))
    t = (np.arange(1, n_seg + 1) * N_SUB * DT)[None, :]
    amp = rng.uniform(1.2, 1.8, size=(b, 1))
    u = np.where(t < 2.0, amp * np.sin(np.pi * t), -0.7 * amp * np.sin(np.pi * (t - 2.0)))
    u = np.where(t > 4.0, 0.0, u)
    return batch, np.ascontiguousarray(u)


PATHS = {  # name -> (serial, parallel)
    "lanes": (lanes.run_lanes_serial, lanes.run_lanes_parallel),
    "rows": (kernel.run_serial, kernel.run_parallel),
}


def timed(batch: KernelBatch, u: np.ndarray, parallel: bool,
          repeat: int) -> tuple[dict[str, list[float]], float]:
    """Wall times of ``repeat`` runs of each path (alternating), and the substeps per run."""
    rec = np.zeros((batch.size, 1, layout.NREC))
    walls: dict[str, list[float]] = {name: [] for name in PATHS}
    nsub = 0.0
    for k in range(repeat + 1):
        for name, runs in PATHS.items():
            batch.reset()
            t0 = time.perf_counter()
            runs[parallel](batch.S, batch.P, batch.SEG, batch.NSEG, u, N_SUB, DT, rec, False)
            el = time.perf_counter() - t0
            nsub = float(batch.n_substeps.sum())
            if k > 0:  # the first run compiles / warms caches
                walls[name].append(el)
    return walls, nsub


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 4096])
    ap.add_argument("--vehicles", nargs="+", default=["single_track", "twin_track"],
                    choices=sorted(VEHICLES))
    args = ap.parse_args()
    cores = numba.config.NUMBA_NUM_THREADS
    print(f"numba {numba.__version__}, {os.cpu_count()} CPUs, numba threads {cores}, "
          f"{args.repeat} repeats")
    print("| batch | cores | vehicle | path | M substeps/s, median (range) | ns/substep | "
          "vs rows |")
    print("|---:|---:|---|---|---:|---:|---:|")
    for b in args.sizes:
        for label, parallel, threads in (("1", False, 1), (str(cores), True, cores)):
            if parallel and b == 1:
                continue
            numba.set_num_threads(threads)
            for name in args.vehicles:
                batch, u = make_batch(b, name)
                walls, nsub = timed(batch, u, parallel, args.repeat)
                rows = np.median(walls["rows"])
                for path, w in walls.items():
                    rate = nsub / np.array(w) / 1e6
                    print(f"| {b} | {label} | {name} | {path} | {np.median(rate):.1f} "
                          f"({rate.min():.1f}-{rate.max():.1f}) | "
                          f"{np.median(w) / nsub * 1e9:.1f} | {rows / np.median(w):.2f} |")
        numba.set_num_threads(cores)


if __name__ == "__main__":
    main()
