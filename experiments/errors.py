"""How a long command stops early with a message rather than a traceback (no imports: the
command line catches these before it has loaded anything heavy).

``SweepStopped``: a sweep (``steer-env grid``, ``reproduce``) that stopped before its end; its
message says what was kept and how to resume, and the command exits with ``exit_code``:
``SweepInterrupted`` on SIGINT (130), ``SweepFailed`` when units failed for reasons outside
them, e.g. a Ray worker that kept crashing (1).
"""

from __future__ import annotations


class SweepStopped(Exception):
    """A sweep that stopped before its end; the message says what is kept and how to resume."""

    exit_code = 1


class SweepInterrupted(SweepStopped):
    """SIGINT (Ctrl-C) during a sweep."""

    exit_code = 130


class SweepFailed(SweepStopped):
    """Units that could not be computed for reasons outside them (a crashed worker)."""

    exit_code = 1


__all__ = ["SweepFailed", "SweepInterrupted", "SweepStopped"]
