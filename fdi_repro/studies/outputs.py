"""Writing results: JSON-ready values and atomic files.

An interrupted command must never leave a truncated ``summary.json`` or ``runs.csv`` that looks
complete: every file is written to a temporary file in the same directory and renamed over the
target (``os.replace`` is atomic on POSIX and Windows), so a reader sees the old file or the new
one, never half of one.

The temporary file is created with mode ``0o666`` and the process's umask applied by the
operating system, as ``open`` does, so a result file gets the permissions of any other file
the user creates (``0o644`` under the usual umask ``022``), not the ``0o600`` of
:func:`tempfile.mkstemp`.
"""

from __future__ import annotations

import json
import math
import os
import secrets
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = ["to_jsonable", "atomic_write", "atomic_path", "write_text", "write_json"]


def to_jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars/arrays, dataclasses and tuples made JSON types.

    Non-finite floats become ``None`` (JSON has no NaN), dict keys become strings.
    """
    if is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable(asdict(obj))
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if obj is None or isinstance(obj, (str, int)):
        return obj
    return repr(obj)  # e.g. a user's threshold callable or plant object


def _new_temporary(target: Path) -> tuple[int, Path]:
    """Create (exclusively) a new temporary file beside ``target``: ``(descriptor, path)``.

    Its name keeps ``target``'s suffix (matplotlib infers the format of a figure from it); its
    mode is ``0o666`` less the umask, as for any file the user creates.
    """
    target.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(100):
        tmp = target.parent / f".{target.name}.{secrets.token_hex(4)}.tmp{target.suffix}"
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:  # pragma: no cover - 32 random bits collided
            continue
    raise FileExistsError(f"no free temporary name beside {target}")  # pragma: no cover


def _discard(tmp: Path) -> None:
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass


def atomic_write(
    path: str | os.PathLike, write: Callable[[IO[str]], object], newline: str | None = None
) -> Path:
    """Call ``write(fh)`` on a temporary text file beside ``path``, then rename it to ``path``.

    What ``write`` returns is not used.

    The temporary file is removed if ``write`` raises (a ``KeyboardInterrupt`` included);
    ``path`` is untouched in that case.  The file gets the permissions of a new file under
    the process's umask.
    """
    target = Path(path)
    fd, tmp = _new_temporary(target)
    try:
        with os.fdopen(fd, "w", newline=newline, encoding="utf-8") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        _discard(tmp)
        raise
    return target


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path beside ``path`` to write by name (a figure's ``savefig``); renamed to
    ``path`` when the ``with`` block ends, removed if it raises.

    The temporary file exists (empty, with the umask's permissions) when the block starts and
    has ``path``'s suffix, so writers that infer a format from the name (matplotlib) work.

    Examples
    --------
    >>> with atomic_path(out / "fig1.png") as tmp:  # doctest: +SKIP
    ...     fig.savefig(tmp)
    """
    target = Path(path)
    fd, tmp = _new_temporary(target)
    os.close(fd)
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        _discard(tmp)
        raise


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    return atomic_write(path, lambda fh: fh.write(text))


def write_json(path: str | os.PathLike, obj: Any, indent: int = 1) -> Path:
    """Write ``to_jsonable(obj)`` as strict JSON (no NaN) to ``path`` atomically."""
    data = to_jsonable(obj)
    return atomic_write(path, lambda fh: json.dump(data, fh, indent=indent, allow_nan=False))
