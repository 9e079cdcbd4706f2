"""A message when numba compiles the kernel, so that a first use does not look like a hang.

numba compiles the kernel and the envs' step functions on their first call and caches the
machine code on disk (``__pycache__`` beside the sources, or ``$NUMBA_CACHE_DIR``); every later
process loads it in a fraction of a second. From an empty cache the first single-env step, the
first vector-env step and the first ``simulate_batch`` each wait for a compile of tens of
seconds (``python benchmarks/bench_first_use.py``). ``install()`` (called when a
``KernelBatch`` is first made) registers a listener on numba's compile events: when one of
steer_env's functions starts compiling from a top-level call, it logs one line naming it and
what it costs (the process's first such line says what is going on, later ones name the
function), and when it ends, how long it took::

    steer_env: compiling the numba kernel (run_lanes_serial, first use: about 1 min on 2
    cores; cached afterwards in .../__pycache__; `steer-env warmup` builds the cache ahead)
    steer_env: compiled in 58.1 s

A load from the cache triggers no compile event, so a warm process prints nothing. The lines
go to the ``steer_env`` logger at WARNING level (with no logging configured: plain lines on
stderr); silence them with ``logging.getLogger("steer_env").setLevel(logging.ERROR)``.
"""

from __future__ import annotations

import logging
import time
from typing import Any

LOGGER = logging.getLogger("steer_env")
# What a first compile costs, by the top-level function that triggers it (measured on the
# 2-core VM from an empty cache, benchmarks/bench_first_use.py; a loaded machine takes longer)
ESTIMATES = {
    "init_serial": "about 5-10 s",
    "observe_reset": "about 5-10 s",
    "env_step_rows": "about 10-20 s",
    "run_serial": "about 10-20 s",
    "actions_to_inputs": "a few s",
    "run_lanes_serial": "about 1 min",
    "post_step": "about 5-10 s",
    "run_lanes_parallel": "about 1 min",
    "post_step_parallel": "about 10 s",
}
_DEFAULT_ESTIMATE = "up to a minute or two"
_STATE: dict[str, Any] = {"installed": False, "depth": 0, "start": 0.0, "ours": False,
                          "announced": False}


def _cache_dir(dispatcher: Any) -> str | None:
    try:
        return str(dispatcher._cache._cache_path)
    except AttributeError:
        return None


def _on_start(event: Any) -> None:
    state = _STATE
    state["depth"] += 1
    if state["depth"] != 1:
        return  # a callee compiled inside its caller's compile
    dispatcher = (event.data or {}).get("dispatcher")
    func = getattr(dispatcher, "py_func", None)
    module = getattr(func, "__module__", "") or ""
    state["ours"] = module.startswith("steer_env.")
    if not state["ours"]:
        return
    name = func.__name__
    estimate = ESTIMATES.get(name, _DEFAULT_ESTIMATE)
    if state["announced"]:  # the process's first line said the rest
        LOGGER.warning("steer_env: compiling %s (first use: %s)", name, estimate)
    else:
        where = _cache_dir(dispatcher)
        LOGGER.warning(
            "steer_env: compiling the numba kernel (%s, first use: %s on 2 cores; cached "
            "afterwards%s; `steer-env warmup` builds the cache ahead)",
            name, estimate, f" in {where}" if where else "")
        state["announced"] = True
    state["start"] = time.perf_counter()


def _on_end(event: Any) -> None:
    state = _STATE
    state["depth"] = max(0, state["depth"] - 1)
    if state["depth"] == 0 and state["ours"]:
        state["ours"] = False
        exc = getattr(event, "exc_details", None)
        failed = bool(exc) and exc[0] is not None
        LOGGER.warning("steer_env: %s %.1f s", "compile failed after" if failed else
                       "compiled in", time.perf_counter() - state["start"])


def install() -> None:
    """Register the listener once per process (imports numba)."""
    if _STATE["installed"]:
        return
    from numba.core import event

    class Listener(event.Listener):
        def on_start(self, ev: Any) -> None:
            _on_start(ev)

        def on_end(self, ev: Any) -> None:
            _on_end(ev)

    event.register("numba:compile", Listener())
    _STATE["installed"] = True


__all__ = ["ESTIMATES", "LOGGER", "install"]
