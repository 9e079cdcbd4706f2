"""The Ray backend of ``steer-env grid`` against a local Ray started and stopped here: the same
table as the local backend, resumable across backends, Ray imported only when chosen."""

from __future__ import annotations

import subprocess
import sys

import pytest

ray = pytest.importorskip("ray", reason="ray is not installed (pip install 'steer-env[dist]')")

from experiments import grid  # noqa: E402

SPEC = grid.GridSpec("iso3888-2", (0.0, 0.05), (0.0, 4.05))
# cheap: the driver, and the nominal optimum read from results/paper's Fig. 12 (no optimising)
CONTROLLERS = ["driver", "optimum-nominal"]


def _table(result):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in result.rows]


@pytest.fixture(scope="module")
def local_ray():
    if ray.is_initialized():
        pytest.skip("a Ray is already initialised in this process")
    ray.init(address="local", num_cpus=2, include_dashboard=False, configure_logging=False)
    try:
        yield ray
    finally:
        ray.shutdown()


def test_ray_backend_equals_local_and_resumes(local_ray, tmp_path):
    ref = grid.run_grid(SPEC, CONTROLLERS, tmp_path / "local", progress=False)
    res = grid.run_grid(SPEC, CONTROLLERS, tmp_path / "ray", backend="ray", progress=False)
    assert res.computed == 8 and res.cached == 0
    assert _table(res) == _table(ref)
    assert res.controller_meta.keys() == ref.controller_meta.keys()
    # the Ray run's cache resumes on the local backend: nothing done twice
    again = grid.run_grid(SPEC, CONTROLLERS, tmp_path / "ray", progress=False)
    assert again.computed == 0 and _table(again) == _table(ref)
    assert ray.is_initialized()  # a Ray the caller started is left running


def test_ray_task_error_reaches_the_caller(local_ray, tmp_path):
    spec = grid.GridSpec("iso3888-1", (0.0,), (0.0,))
    with pytest.raises(ValueError, match="track"):
        # a policy trained on another track: the worker's error comes back as a ValueError
        from baselines import controller
        from experiments import controllers
        class _Wrong:
            def __call__(self, ctx):
                return controller.PolicyController(lambda obs: [0.0], name="wrong",
                                                   env_id="steer_env/ISO3888-2-v0")

        controllers.register_controller("wrong-track", _Wrong())
        try:
            grid.run_grid(spec, ["wrong-track"], tmp_path, backend="ray", progress=False)
        finally:
            controllers.CONTROLLERS.pop("wrong-track")


def test_ray_is_imported_only_with_the_ray_backend(tmp_path):
    code = ("import sys; from experiments import grid; "
            "grid.run_grid(grid.GridSpec('iso3888-2', (0.0,), (0.0,)), ['driver'], sys.argv[1], "
            "progress=False); print('ray' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "False"


def test_cli_backend_ray(local_ray, tmp_path, capsys):
    from experiments.cli import main

    argv = ["grid", "--track", "iso3888-2", "--controllers", "driver", "--freeplay-rad", "0",
            "0.05", "--friction-nm", "0", "--out-dir", str(tmp_path), "--no-progress",
            "--no-plots", "--backend", "ray"]
    assert main(argv) == 0
    assert "2 units computed (2 not cached yet), 0 from the cache" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:
        main([*argv[:-2], "--ray-address", "auto"])
    assert exc.value.code == 2 and "--ray-address needs --backend ray" in \
        capsys.readouterr().err


class _Killer:
    """A factory whose controller kills its Ray worker process at its first action, as long as
    ``marker`` holds a positive count of kills left (the worker's death is what Ray retries)."""

    ship_controller = True

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def identity(self, ctx):
        return {"kind": "killer"}

    def __call__(self, ctx):
        import os
        import signal as sig
        from pathlib import Path

        from baselines.controller import PolicyController

        marker = Path(self.marker)

        def policy(obs):
            left = int(marker.read_text())
            if left > 0:
                marker.write_text(str(left - 1))
                os.kill(os.getpid(), sig.SIGKILL)
            return [0.0]

        return PolicyController(policy, name="killer", env_kwargs={"action_mode": "angle"})


def test_a_killed_worker_is_retried(local_ray, tmp_path):
    """Finding 6: one worker killed mid-sweep aborted it with a raw WorkerCrashedError."""
    from experiments import controllers

    marker = tmp_path / "kills"
    marker.write_text("1")
    controllers.register_controller("killer", _Killer(str(marker)))
    try:
        spec = grid.GridSpec("iso3888-2", (0.0,), (0.0,))
        res = grid.run_grid(spec, ["killer", "driver"], tmp_path / "out", backend="ray",
                            progress=False)
        assert res.computed == 2 and marker.read_text() == "0"  # killed once, then retried
        local = grid.run_grid(spec, ["killer"], tmp_path / "local", progress=False)
        assert _table(res)[0] == _table(local)[0]
    finally:
        controllers.CONTROLLERS.pop("killer")


def test_a_sweep_whose_worker_keeps_dying_names_the_cell_and_how_to_resume(local_ray, tmp_path,
                                                                           capsys):
    from experiments import controllers
    from experiments.cli import main

    marker = tmp_path / "kills"
    marker.write_text("100")
    controllers.register_controller("killer", _Killer(str(marker)))
    try:
        argv = ["grid", "--track", "iso3888-2", "--controllers", "killer", "driver",
                "--freeplay-rad", "0", "--friction-nm", "0", "--out-dir", str(tmp_path),
                "--no-progress", "--no-plots", "--backend", "ray"]
        with pytest.raises(SystemExit) as exc:
            main(argv)
        err = capsys.readouterr().err
        assert exc.value.code == 1 and "Traceback" not in err
        assert "1 of 2 units failed on Ray after 3 retries of a crashed worker: killer at " \
               "freeplay 0 rad, friction 0 Nm (WorkerCrashedError)" in err
        assert "rerun the same command to compute only the missing ones" in err
        assert len(list((tmp_path / "cells" / "driver").glob("*.json"))) == 1  # kept
        marker.write_text("0")  # the cause fixed: the rerun computes the missing unit only
        assert main(argv) == 0
        assert "1 units computed (1 not cached yet), 1 from the cache" in \
            capsys.readouterr().out
    finally:
        controllers.CONTROLLERS.pop("killer")
