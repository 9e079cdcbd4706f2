"""The local backend of ``experiments.grid``: torch and numba on one thread during a sweep,
restored after (``_OneThread``)."""

from __future__ import annotations

import numba

from experiments import grid
from experiments.grid import local  # the local backend calls run_cell from there


def test_local_sweep_runs_on_one_thread_and_restores(tmp_path, monkeypatch):
    seen = []
    real = local.run_cell

    def spy(ctrl, track, cell, seeds, envs):
        seen.append(numba.get_num_threads())
        return real(ctrl, track, cell, seeds, envs)

    monkeypatch.setattr(local, "run_cell", spy)
    before = numba.get_num_threads()
    grid.run_grid(grid.GridSpec("iso3888-2", (0.0,), (0.0,)), ["driver"], tmp_path, progress=False)
    assert seen == [1]
    assert numba.get_num_threads() == before
