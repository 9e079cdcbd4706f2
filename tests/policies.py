"""Policies for the scorecard's tests (``module:function`` methods of ``steer-env score``)."""

import numpy as np


def zero(obs):
    """Steer straight ahead."""
    return np.zeros(1)


def left(obs):
    """Full left lock."""
    return np.ones(1)
