"""The commands' figures drawn in a forked child are the figures drawn in this process."""

import subprocess
import sys
import textwrap
import threading

import pytest

from experiments.cli.plot_process import PlotProcess, can_fork

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="the plotting child is forked on Linux only")


def _fresh_process(code: str) -> str:
    """Run ``code`` in a new interpreter (one thread, so ``PlotProcess`` forks); its stdout."""
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


@linux_only
def test_a_forked_figure_is_the_in_process_figure_byte_for_byte(tmp_path):
    out = _fresh_process(f"""
        from pathlib import Path
        from experiments.cli.plot_process import PlotProcess
        with PlotProcess() as plots:
            from baselines.sinusoid import TwoPulse
            from steer_env import SteeringParams, simulate
            from steer_env.render.figures import plot_runs
            r = simulate(TwoPulse(0.5, 1.8, 0.4, 2.5, 1.4, 0.35), track="iso3888-2",
                         steering=SteeringParams(freeplay_rad=0.05))
            forked = plots.submit(plot_runs, [r], Path({str(tmp_path)!r}) / "child.png",
                                  labels=["a"], title="t").result()
            print(plots.forked, forked)
        plot_runs([r], Path({str(tmp_path)!r}) / "here.png", labels=["a"], title="t")
        """)
    was_forked, path = out.split()
    assert was_forked == "True"
    child = (tmp_path / "child.png").read_bytes()
    assert path == str(tmp_path / "child.png") and child[:8] == b"\x89PNG\r\n\x1a\n"
    assert child == (tmp_path / "here.png").read_bytes()


@linux_only
def test_an_error_in_the_child_is_raised_by_result_with_its_message(tmp_path):
    out = _fresh_process(f"""
        from experiments.cli.plot_process import PlotProcess
        from steer_env.io import atomic_write_text
        with PlotProcess() as plots:
            f = plots.submit(atomic_write_text, {str(tmp_path)!r}, "x")
            try:
                f.result()
            except ValueError as exc:
                print(plots.forked, exc)
        """)
    assert out.strip() == f"True output path {str(tmp_path)!r} is a directory; give a file name"


def test_in_process_the_future_holds_the_result_or_the_error(tmp_path):
    from steer_env.io import atomic_write_text

    with PlotProcess(fork=False) as plots:
        assert not plots.forked
        assert plots.submit(atomic_write_text, tmp_path / "a.txt", "x").result() == (
            tmp_path / "a.txt")
        bad = plots.submit(atomic_write_text, tmp_path, "x")
        with pytest.raises(ValueError, match="is a directory"):
            bad.result()
    assert (tmp_path / "a.txt").read_text() == "x"


def test_no_fork_from_a_process_with_another_thread():
    release = threading.Event()
    t = threading.Thread(target=release.wait)
    t.start()
    try:
        assert not can_fork()
        assert not PlotProcess().forked
    finally:
        release.set()
        t.join()


def test_a_failed_fork_draws_in_this_process(tmp_path, monkeypatch):
    from steer_env.io import atomic_write_text

    def no_fork(*args, **kwargs):
        raise BlockingIOError(11, "Resource temporarily unavailable")

    monkeypatch.setattr("multiprocessing.context.ForkContext.Process", no_fork)
    with PlotProcess(fork=True) as plots:
        assert not plots.forked
        assert plots.submit(atomic_write_text, tmp_path / "a.txt", "x").result() == (
            tmp_path / "a.txt")
