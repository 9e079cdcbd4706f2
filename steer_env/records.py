"""One validated reader for every cache and result file the project writes and reads back
(grid units, optimised signals, grids, scorecards): the JSON parsed, its schema checked field by
field (kind, finite, range), and one rule for a bad file: a warning line naming it and the
first bad field, and the caller recomputes what the file held (``read_checked``).

A schema is a mapping ``{field: converter}``; a converter returns the field's value or raises
``ValueError`` / ``TypeError`` saying what is wrong. The converters here cover our files: finite
numbers in a range, nullable ones (null = infinite or absent, as our writers store inf),
integers, flags, text, lists and mappings of them, nested records.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

Converter = Callable[[Any], Any]


class BadRecord(ValueError):
    """A file that is not what its reader expects (the message names the field)."""


def read_json(path: str | Path) -> Any:
    """The JSON value in ``path``; ``BadRecord`` when it cannot be read or parsed (truncated,
    not UTF-8, not JSON) or holds a ``NaN`` literal (Python's json writes one for a NaN; no
    number of ours is NaN). ``Infinity`` reads as inf (the paper's tables hold it); the
    converters refuse it where a finite number is expected."""
    def constant(name: str) -> float:
        if name == "NaN":
            raise BadRecord("holds NaN, not a number")
        return math.inf if name == "Infinity" else -math.inf

    try:
        return json.loads(Path(path).read_bytes().decode("utf-8"), parse_constant=constant)
    except OSError as exc:
        raise BadRecord(f"unreadable ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise BadRecord("not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise BadRecord(f"not valid JSON, truncated? ({exc.msg} at line {exc.lineno})") from None


# --- converters ----------------------------------------------------------------------------------
def number(lo: float = -math.inf, hi: float = math.inf) -> Converter:
    """A finite JSON number in [lo, hi] (a bool is not a number)."""
    def convert(v: Any) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{v!r} is not a finite number")
        if not lo <= v <= hi:
            raise ValueError(f"{v!r} is out of range [{lo:g}, {hi:g}]")
        return float(v)

    return convert


def nullable(convert: Converter) -> Converter:
    """``convert``'s value, or None for a JSON null (inf or absent, as our writers store it)."""
    def wrapped(v: Any) -> Any:
        return None if v is None else convert(v)

    return wrapped


def integer(lo: int = 0, hi: int = 2**62) -> Converter:
    def convert(v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise ValueError(f"{v!r} is not an integer")
        if not lo <= v <= hi:
            raise ValueError(f"{v!r} is out of range [{lo}, {hi}]")
        return v

    return convert


def flag(v: Any) -> bool:
    if not isinstance(v, bool):
        raise ValueError(f"{v!r} is not true / false")
    return v


def text(v: Any) -> str:
    if not isinstance(v, str):
        raise ValueError(f"{v!r} is not text")
    return v


def anything(v: Any) -> Any:
    return v


def list_of(convert: Converter, min_len: int = 0, max_len: int | None = None) -> Converter:
    def wrapped(v: Any) -> list[Any]:
        if not isinstance(v, list):
            raise ValueError(f"{_short(v)} is not a list")
        if len(v) < min_len or (max_len is not None and len(v) > max_len):
            raise ValueError(f"a list of {len(v)} items (allowed "
                             f"{min_len}..{'' if max_len is None else max_len})")
        out = []
        for i, item in enumerate(v):
            try:
                out.append(convert(item))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"[{i}]: {exc}") from None
        return out

    return wrapped


def mapping_of(convert: Converter) -> Converter:
    """A JSON object of text keys to ``convert``'s values."""
    def wrapped(v: Any) -> dict[str, Any]:
        if not isinstance(v, dict):
            raise ValueError(f"{_short(v)} is not an object")
        out = {}
        for k, item in v.items():
            try:
                out[k] = convert(item)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"[{k!r}]: {exc}") from None
        return out

    return wrapped


def record(schema: Mapping[str, Converter]) -> Converter:
    """A JSON object with every field of ``schema`` (others allowed), each converted."""
    def wrapped(v: Any) -> dict[str, Any]:
        return check(v, schema)

    return wrapped


def check(obj: Any, schema: Mapping[str, Converter], where: str = "") -> dict[str, Any]:
    """``obj`` with the fields of ``schema`` converted (others kept as they are); a
    ``BadRecord`` names the first field that is missing or that its converter rejects."""
    if not isinstance(obj, dict):
        raise BadRecord(f"{where or 'the file'} is not a JSON object")
    out = dict(obj)
    for name, convert in schema.items():
        field = f"{where}.{name}" if where else name
        if name not in obj:
            raise BadRecord(f"no field {field!r}")
        try:
            out[name] = convert(obj[name])
        except BadRecord as exc:
            raise BadRecord(f"{field}{str(exc).removeprefix('the file')}") from None
        except (TypeError, ValueError) as exc:
            raise BadRecord(f"{field}: {exc}") from None
    return out


def _short(v: Any) -> str:
    s = repr(v)
    return s if len(s) <= 40 else s[:37] + "..."


# --- the one rule for a bad file ----------------------------------------------------------------
def read_checked(path: str | Path, validate: Callable[[Any], Any], what: str,
                 warn: Callable[[str], None] | None = print,
                 then: str = "recomputing it") -> Any | None:
    """``validate(json of path)``, or None: silently when the file does not exist; with one
    warning line naming the file, what it should be and why it is not (``then``: what the
    caller does instead) when it cannot be read or ``validate`` raises ``ValueError`` /
    ``TypeError`` / ``KeyError``."""
    p = Path(path)
    if not p.exists():
        return None
    try:
        return validate(read_json(p))
    except (BadRecord, KeyError, TypeError, ValueError) as exc:
        if warn is not None:
            warn(f"warning: {p} is not a sound {what} ({exc}); {then}")
        return None


__all__ = ["BadRecord", "Converter", "anything", "check", "flag", "integer", "list_of",
           "mapping_of", "nullable", "number", "read_checked", "read_json", "record", "text"]
