"""Figures drawn in a child process forked at a command's start, while the command computes.

matplotlib's import and its first figure (the font cache, the tick machinery) take about 0.4 s,
a fifth of ``steer-env optimise``. A child forked before the command's work pays them on the
other core while this process loads numba's cache and optimises, then draws the figure it is
sent: the same function on the same arguments, so the same file.

Forking is done only where it is safe: on Linux (macOS's system libraries are not fork-safe)
and from a process with a single Python thread (a lock another thread held would stay locked
in the child). Anywhere else, or where the fork fails (a process limit), ``PlotProcess`` draws
in this process, the same figure.
"""

from __future__ import annotations

import multiprocessing
import sys
import threading
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from types import TracebackType
from typing import Any, TypeVar

T = TypeVar("T")


def _warm_up() -> None:
    """Import matplotlib and draw a small figure with text, lines and markers: what the first
    figure of a process pays once."""
    import io

    from matplotlib.figure import Figure

    fig = Figure(figsize=(2.0, 2.0))
    ax = fig.subplots()
    ax.plot([0.0, 1.0], [0.0, 1.0], marker="^", label="x")
    ax.set(xlabel="x", ylabel="y", title="warm-up")
    ax.legend()
    fig.savefig(io.BytesIO(), format="png")


def can_fork() -> bool:
    """Whether this process may fork the plotting child (see the module's docstring)."""
    return sys.platform.startswith("linux") and threading.active_count() == 1


class PlotProcess:
    """A context manager that draws figures in a forked child (or in this process, where
    forking is not safe or ``fork`` is False).

    ``submit(fn, *args, **kwargs)`` returns a ``Future`` of ``fn(*args, **kwargs)``; ``fn`` and
    its arguments must be picklable (a module-level function and plain data: a ``SimResult``
    is). Its ``result()`` raises what ``fn`` raised. Leaving the ``with`` block waits for the
    child's figures and ends it.
    """

    def __init__(self, fork: bool | None = None) -> None:
        self._pool: ProcessPoolExecutor | None = None
        if can_fork() if fork is None else fork:
            pool = ProcessPoolExecutor(max_workers=1,
                                       mp_context=multiprocessing.get_context("fork"))
            try:
                pool.submit(_warm_up)  # forks the child
            except OSError:
                pool.shutdown(wait=False)
            else:
                self._pool = pool

    @property
    def forked(self) -> bool:
        """Whether the figures are drawn in a child process."""
        return self._pool is not None

    def submit(self, fn: Callable[..., T], /, *args: Any, **kwargs: Any) -> Future[T]:
        if self._pool is not None:
            return self._pool.submit(fn, *args, **kwargs)
        done: Future[T] = Future()
        try:
            done.set_result(fn(*args, **kwargs))
        except Exception as exc:
            done.set_exception(exc)
        return done

    def __enter__(self) -> PlotProcess:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=exc is not None)
