"""The grid's local backend (the default): every unit in this process, one after another.

Torch and numba run on one thread meanwhile (the contract: ``experiments.grid.backend``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from baselines.rollout import controller_meta, run_cell
from experiments.grid.backend import Contexts, Done, Unit
from experiments.grid.spec import GridSpec


def run_local(todo: Sequence[Unit], spec: GridSpec, out_dir: Path, contexts: Contexts,
              done: Done, **options: Any) -> None:
    """The local backend: every unit in this process, one after another (no options), with
    torch and numba on one thread (``_OneThread``)."""
    if options:
        raise ValueError(f"the local backend takes no options; got {sorted(options)}")
    envs: dict[tuple[str, str], Any] = {}
    threads = _OneThread()
    try:
        for name, factory, cell in todo:
            ctrl = factory(contexts(cell))
            threads.limit()
            result = run_cell(ctrl, spec.track, cell, spec.seeds, envs)
            done(name, cell, result, controller_meta(ctrl))
    finally:
        threads.restore()
        for env in envs.values():
            env.close()


class _OneThread:
    """Torch's and numba's thread counts set to 1 while a sweep runs, restored after.

    Episodes run one at a time with a batch of one, so the thread pools only compete with the
    episode: after a torch call its idle OpenMP threads keep spinning (measured on 2 cores: an
    Overtaking sweep of 45 open-loop units after one policy episode took 2.1 s with torch's
    default threads, 1.5 s with one; 45 policy units 3.7 s against 2.2 s). Ray's workers run
    with one thread already (``OMP_NUM_THREADS=1`` for one-CPU tasks). The numbers do not
    depend on it (the kernel's rows are bitwise identical on any thread count).
    ``limit()`` is cheap and called before every unit, since torch is imported lazily by the
    first policy controller."""

    def __init__(self) -> None:
        self.saved: dict[str, int] = {}

    def limit(self) -> None:
        import sys

        torch = sys.modules.get("torch")
        if torch is not None and "torch" not in self.saved:
            self.saved["torch"] = torch.get_num_threads()
            torch.set_num_threads(1)
        numba = sys.modules.get("numba")
        if numba is not None and "numba" not in self.saved:
            self.saved["numba"] = numba.get_num_threads()
            numba.set_num_threads(1)

    def restore(self) -> None:
        import sys

        if "torch" in self.saved:
            sys.modules["torch"].set_num_threads(self.saved["torch"])
        if "numba" in self.saved:
            sys.modules["numba"].set_num_threads(self.saved["numba"])
        self.saved.clear()



__all__ = ["run_local"]
