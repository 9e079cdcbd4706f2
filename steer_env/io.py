"""Atomic file output (write to a temporary file beside the target, then rename: a job killed
mid-write leaves the previous file or none, never a half-written one), the output-path rule
every command follows (``output_dir``, ``output_file``, ``name_inside``) and the lock that makes
a directory one process's at a time (``dir_lock``).
"""

from __future__ import annotations

import fcntl
import json
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

LOCK = ".lock"


def atomic_write(path: str | os.PathLike[str], write: Callable[[str], None]) -> Path:
    """Call ``write(tmp_path)`` and rename the result onto ``path``.

    A symlink is written through (its target is replaced, in the target's folder); anything
    that exists and is not a regular file (a directory, a device, a FIFO) is refused with a
    ValueError, as is an empty path.
    """
    if str(path) == "":
        raise ValueError("output path is empty")
    target = Path(path)
    if target.is_symlink():
        target = target.resolve()
    if target.exists() and not target.is_file():
        kind = "a directory" if target.is_dir() else "not a regular file"
        raise ValueError(f"output path {str(path)!r} is {kind}; give a file name")
    if target.parent.exists() and not target.parent.is_dir():
        raise ValueError(f"output path {str(path)!r}: {str(target.parent)!r} is not a folder")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise storage_error(f"output path {str(path)!r}: cannot create its folder", exc) from exc
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix,
                                   dir=target.parent)
    except OSError as exc:
        raise storage_error(f"output path {str(path)!r}: cannot write there", exc) from exc
    os.close(fd)
    try:
        write(tmp)
        # mkstemp creates 0600; give the file the permissions a plain open() would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except OSError as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise storage_error(f"output path {str(path)!r}: writing failed", exc) from exc
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return target


def storage_error(what: str, exc: OSError) -> ValueError:
    """``what`` and the system's reason (e.g. "Read-only file system", "No space left on
    device", "Permission denied") as the ValueError the CLI prints with exit code 2; the
    reason only, not the temporary file's name that ``str(exc)`` would add."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    return ValueError(f"{what}: {reason}")


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """``data`` to ``path`` atomically. Libraries that write files of their own and report a
    full disk as something other than an OSError (torch.save, imageio's GIF writer) encode to
    bytes first and write them here, so a failed write is always an OSError."""
    def _w(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            fh.write(data)

    return atomic_write(path, _w)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    def _w(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)

    return atomic_write(path, _w)


def atomic_write_json(path: str | os.PathLike[str], obj: Any) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=_jsonable)
                             + "\n")


def _jsonable(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def atomic_savefig(fig: Any, path: str | os.PathLike[str], **kwargs: Any) -> Path:
    """``fig.savefig`` through a temporary file; the format follows ``path``'s suffix. A PNG
    carries its provenance in text chunks (``provenance.png_metadata``: the command and the
    commit; keys the caller gives in ``metadata`` win)."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    if fmt == "png":
        from steer_env.provenance import png_metadata

        kwargs["metadata"] = {**png_metadata(), **(kwargs.get("metadata") or {})}
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format=fmt, **kwargs))


# --- the output-path rule -----------------------------------------------------------------------
# One rule for every command (``simulate`` had it first): an empty path, a file where a folder is
# expected (or a folder where a file is), and a name given inside a run or output directory that
# leaves it are refused, naming the option and the path. Callers take a default only when the
# option is absent (None), never for an empty or otherwise unusable value, so a committed
# results folder is written only when named or as the command's documented default.
def output_dir(option: str, value: str | os.PathLike[str]) -> Path:
    """``value`` as an output folder: refused (ValueError naming ``option``) when empty or when
    it exists and is not a folder."""
    text = os.fspath(value)
    if text.strip() == "":
        raise ValueError(f"{option}: the path is empty; give a folder")
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{option} {text!r} is a file, not a folder")
    return path


def output_file(option: str, value: str | os.PathLike[str]) -> Path:
    """``value`` as an output file: refused when empty, when it names a folder (it exists as
    one, or ends with a separator) or when its parent exists and is not a folder."""
    text = os.fspath(value)
    if text.strip() == "":
        raise ValueError(f"{option}: the path is empty; give a file name")
    path = Path(text)
    if path.is_dir() or text.endswith(("/", os.sep)):
        raise ValueError(f"{option} {text!r} is a folder; give a file name")
    if path.parent.exists() and not path.parent.is_dir():
        raise ValueError(f"{option} {text!r}: {str(path.parent)!r} is not a folder")
    return path


def name_inside(option: str, name: str, root: str | os.PathLike[str]) -> Path:
    """``root / name`` for a name given inside a run or output directory: refused when empty,
    absolute, or when it leaves ``root`` (``..``)."""
    text = str(name)
    if text.strip() == "":
        raise ValueError(f"{option}: the name is empty")
    rel = Path(text)
    base = Path(root)
    target = base / rel
    inside = os.path.realpath(target).startswith(os.path.realpath(base) + os.sep)
    if rel.is_absolute() or ".." in rel.parts or not inside:
        raise ValueError(f"{option} {text!r} is outside {str(base)!r}: give a name inside it "
                         "(no absolute path, no '..')")
    return target


# --- one process per directory ------------------------------------------------------------------
_HELD: dict[str, int] = {}  # this process's locks: real path -> nesting depth


@contextmanager
def dir_lock(directory: str | os.PathLike[str], option: str,
             holder: str = "another process") -> Iterator[Path]:
    """An exclusive lock on ``directory`` (created if needed) while the block runs: its
    ``.lock`` file held with ``flock`` (the OS releases it when the process dies, however it
    dies). Re-entrant within this process (a command holding its out-dir may call a function
    that takes the same lock); another process gets a ValueError naming ``option``, the folder
    and the holder's PID."""
    path = Path(directory)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise storage_error(f"{option} {str(path)!r}: cannot create it", exc) from exc
    key = os.path.realpath(path)
    if key in _HELD:
        _HELD[key] += 1
        try:
            yield path
        finally:
            _HELD[key] -= 1
        return
    try:
        fd = os.open(path / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise storage_error(f"{option} {str(path)!r}: cannot create its {LOCK} file",
                            exc) from exc
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            raise ValueError(f"{option} {str(path)!r} is in use by {holder} (PID {pid}); wait "
                             f"for it to finish or choose another {option}") from None
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, str(os.getpid()).encode(), 0)
        except OSError as exc:
            raise storage_error(f"{option} {str(path)!r}: cannot write its {LOCK} file",
                                exc) from exc
        _HELD[key] = 1
        try:
            yield path
        finally:
            del _HELD[key]
    finally:
        os.close(fd)
