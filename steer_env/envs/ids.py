"""The ids' names and the legacy aliases of the paper-exact ids (no Gymnasium, no env code: the
registry, the entry points and the adapters share it).

The paper-exact task (the paper's criterion as the reward, DESIGN.md section 7) was first
registered as ``steer_env/<Track>-v0``: under the learning benchmark's name, whose ``-v1`` and
``-v2`` made Gymnasium call it out of date although the grid sweeps and the paper reproduction
use it. Its ids are ``steer_env/<Track>-Paper-v0`` now; the old ones stay registered as
aliases (the same env, bitwise) whose entry points warn with a ``FutureWarning`` naming the
new id (``warn_legacy``).
"""

from __future__ import annotations

import warnings
from typing import Any

# track -> the name its ids carry
ID_NAMES = {"iso3888-2": "ISO3888-2", "iso3888-1": "ISO3888-1", "overtaking": "Overtaking"}
# the paper-exact task's name beside the track's (its ids: steer_env/<Track>-Paper-v0)
PAPER_SUFFIX = "-Paper"


def paper_id(track: str) -> str:
    """The paper-exact task's id on ``track`` (``steer_env/<Track>-Paper-v0``)."""
    return f"steer_env/{ID_NAMES[track]}{PAPER_SUFFIX}-v0"


# track -> the paper task's first id on it
_LEGACY_BY_TRACK = {t: f"steer_env/{name}-v0" for t, name in ID_NAMES.items()}
# the paper task's first ids (steer_env/<Track>-v0) -> its ids now
LEGACY_ALIASES: dict[str, str] = {old: paper_id(t) for t, old in _LEGACY_BY_TRACK.items()}


def strip_module(env_id: str) -> str:
    """``env_id`` without a Gymnasium ``module:`` prefix (``steer_env:steer_env/...``)."""
    return env_id.split(":", 1)[-1]


def canonical_id(env_id: str, *, warn: bool = True) -> str:
    """``env_id`` without a ``module:`` prefix, a legacy alias replaced by its id now (with
    ``warn_legacy``'s ``FutureWarning`` unless ``warn`` is False)."""
    name = strip_module(env_id)
    if name in LEGACY_ALIASES:
        if warn:
            warn_legacy(name, stacklevel=4)
        return LEGACY_ALIASES[name]
    return name


def warn_legacy(old_id: str, stacklevel: int = 3) -> None:
    """The deprecation of a legacy alias: a ``FutureWarning`` (meant for users, shown by
    default)."""
    warnings.warn(
        f"{old_id} is the paper-exact task's old id: it is now {LEGACY_ALIASES[old_id]} (the "
        f"same env, bitwise; {old_id} is an alias that will be removed in a later release, "
        "and Gymnasium's 'out of date' warning on it is about the learning benchmark's "
        "-v1 / -v2, another task)", FutureWarning, stacklevel=stacklevel)


def warn_legacy_kwargs(kwargs: dict[str, Any], stacklevel: int) -> None:
    """``warn_legacy`` for the alias of the track an entry point's ``kwargs`` name (the alias
    and the new id share their keywords)."""
    warn_legacy(_LEGACY_BY_TRACK[str(kwargs.get("track", "iso3888-2"))],
                stacklevel=stacklevel + 1)


__all__ = ["ID_NAMES", "LEGACY_ALIASES", "PAPER_SUFFIX", "canonical_id", "paper_id",
           "strip_module", "warn_legacy", "warn_legacy_kwargs"]
