"""How many threads the kernel runs on: one (serial) unless asked for more.

numba's threaded kernel is only faster when its threads have idle cores to themselves. Two
training processes on two cores, each with numba's default of one thread per core, ran at
1.8-11k env steps/s each against 25-45k each serial (issue 24): the threads of one process
wait for cores the other holds. So every batch here (the envs, the SB3 adapter,
``KernelBatch`` and ``simulate_batch``) runs serially by default, and the threaded kernel is
opt-in:

- ``num_threads=N`` on the vector env (``gymnasium.make_vec(..., num_threads=N)``), the SB3
  adapter (``make_sb3_vec_env(..., num_threads=N)``) or ``KernelBatch``;
- ``STEER_ENV_NUM_THREADS=N`` in the environment, or ``set_default_num_threads(N)``: the
  default for the whole process (``steer-env train --threads N`` sets it).

``N`` is an integer >= 1 or ``"auto"`` (every core this process may run on,
``os.sched_getaffinity``); either is capped at numba's thread pool
(``NUMBA_NUM_THREADS``, the machine's cores by default). A batch of fewer than
``PARALLEL_MIN_ROWS`` rows always runs serially. Rows are independent, so the numbers are the
same either way (bitwise: ``tests/test_env_vector.py``).

``import steer_env.threads`` imports no numba; ``using(n)`` (the threaded calls' context)
imports it.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

ENV_VAR = "STEER_ENV_NUM_THREADS"
# From this batch size on the threaded kernel is faster on idle cores (measured on 2 cores:
# 1.9x at 8 rows for one 50-substep control step)
PARALLEL_MIN_ROWS = 8
NumThreads = int | str | None


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity; ``os.cpu_count()`` elsewhere)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        return os.cpu_count() or 1


def _pool_size() -> int:
    import numba  # here: ``import steer_env`` leaves numba out

    return int(numba.config.NUMBA_NUM_THREADS)


def check_num_threads(value: NumThreads, name: str = "num_threads") -> NumThreads:
    """``value`` if it is None, ``"auto"`` or an integer >= 1; else ValueError naming ``name``."""
    if value is None or value == "auto":
        return value
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} = {value!r} is not allowed: use an integer >= 1, 'auto' or "
                         "None (the default: $" + ENV_VAR + ", else 1)")
    return value


_DEFAULT: list[NumThreads] = [None]  # set_default_num_threads's value


def set_default_num_threads(num_threads: NumThreads) -> None:
    """The process's default (an integer >= 1 or ``"auto"``) over ``$STEER_ENV_NUM_THREADS``;
    None: back to the variable, else 1."""
    _DEFAULT[0] = check_num_threads(num_threads)


def default_num_threads() -> NumThreads:
    """``set_default_num_threads``'s value, else ``$STEER_ENV_NUM_THREADS`` (an integer >= 1 or
    ``auto``), else 1."""
    if _DEFAULT[0] is not None:
        return _DEFAULT[0]
    raw = os.environ.get(ENV_VAR, "").strip()
    if not raw:
        return 1
    if raw.lower() == "auto":
        return "auto"
    try:
        return check_num_threads(int(raw), f"${ENV_VAR}")
    except ValueError:
        raise ValueError(f"${ENV_VAR} = {raw!r} is not allowed: use an integer >= 1 or 'auto'"
                         ) from None


def resolve(num_threads: NumThreads = None) -> int:
    """The thread count a batch runs with: ``num_threads`` (None: ``default_num_threads()``),
    ``"auto"`` = ``available_cores()``, capped at numba's pool size; 1 means serial."""
    n = default_num_threads() if num_threads is None else check_num_threads(num_threads)
    if n == "auto":
        n = available_cores()
    assert isinstance(n, int)
    return 1 if n <= 1 else min(n, _pool_size())


def threaded(rows: int, num_threads: int) -> bool:
    """Whether a batch of ``rows`` rows runs the threaded kernel with ``num_threads`` (a
    ``resolve`` result): more than one thread and at least ``PARALLEL_MIN_ROWS`` rows."""
    return num_threads > 1 and rows >= PARALLEL_MIN_ROWS


@contextlib.contextmanager
def using(num_threads: int) -> Iterator[None]:
    """numba's threaded functions called inside use ``num_threads`` threads (numba's setting
    for the calling thread; restored on exit)."""
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(num_threads)
    try:
        yield
    finally:
        numba.set_num_threads(before)


__all__ = ["ENV_VAR", "PARALLEL_MIN_ROWS", "available_cores", "check_num_threads",
           "default_num_threads", "resolve", "set_default_num_threads", "threaded", "using"]
