"""Writing results: JSON-ready values and atomic files.

An interrupted command must never leave a truncated ``summary.json`` or ``runs.csv`` that looks
complete: every file is written to a temporary file in the same directory and renamed over the
target (``os.replace`` is atomic on POSIX and Windows), so a reader sees the old file or the new
one, never half of one.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = ["to_jsonable", "atomic_write", "write_text", "write_json"]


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


def atomic_write(
    path: str | os.PathLike, write: Callable[[IO[str]], object], newline: str | None = None
) -> Path:
    """Call ``write(fh)`` on a temporary text file beside ``path``, then rename it to ``path``.

    What ``write`` returns is not used.

    The temporary file is removed if ``write`` raises; ``path`` is untouched in that case.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "w", newline=newline, encoding="utf-8") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return target


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    return atomic_write(path, lambda fh: fh.write(text))


def write_json(path: str | os.PathLike, obj: Any, indent: int = 1) -> Path:
    """Write ``to_jsonable(obj)`` as strict JSON (no NaN) to ``path`` atomically."""
    data = to_jsonable(obj)
    return atomic_write(path, lambda fh: json.dump(data, fh, indent=indent, allow_nan=False))
