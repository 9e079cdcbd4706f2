"""Sweeps lose nothing and race with nothing (issue 23, findings 5 and 7): SIGINT and SIGKILL in
every stage of ``steer-env grid`` (the signals' optimisation, the units) and ``steer-env
reproduce`` (the paper, a grid), each in a subprocess: SIGINT exits 130 with a message saying
what is kept and how to resume, never a traceback; what finished is on disk and whole; the rerun
does only the rest. Two sweeps (or two reproduces) on one out-dir: the second is refused."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from baselines import named
from baselines.driver import PreviewDriver
from baselines.optimise import OptimiseConfig
from experiments import controllers, grid
from experiments.cli import main

ROOT = Path(__file__).resolve().parents[1]
# a per-cell optimisation of about a second on the loaded 2-core machine, one cell a chunk
CFG = OptimiseConfig(popsize=8, n_starts=2, max_generations=25, n_screen=32, patience=5,
                     min_restart_generations=5)
# iso3888-1 has no Fig. 12 cells: optimum-cell optimises every cell
SIGNAL_ARGS = ["--track", "iso3888-1", "--controllers", "optimum-cell", "--freeplay-rad",
               "0.01", "0.02", "0.03", "0.04", "--friction-nm", "1", "--no-progress",
               "--no-plots"]
UNIT_ARGS = ["--track", "iso3888-2", "--controllers", "slow-driver", "--freeplay-rad", "0",
             "0.05", "--friction-nm", "0", "4.05", "--no-progress", "--no-plots"]


class SlowDriver(PreviewDriver):
    """The driver, slowed down so that a signal lands mid-sweep."""

    def reset(self, env, info):
        time.sleep(float(os.environ.get("SLOW_DRIVER_S", "0")))
        super().reset(env, info)


def _script(argv: list[str]) -> str:
    return textwrap.dedent(f"""
        import signal, sys
        signal.signal(signal.SIGINT, signal.default_int_handler)  # not ignored as inherited
        sys.path.insert(0, {str(ROOT / "tests")!r})
        from baselines import named
        from experiments import controllers
        from experiments.cli import main
        from test_sweep_faults import CFG, SlowDriver
        named.CELL_CONFIG, named.SIGNAL_CHUNK = CFG, 1
        controllers.register_controller("slow-driver", lambda ctx: SlowDriver())
        sys.exit(main({argv!r}))
    """)


def _start(argv: list[str], slow_s: float = 0.0) -> subprocess.Popen:
    env = {**os.environ, "SLOW_DRIVER_S": str(slow_s), "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-c", _script(argv)], env=env, cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _when(ready: Callable[[], bool], proc: subprocess.Popen, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if ready():
            return
        time.sleep(0.02)
    out, err = proc.communicate(timeout=30) if proc.poll() is not None else ("", "")
    proc.kill()
    pytest.fail(f"the process ended (or timed out) before the fault could be injected: "
                f"{out[-500:]} {err[-1500:]}")


def _files(d: Path) -> list[Path]:
    """The unit files in ``d``; not a temporary ``.<name>.*.json`` that a SIGKILL inside an
    atomic write leaves behind (pathlib's glob matches dotfiles)."""
    return sorted(p for p in d.glob("*.json") if not p.name.startswith(".")) if d.is_dir() \
        else []


def _stop(proc: subprocess.Popen, sig: int) -> tuple[int, str]:
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err


@pytest.fixture
def cfg(monkeypatch):
    monkeypatch.setattr(named, "CELL_CONFIG", CFG)
    monkeypatch.setattr(named, "SIGNAL_CHUNK", 1)
    monkeypatch.setitem(controllers.CONTROLLERS, "slow-driver", lambda ctx: SlowDriver())
    named._VERIFIED.clear()
    yield
    named._VERIFIED.clear()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_grid_stopped_while_optimising_signals_keeps_them(sig, tmp_path, cfg, capsys):
    """Finding 5: SIGINT 30 s into the signals' optimisation left no out-dir at all."""
    out = tmp_path / "grid"
    proc = _start(["grid", *SIGNAL_ARGS, "--out-dir", str(out)])
    signals = out / "signals"
    _when(lambda: len(_files(signals)) >= 1, proc)
    code, err = _stop(proc, sig)
    kept = _files(signals)
    assert 1 <= len(kept) < 4
    for f in kept:  # whole, keyed files
        assert json.loads(f.read_text())["key"]["kind"] == "optimum-cell"
    if sig == signal.SIGINT:
        assert code == 130 and "Traceback" not in err
        assert "interrupted while preparing the controllers' signals" in err
        assert "rerun the same command to resume (steer-env grid (called from Python))" in err
    else:
        assert code == -signal.SIGKILL
    stamps = {f: f.stat().st_mtime_ns for f in kept}
    assert main(["grid", *SIGNAL_ARGS, "--out-dir", str(out)]) == 0
    assert "4 units computed (4 not cached yet), 0 from the cache" in capsys.readouterr().out
    assert len(_files(signals)) == 4
    for f, stamp in stamps.items():  # the rerun optimised only the missing cells
        assert f.stat().st_mtime_ns == stamp, f"{f.name} was optimised again"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_grid_stopped_while_running_units_resumes(sig, tmp_path, cfg, capsys):
    out = tmp_path / "grid"
    proc = _start(["grid", *UNIT_ARGS, "--out-dir", str(out)], slow_s=0.4)
    cells = out / "cells" / "slow-driver"
    _when(lambda: len(_files(cells)) >= 1, proc)
    code, err = _stop(proc, sig)
    done = len(_files(cells))
    assert 1 <= done < 4
    if sig == signal.SIGINT:
        assert code == 130 and "Traceback" not in err
        assert f"interrupted while running the units: {done} of 4 units are cached in " \
               f"{out / 'cells'}" in err
    assert main(["grid", *UNIT_ARGS, "--out-dir", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"{4 - done} units computed ({4 - done} not cached yet), {done} from the cache" in \
        printed


def test_two_sweeps_on_one_out_dir(tmp_path, cfg, capsys):
    """Finding 5: both computed everything, and the last to finish owned grid.json."""
    out = tmp_path / "grid"
    proc = _start(["grid", *UNIT_ARGS, "--out-dir", str(out)], slow_s=0.4)
    try:
        _when(lambda: (out / "cells").is_dir(), proc)
        with pytest.raises(SystemExit) as exc:
            main(["grid", *UNIT_ARGS, "--out-dir", str(out)])
        err = capsys.readouterr().err
        assert exc.value.code == 2
        assert f"--out-dir {str(out)!r} is in use by another sweep (PID {proc.pid})" in err
        with pytest.raises(ValueError, match="in use by another sweep"):
            grid.run_grid(grid.GridSpec("iso3888-2", (0.0,), (0.0,)), ["driver"], out,
                          progress=False)
    finally:
        proc.kill()
        proc.communicate(timeout=30)
    # the lock died with its holder: the next sweep runs
    assert main(["grid", *UNIT_ARGS, "--out-dir", str(out)]) == 0


REPRODUCE = ["reproduce", "--skip-paper", "--tracks", "iso3888-2", "--controllers",
             "slow-driver", "--agents", "--freeplay-rad", "0", "0.05", "--friction-nm", "0",
             "4.05", "--no-progress"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_reproduce_stopped_in_its_grid_stage_resumes(sig, tmp_path, cfg, capsys):
    out = tmp_path / "results"
    proc = _start([*REPRODUCE, "--out", str(out)], slow_s=0.4)
    cells = out / "grid" / "iso3888-2" / "cells" / "slow-driver"
    _when(lambda: len(_files(cells)) >= 1, proc)
    code, err = _stop(proc, sig)
    done = len(_files(cells))
    if sig == signal.SIGINT:
        assert code == 130 and "Traceback" not in err
        assert "interrupted while running the units" in err and "rerun the same command" in err
    assert not (out / "README.md").exists()
    logs: list[str] = []
    from experiments.reproduce import run_reproduce

    run_reproduce(out, tracks=["iso3888-2"], controllers=["slow-driver"], agents=[],
                  freeplay_rad=(0.0, 0.05), friction_nm=(0.0, 4.05), paper=False,
                  progress=False, log=logs.append)
    assert f"  iso3888-2: {4 - done} units computed ({4 - done} not cached yet), {done} " \
           "from the cache" in logs
    assert (out / "README.md").is_file()


def test_reproduce_interrupted_in_its_paper_stage(tmp_path):
    """No paper cache in a new folder: the paper stage optimises (minutes); SIGINT stops it
    with the message, its finished parts cached."""
    out = tmp_path / "results"
    proc = _start(["reproduce", "--out", str(out), "--tracks", "iso3888-2", "--controllers",
                   "driver", "--agents", "--freeplay-rad", "0", "--friction-nm", "0",
                   "--no-progress"])
    _when(lambda: (out / "paper").is_dir() or (out / ".lock").is_file(), proc)
    time.sleep(2.0)
    code, err = _stop(proc, signal.SIGINT)
    assert code == 130 and "Traceback" not in err
    assert f"interrupted in the paper stage: its finished parts are cached in " \
           f"{out / 'paper' / 'cache'}; rerun the same command to resume" in err


def test_two_reproduces_on_one_results_folder(tmp_path, cfg, capsys):
    out = tmp_path / "results"
    proc = _start([*REPRODUCE, "--out", str(out)], slow_s=0.4)
    try:
        _when(lambda: (out / "grid" / "iso3888-2" / "cells").is_dir(), proc)
        with pytest.raises(SystemExit) as exc:
            main([*REPRODUCE, "--out", str(out)])
        assert exc.value.code == 2
        assert f"--out {str(out)!r} is in use by another reproduce (PID {proc.pid})" in \
            capsys.readouterr().err
    finally:
        proc.kill()
        proc.communicate(timeout=30)
