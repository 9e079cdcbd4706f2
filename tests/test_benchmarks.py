"""The benchmark runner's table and index, and every benchmark run through on a tiny budget
(the measurements themselves run by hand, on an idle machine: ``python benchmarks/run_all.py``).
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

import run_all  # noqa: E402


@pytest.mark.parametrize("name", list(run_all.BENCHMARKS))
def test_every_benchmark_accepts_its_arguments(name):
    args, _ = run_all.BENCHMARKS[name]
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / args[0]), *args[1:],
                           "--help"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr


# run_all's parts on budgets of a few seconds: what the run prints, not how fast
TINY = {
    "kernel": ["--sizes", "4", "--repeat", "1", "--vehicles", "single_track"],
    "env": ["--rounds", "1", "--steps", "200", "--lane-keeping-steps", "20", "--num-envs", "8",
            "--vec-steps", "5"],
    "env_step": ["--repeat", "1", "--calls", "200", "--num-envs", "8", "--vector-steps", "5"],
    "commands": ["--repeat", "1", "--optimise-repeat", "1", "--cold-repeat", "0"],
    "optimise": ["--quick", "--repeats", "1"],
    "training": ["--algos", "ppo", "--timesteps", "256"],
    "two_processes": ["--configs", "default", "--rounds", "1", "--seconds", "0.5",
                      "--warmup-s", "25"],
    "first_use": ["--user-cache", "--cases", "0"],
}


@pytest.mark.parametrize("name", list(run_all.BENCHMARKS))
def test_every_benchmark_runs_through_on_a_tiny_budget(name):
    script = run_all.BENCHMARKS[name][0][0]
    extra = TINY[name]
    if name == "env" and importlib.util.find_spec("highway_env") is None:
        extra = [*extra, "--no-highway"]
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), *extra],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip(), proc.stderr[-3000:]


def test_the_index_gathers_the_parts_present_in_table_order(tmp_path):
    (tmp_path / "env.md").write_text("## env: x\n\n| a |\n", encoding="utf-8")
    (tmp_path / "kernel.md").write_text("## kernel: y\n\n| b |\n", encoding="utf-8")
    text = run_all.write_index(tmp_path, ["--only", "env"]).read_text(encoding="utf-8")
    assert text.startswith("<!-- made by: python benchmarks/run_all.py --only env; commit ")
    assert text.index("## kernel: y") < text.index("## env: x")
    assert "## optimise" not in text


def test_a_failing_benchmark_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setitem(run_all.BENCHMARKS, "kernel", (["bench_kernel.py", "--repeat", "x"], "?"))
    with pytest.raises(RuntimeError, match=r"bench_kernel\.py --repeat x failed"):
        run_all.run_one("kernel", tmp_path)
    assert list(tmp_path.iterdir()) == []
