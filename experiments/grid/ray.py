"""The Ray backend of ``experiments.grid`` (``steer-env grid --backend ray``, the ``dist`` extra).

The same units as the local backend (one controller on one cell, all its seeds), each a Ray
task; results come back to the driver as they finish, which writes the per-cell cache exactly as
the local backend does, so a sweep is resumable whichever backend ran it, and the numbers are
the same (every episode is fixed by its seed and the cell's reset options; the env is rebuilt
from its id in each worker process and reset before every episode).

Where the tasks run (``connect``): an already initialised Ray (e.g. a test's
``ray.init(address="local", num_cpus=2)``) is used as it is; otherwise ``ray.init(address)``
with ``address`` from ``--ray-address``, else ``ray.init()``'s own resolution: the
``RAY_ADDRESS`` environment variable, then the cluster that ``ray start`` started on this
machine, else a new local Ray with one worker per core (shut down again at the end). So on a
cluster::

    ray start --head                 # on the head node; ray start --address=HEAD:6379 on others
    steer-env grid --backend ray ... # the same command as with --backend local

Every node needs the same steer-env installed (``pip install 'steer-env[dist]'``; plus the
``rl`` extra for SB3 controllers). What a worker builds: the named open-loop controllers and
the driver are built on the driver process (their signals come from its ``results/paper`` and
signal caches) and shipped to the workers as small objects; a controller whose factory does
not set ``ship_controller`` (an SB3 run directory) is built on the worker, so its run directory
must be readable there under the same path (a shared filesystem, or the same checkout).

Ray is imported only here, and this module only when the ray backend is chosen.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from baselines.controller import CellContext, ControllerFactory
from baselines.rollout import controller_meta, run_cell
from experiments.grid.spec import GridSpec
from steer_env.quantities import Cell

# envs of one worker process, reused across its tasks (keyed like the local backend's cache)
_WORKER_ENVS: dict[tuple[str, str], Any] = {}


def _unit(payload: Any, is_factory: bool, ctx: CellContext, spec_dict: Mapping[str, Any],
          cell: Cell) -> tuple[dict[str, Any], dict[str, Any]]:
    """One unit on a Ray worker: (run_cell's result, the controller's meta)."""
    import steer_env  # noqa: F401  (registers the ids in this worker process)

    ctrl = payload(ctx) if is_factory else payload
    spec = GridSpec(**{k: (tuple(v) if isinstance(v, list) else v)
                       for k, v in spec_dict.items()})
    return run_cell(ctrl, spec.track, Cell(*cell), spec.seeds, _WORKER_ENVS), \
        controller_meta(ctrl)


def connect(address: str | None = None) -> tuple[Any, bool]:
    """``(ray, started)``: Ray connected as the module docstring says; ``started``: this call
    initialised it (the caller shuts it down)."""
    try:
        import ray
    except ImportError as exc:
        raise ValueError("--backend ray needs Ray: pip install 'steer-env[dist]' "
                         f"({exc})") from exc
    if ray.is_initialized():
        return ray, False
    kwargs: dict[str, Any] = {"include_dashboard": False, "configure_logging": False}
    ray.init(address=address, **kwargs)
    return ray, True


# a task whose worker process died (killed, out of memory, a segfault) is run again up to this
# many times before the sweep gives up on its unit; a unit's own error is not retried
MAX_RETRIES = 3


def run_ray(todo: Sequence[tuple[str, ControllerFactory, Cell]], spec: GridSpec, out_dir: Path,
            contexts: Callable[[tuple[float, ...]], CellContext],
            done: Callable[[str, Cell, dict[str, Any], dict[str, Any]], None],
            address: str | None = None, max_in_flight: int | None = None,
            max_retries: int = MAX_RETRIES) -> None:
    """The ray backend (``experiments.grid.BACKENDS["ray"]``, the contract:
    ``experiments.grid.backend``): every unit of ``todo`` as a task
    (one CPU each), at most ``max_in_flight`` at a time (default 4 x the cluster's CPUs);
    ``done`` is called on the driver for each finished unit, in completion order. A task whose
    worker dies is retried (``max_retries``); a unit that still fails that way is left out
    while the rest run, and the sweep then raises ``SweepFailed`` naming those cells. A unit's
    own error (a controller that raises) cancels the rest and is raised as it is."""
    from experiments.errors import SweepFailed

    if not todo:
        return
    if not (isinstance(max_retries, int) and 0 <= max_retries <= 100):
        raise ValueError(f"max_retries = {max_retries!r} is out of range: allowed [0, 100]")
    ray, started = connect(address)
    failed: list[str] = []
    try:
        # retry_exceptions=False: only system failures (a dead worker) are retried
        remote = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=False)(_unit)
        limit = max_in_flight or max(1, 4 * int(ray.cluster_resources().get("CPU", 1)))
        spec_ref = ray.put(json.loads(json.dumps(spec.as_dict())))
        pending: dict[Any, tuple[str, Cell]] = {}
        queue = list(todo)
        queue.reverse()
        try:
            while queue or pending:
                while queue and len(pending) < limit:
                    name, factory, cell = queue.pop()
                    ctx = contexts(cell)
                    ship = bool(getattr(factory, "ship_controller", False))
                    payload = factory(ctx) if ship else factory
                    ref = remote.remote(payload, not ship, ctx, spec_ref, cell)
                    pending[ref] = (name, cell)
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    name, cell = pending.pop(ref)
                    try:
                        result, meta = ray.get(ref)
                    except ray.exceptions.RayTaskError:
                        raise  # the unit's own error, as the controller raised it
                    except ray.exceptions.RayError as exc:
                        failed.append(f"{name} at freeplay {cell[2]:g} rad, friction "
                                      f"{cell[3]:g} Nm ({type(exc).__name__})")
                        continue
                    done(name, cell, result, meta)
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
    finally:
        if started:
            ray.shutdown()
    if failed:
        from steer_env.provenance import current_command

        raise SweepFailed(
            f"{len(failed)} of {len(todo)} units failed on Ray after {max_retries} retries of "
            f"a crashed worker: {'; '.join(failed[:5])}" + (" ..." if len(failed) > 5 else "")
            + f"; the other units are cached in {out_dir / 'cells'}: rerun the same command "
            f"to compute only the missing ones ({current_command()})")


__all__ = ["MAX_RETRIES", "connect", "run_ray"]
