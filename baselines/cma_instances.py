"""CMA-ES instances run side by side (``baselines.optimise``, ``baselines.robust``): each its own
slot (``Slot``) and its own stream of numpy's global random generator, which ``cma`` draws from
(``own_rng`` inside ``global_rng_kept``), its seeds (``cma_seed``), and ``cma`` imported without
its optional heavy imports (``import_cma``).
"""

from __future__ import annotations

import math
import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
from numpy.typing import NDArray


class Slot:
    """One CMA-ES instance position of a problem (restarted in place)."""

    def __init__(self, problem_index: int, start_index: int, rows: slice) -> None:
        self.p = problem_index
        self.s = start_index
        self.rows = rows
        self.es: Any = None
        self.restarts = -1
        self.generations = 0
        self.active = True
        self.best = math.inf
        self.best_gen = 0
        self.asked: list[NDArray[np.float64]] = []
        self.rng_state: Any = None


@contextmanager
def global_rng_kept() -> Iterator[None]:
    """Leave numpy's global RNG as the caller had it: cma draws from it, and ``own_rng``
    switches it between the instances (inside this, so that the caller's state is saved and
    restored once rather than around every ask and tell: each costs 30 us)."""
    outer = np.random.get_state()  # noqa: NPY002 (cma uses the legacy global RNG)
    try:
        yield
    finally:
        np.random.set_state(outer)  # noqa: NPY002 (cma uses the legacy global RNG)


@contextmanager
def own_rng(slot: Slot, seed: int | None = None) -> Iterator[None]:
    """Run cma code with the slot's own state of numpy's global RNG (cma draws from it), inside
    ``global_rng_kept``.

    Without this, instances that ask in turn would share one random stream, and a problem's
    result would depend on the other problems optimised beside it.
    """
    if seed is not None:
        np.random.seed(seed % (2**32))  # noqa: NPY002 (cma uses the legacy global RNG)
    elif slot.rng_state is not None:
        np.random.set_state(slot.rng_state)  # noqa: NPY002 (cma uses the legacy global RNG)
    try:
        yield
    finally:
        slot.rng_state = np.random.get_state()  # noqa: NPY002 (cma uses the legacy global RNG)


def cma_seed(seed: int, start: int, restart: int) -> int:
    """A cma seed (>= 1) from a problem's seed, the instance slot and its restart count."""
    ss = np.random.SeedSequence([int(seed), int(start), int(restart)])
    return int(ss.generate_state(1)[0] % (2**31 - 2)) + 1


def import_cma() -> Any:
    """``cma``, imported without its optional ``scipy.stats`` and ``matplotlib`` (about 1.2 s
    of a 5 s ``steer-env optimise``, and then 0.1 s of a 2 s one): cma uses the first only for
    Kendall's tau in its surrogate models, which we do not use (it falls back to its own code),
    and the second for its plots (its one import at load time is of ``matplotlib.pyplot``, in
    a try; the others are inside its plotting functions). All stay importable as usual
    afterwards."""
    if "cma" in sys.modules:
        return sys.modules["cma"]
    blocked = [m for m in ("scipy.stats", "matplotlib", "matplotlib.pyplot")
               if m not in sys.modules]
    for m in blocked:
        sys.modules[m] = None  # type: ignore[assignment]  # an import of it then fails
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # cma's "could not import matplotlib.pyplot"
            import cma
    finally:
        for m in blocked:
            if m in sys.modules and sys.modules[m] is None:
                del sys.modules[m]
    return cma


__all__ = ["Slot", "cma_seed", "global_rng_kept", "import_cma", "own_rng"]
