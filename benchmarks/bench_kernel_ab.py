"""The kernel of another git revision against this checkout's, side by side in one run.

The other revision's ``steer_env/kernel.py`` is loaded as a separate module (numba compiles it
on first use) and runs the same batch of ``bench_kernel.make_batch`` (full model, ISO 3888-2,
random freeplay and friction, 20 Hz segments) on one core as this checkout's row path
(``kernel.run_serial``) and lanes path (``lanes.run_lanes_serial``, what batches use),
alternately, so load on the machine hits them alike. CPU time per substep
(``time.process_time``) is reported as the median and the range over the repeats.

    python benchmarks/bench_kernel_ab.py --rev 0066d54   # before the exact contact (issue 11)
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_kernel

from steer_env.physics import kernel, lanes, layout


def kernel_at(rev: str) -> ModuleType:
    """``steer_env/kernel.py`` of ``rev`` as a module of its own."""
    root = Path(__file__).resolve().parent.parent
    src = subprocess.run(["git", "-C", str(root), "show", f"{rev}:steer_env/kernel.py"],
                         check=True, capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / f"kernel_{rev}.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--rev", required=True, help="the git revision to compare with")
    p.add_argument("--batch", type=int, default=1024)
    p.add_argument("--repeat", type=int, default=5)
    args = p.parse_args()
    other = kernel_at(args.rev)
    batch, u = bench_kernel.make_batch(args.batch)
    rec = np.zeros((batch.size, 1, layout.NREC))
    runs = {args.rev: other.run_serial, "this checkout, rows": kernel.run_serial,
            "this checkout, lanes": lanes.run_lanes_serial}
    times: dict[str, list[float]] = {name: [] for name in runs}
    for rep in range(args.repeat + 1):  # the first round compiles
        for name, run in runs.items():
            batch.reset()
            t0 = time.process_time()
            run(batch.S, batch.P, batch.SEG, batch.NSEG, u, bench_kernel.N_SUB, bench_kernel.DT,
                rec, False)
            el = time.process_time() - t0
            if rep:
                times[name].append(el / batch.n_substeps.sum() * 1e9)
    print(f"# kernel CPU time per substep, batch {args.batch}, one core, {args.repeat} repeats")
    print("| kernel | ns/substep (median) | range |")
    print("|---|---:|---:|")
    for name, v in times.items():
        print(f"| {name} | {np.median(v):.1f} | {min(v):.1f}-{max(v):.1f} |")
    for name in list(runs)[1:]:
        ratio = np.median(times[args.rev]) / np.median(times[name])
        print(f"{name}: {ratio:.2f}x the speed of {args.rev}")

if __name__ == "__main__":
    main()
