"""Provenance and determinism (issue 23, finding 9): every generated file says which command
made it at which commit (JSON bodies, a CSV's first line, a PNG's text chunks), and the agent
rows are bitwise reproducible across processes (thread counts and heap layouts differ)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from steer_env import provenance as prov
from steer_env.io import atomic_savefig

ROOT = Path(__file__).resolve().parents[1]


def _png_text(path: Path) -> dict[str, str]:
    from PIL import Image

    with Image.open(path) as im:
        return dict(im.text)


def test_every_png_names_its_command_and_commit(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1])
    prov.set_command("steer-env grid --track iso3888-2")
    try:
        path = atomic_savefig(fig, tmp_path / "a.png")
        kept = atomic_savefig(fig, tmp_path / "b.png", metadata={"Description": "mine"})
    finally:
        prov.set_command(None)
        plt.close(fig)
    text = _png_text(path)
    assert text["Description"] == "made by: steer-env grid --track iso3888-2"
    assert text["Source"] == f"steer-env commit {prov.git_commit()}"
    assert _png_text(kept)["Description"] == "mine"  # the caller's own keys win


def test_the_grid_files_name_their_command(tmp_path):
    from experiments import grid

    res = grid.run_grid(grid.GridSpec("iso3888-2", (0.0,), (0.0, 4.05)), ["driver"], tmp_path,
                        progress=False)
    paths = grid.write_outputs(res, tmp_path, command="steer-env grid --test")
    assert json.loads(paths["json"].read_text())["provenance"]["command"] == \
        "steer-env grid --test"
    assert paths["csv"].read_text().splitlines()[0] == \
        f"# made by: steer-env grid --test; commit: {prov.commit_once()}"
    figures = [p for k, p in paths.items() if str(p).endswith(".png")]
    assert figures and all(_png_text(p)["Description"] == "made by: steer-env grid --test"
                           for p in figures)
    assert json.loads(paths["run"].read_text())["provenance"]["created_utc"]


AGENTS = [ROOT / "results" / "agents" / n for n in ("ppo_overtaking_rand_s0",
                                                      "rppo_overtaking_rand_s0")]


@pytest.mark.skipif(not all((a / "params.pt").is_file() for a in AGENTS),
                    reason="the shipped runs are not in this checkout")
def test_agent_rows_are_bitwise_the_same_in_other_processes():
    """The agents' episodes as the grid runs them, in two fresh processes that differ in torch's
    thread count and heap layout: the same bits (the closed loop magnifies any last-bit
    difference of a policy forward, 4.4e-5 relative in the finding)."""
    pytest.importorskip("stable_baselines3")
    code = textwrap.dedent("""
        import json, sys
        import numpy as np, torch
        torch.set_num_threads(int(sys.argv[1]))
        junk = [np.empty(int(sys.argv[2]) + k) for k in range(50)]  # another heap layout
        from experiments.controllers import resolve_controller
        from baselines.controller import CellContext
        from baselines.rollout import run_cell
        from steer_env.quantities import Cell
        out = {}
        for run in sys.argv[3:]:
            name, factory = resolve_controller(run)
            cell = Cell(80.0, 1.0, 0.05, 4.05)
            ctrl = factory(CellContext("overtaking", 80.0, 0.05, 4.05, 1.0))
            r = run_cell(ctrl, "overtaking", cell, (0,), {})
            out[run] = [[e[k] for k in ("jw", "steering", "precision", "comfort", "ret",
                                        "d_min_m", "steps")] for e in r["episodes"]]
        print(json.dumps({k: [[float(x).hex() for x in e] for e in v] for k, v in out.items()}))
    """)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    runs = [str(a) for a in AGENTS]
    outs = [subprocess.run([sys.executable, "-c", code, threads, junk, *runs], env=env,
                           capture_output=True, text=True, check=True, timeout=300)
            for threads, junk in (("1", "7"), ("2", "1000"))]
    first, second = (json.loads(o.stdout.strip().splitlines()[-1]) for o in outs)
    assert first == second
