"""Checkpoints of the paper's stages, read back only when they hold what their part expects.

One JSON file per part in ``<out>/cache``.

A file is keyed by a hash of the settings (``settings_key``): another key means other settings
and is recomputed without a word. A file that is unreadable, not a JSON object, or whose stages
(points) lack a field, hold a value of the wrong kind or a NaN is corrupt: one warning line
names it, and the stages (points) from the first corrupt one on are recomputed.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from experiments.paper.cells import parse_jw
from steer_env.io import atomic_write_json
from steer_env.provenance import provenance
from steer_env.simulate import TERM_NAMES

# What a field's converter may raise when the value is not what it should be.
_BAD_VALUE = (KeyError, IndexError, TypeError, ValueError)


def settings_key(**settings: Any) -> str:
    """A short hash of JSON-able settings (the checkpoint key)."""
    blob = json.dumps(settings, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def read_json_object(path: Path) -> dict[str, Any] | None:
    """The JSON object in ``path``; None when it is missing, unreadable or not an object."""
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) else None


# --- field converters: each returns the value or raises one of _BAD_VALUE ---------------------
def number(v: Any) -> float:
    """A JSON number that is not NaN (inf allowed: a checkpoint may hold an infeasible miss)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v):
        raise ValueError(f"{v!r} is not a number")
    return float(v)


def integer(v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ValueError(f"{v!r} is not an integer")
    return v


def flag(v: Any) -> bool:
    if not isinstance(v, bool):
        raise ValueError(f"{v!r} is not true / false")
    return v


def jw_text(v: Any) -> float:
    """A Jw written by ``fmt_jw`` (the infinity sign or a number), as a float."""
    if not isinstance(v, str):
        raise ValueError(f"{v!r} is not a Jw string")
    return number(parse_jw(v))


def text_or_none(v: Any) -> str | None:
    if v is not None and not isinstance(v, str):
        raise ValueError(f"{v!r} is neither text nor null")
    return v


def vector(n: int) -> Callable[[Any], list[float]]:
    """A converter of a list of ``n`` numbers."""
    def convert(v: Any) -> list[float]:
        if not isinstance(v, list) or len(v) != n:
            raise ValueError(f"not a list of {n} numbers")
        return [number(a) for a in v]

    return convert


def terms(v: Any) -> dict[str, float]:
    """The three Jw terms by name."""
    if not isinstance(v, dict):
        raise ValueError(f"{v!r} is not an object of the terms {list(TERM_NAMES)}")
    return {name: number(v[name]) for name in TERM_NAMES}


def integers(v: Any) -> list[int]:
    if not isinstance(v, list):
        raise ValueError(f"{v!r} is not a list of integers")
    return [integer(a) for a in v]


def check_fields(obj: Any, fields: Mapping[str, Callable[[Any], Any]]) -> None:
    """Raise ValueError naming the first field of ``fields`` that ``obj`` lacks or that its
    converter rejects."""
    if not isinstance(obj, dict):
        raise ValueError("not a JSON object")
    for name, convert in fields.items():
        if name not in obj:
            raise ValueError(f"no {name!r}")
        try:
            convert(obj[name])
        except _BAD_VALUE as exc:
            raise ValueError(f"{name!r}: {exc}") from None


# --- the checkpoint ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Checkpoint:
    """One part's checkpoint file: ``path``, the settings ``key``, the ``seed`` its provenance
    records and ``log``, which gets the one warning line about a corrupt file."""

    path: Path
    key: str
    seed: int
    log: Callable[[str], None] = print

    def _load(self) -> dict[str, Any] | None:
        if not self.path.exists():
            return None
        data = read_json_object(self.path)
        if data is None:
            self.corrupt("not a readable JSON object")
            return None
        return data if data.get("key") == self.key else None

    def corrupt(self, why: str, then: str = "recomputing it") -> None:
        self.log(f"warning: cache file {self.path} is corrupt ({why}); {then}")

    def stages(self, check: Callable[[int, Any], None]) -> list[dict[str, Any]]:
        """The file's ``stages`` up to the first that ``check(index, stage)`` rejects (raising
        ValueError); [] when absent, for other settings or corrupt as a whole."""
        data = self._load()
        if data is None:
            return []
        stages = data.get("stages")
        if not isinstance(stages, list):
            self.corrupt("no list 'stages'")
            return []
        for k, st in enumerate(stages):
            try:
                check(k, st)
            except ValueError as exc:
                self.corrupt(f"stage {k + 1}: {exc}", f"recomputing from stage {k + 1} on")
                return stages[:k]
        return stages

    def points(self, fields: Mapping[str, Callable[[Any], Any]]) -> dict[str, dict[str, Any]]:
        """The file's ``points`` (name -> record) whose records have every field of
        ``fields``; {} when absent, for other settings or corrupt as a whole."""
        data = self._load()
        if data is None:
            return {}
        points = data.get("points")
        if not isinstance(points, dict):
            self.corrupt("no object 'points'")
            return {}
        good: dict[str, dict[str, Any]] = {}
        bad: list[str] = []
        for name, p in points.items():
            try:
                check_fields(p, fields)
                good[name] = p
            except ValueError as exc:
                bad.append(f"{name}: {exc}")
        if bad:
            self.corrupt(f"point {bad[0]}" + (f" and {len(bad) - 1} more" if len(bad) > 1
                                               else ""), "recomputing those points")
        return good

    def save(self, **body: Any) -> None:
        """The file (atomically) with the key, ``body`` and provenance."""
        atomic_write_json(self.path, {"key": self.key, **body,
                                      "provenance": provenance(seed=self.seed)})


__all__ = ["Checkpoint", "check_fields", "read_json_object", "settings_key"]
