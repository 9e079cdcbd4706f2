"""Run the speed benchmarks one after another and write their tables to ``results/speed/``.

Run it on an otherwise idle machine. Each benchmark runs in a fresh interpreter (this one's
executable); its printed tables go to ``results/speed/<name>.md``, written atomically with the
command, the commit, the UTC start time, the load average before it and its wall time; then
``results/speed/README.md`` gathers every part present, with the package versions and the CPU.
``--only`` reruns some parts and leaves the others' files as they are.

    python benchmarks/run_all.py                 # all of them, about 15 minutes on 2 cores
    python benchmarks/run_all.py --only kernel env
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from steer_env.io import atomic_write_text  # noqa: E402
from steer_env.provenance import git_commit, versions  # noqa: E402

# name -> (script and arguments, what it measures): the commands README's speed figures quote
BENCHMARKS: dict[str, tuple[list[str], str]] = {
    "kernel": (["bench_kernel.py", "--vehicles", "single_track", "--repeat", "5"],
               "kernel substeps/s, lanes and rows paths, batch 1 and 4096"),
    "env": (["bench_env.py", "--rounds", "5"],
            "env steps/s: single env, native vector env, SB3 adapter, beside highway-env "
            "lane-keeping-v0 and Pendulum-v1, and the ceilings of LaneChangeCore alone"),
    "env_step": (["bench_env_step.py"],
                 "where an env step's time goes: the single env's parts, the vector env's"),
    "commands": (["bench_commands.py", "--repeat", "5"],
                 "import steer_env, steer-env optimise and a single env's first step from an "
                 "empty numba cache, whole processes"),
    "optimise": (["bench_optimise.py"], "one ISO 3888-2 optimisation and the Fig. 12 reproduction"),
    "training": (["bench_training.py", "--algos", "ppo", "--timesteps", "50000"],
                 "the env's share of SB3 PPO's wall time, and the compiled step's"),
    "two_processes": (["bench_two_processes.py"],
                      "two training-like processes side by side against one alone, with the "
                      "defaults (serial) and with the threaded kernel"),
    "first_use": (["bench_first_use.py"],
                  "first use from an empty numba cache, case by case, and the cache's load"),
}


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def command(name: str) -> str:
    return "python benchmarks/" + " ".join(BENCHMARKS[name][0])


def run_one(name: str, out_dir: Path) -> Path:
    """Run benchmark ``name`` and write its part; a failing benchmark raises (nothing written)."""
    args, what = BENCHMARKS[name]
    load = os.getloadavg()[0]
    started = datetime.now(timezone.utc).isoformat(timespec="seconds")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / args[0]), *args[1:]],
                          cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{command(name)} failed (exit {proc.returncode}):\n{proc.stderr}")
    text = (f"## {name}: {what}\n\n`{command(name)}` at commit {git_commit()}, started "
            f"{started}, load average {load:.2f} before it, {wall:.0f} s in all.\n\n"
            f"{proc.stdout.strip()}\n")
    return atomic_write_text(out_dir / f"{name}.md", text)


def write_index(out_dir: Path, argv: list[str]) -> Path:
    parts = [n for n in BENCHMARKS if (out_dir / f"{n}.md").is_file()]
    vers = ", ".join(f"{k} {v}" for k, v in versions().items())
    cmd = " ".join(["python benchmarks/run_all.py", *argv])
    head = (f"<!-- made by: {cmd}; commit "
            f"{git_commit()}; {datetime.now(timezone.utc).isoformat(timespec='seconds')} (each "
            f"part records its own) -->\n"
            f"# Speed benchmarks\n\nEach part below is the printed output of the command it "
            f"names (a part's own header says when it ran), written by `python "
            f"benchmarks/run_all.py` (`--only NAME` reruns one). Machine: {cpu_model()}, "
            f"{os.cpu_count()} CPUs; {vers}.\n\n")
    body = "\n".join((out_dir / f"{n}.md").read_text(encoding="utf-8") for n in parts)
    return atomic_write_text(out_dir / "README.md", head + body)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", nargs="+", choices=list(BENCHMARKS), default=list(BENCHMARKS),
                   help="benchmarks to run (default: all)")
    p.add_argument("--out-dir", type=Path, default=ROOT / "results" / "speed")
    args = p.parse_args(argv)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    for name in args.only:
        print(f"{name}: {command(name)}", flush=True)
        print(f"  wrote {run_one(name, args.out_dir)}", flush=True)
    print(f"wrote {write_index(args.out_dir, sys.argv[1:] if argv is None else argv)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
