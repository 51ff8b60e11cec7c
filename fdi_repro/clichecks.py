"""The command line's safeguards: the checks made before the work, and the exit status of a
failure (:mod:`fdi_repro.cli` runs the commands).

A command checks everything it can before it starts computing, so that a wrong option costs
nothing: ``--out`` must accept a file (:func:`writable`), a Monte Carlo's per-run table must fit
in memory (:func:`check_table_fits`), a ``--resume`` checkpoint must be a readable one of the
same search (:func:`read_checkpoint`).  Those are errors of the command line (exit status 2,
a ValueError naming the option).  Once the work has started (:func:`work`), an error is a
failure of the run (exit status 1, :class:`Failure`); an interrupt exits with
:data:`EXIT_INTERRUPTED`.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = [
    "EXIT_INTERRUPTED",
    "MC_BYTES_PER_ROW",
    "Failure",
    "work",
    "writable",
    "available_memory",
    "check_table_fits",
    "read_checkpoint",
    "message",
]

#: Exit status of an interrupted command (128 + SIGINT, as a shell reports it).
EXIT_INTERRUPTED = 130
#: Upper bound of the memory [bytes] one row (one run x variant) of the Monte Carlo's per-run
#: table takes at its peak, while the chunks' columns are joined into it: three copies of its
#: columns, its strings and the ROC scores, about 1 kB a row with the default plan
#: (``tests/test_montecarlo.py`` measures a real table against this bound).
MC_BYTES_PER_ROW = 2048


class Failure(Exception):
    """The work of a command failed (exit status 1, not the command line's fault)."""


@contextmanager
def work() -> Iterator[None]:
    """The work of a command: a ValueError or RuntimeError raised inside is a failure of the
    run (exit 1); before it, a ValueError is an error of the command line (exit 2)."""
    try:
        yield
    except (ValueError, TypeError, RuntimeError) as exc:
        raise Failure(str(exc)) from exc


def writable(out: str, option: str = "--out") -> Path:
    """``out`` as a directory that exists (created if needed) and accepts a new file, checked
    before the work (so that an unwritable ``--out`` does not lose a run); ValueError naming
    ``option`` otherwise."""
    import tempfile

    path = Path(out)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ValueError(f"{option}: cannot write into {path}: {reason}") from None
    return path


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux ``MemAvailable``; else the free
    physical pages), None when the system does not say."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return None


def check_table_fits(runs: int, n_scenarios: int, n_variants: int, available: int | None) -> None:
    """Refuse (ValueError naming ``--runs``) a Monte Carlo whose per-run table would not fit in
    ``available`` bytes: ``runs x scenarios x variants`` rows of :data:`MC_BYTES_PER_ROW`."""
    if available is None:
        return
    rows = runs * n_scenarios * n_variants
    need = rows * MC_BYTES_PER_ROW
    if need > available:
        limit = available // (MC_BYTES_PER_ROW * n_scenarios * n_variants)
        raise ValueError(
            f"--runs: {runs} runs x {n_scenarios} scenarios x {n_variants} variants need about "
            f"{need / 2**30:.3g} GiB for the per-run table, more than the "
            f"{available / 2**30:.3g} GiB available: at most {limit} runs fit (or give fewer "
            "--scenarios or --variants)"
        )


def read_checkpoint(ck: Path, meta: dict) -> dict | None:
    """The checkpoint ``ck`` of an interrupted search with these settings (``meta``), None if
    there is none; ValueError (exit 2) if it is of another search, :class:`Failure` (exit 1)
    naming the file if it is truncated or corrupt."""
    import json

    from .studies.readingsearch import check_state

    if not ck.exists():
        return None
    restart = (
        "delete it to start the search afresh (the readings it held are run again), or give "
        "another --out"
    )
    try:
        saved = json.loads(ck.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:  # json.JSONDecodeError is a ValueError
        raise Failure(f"--resume: {ck} is truncated or corrupt ({exc}): {restart}") from None
    if not isinstance(saved, dict) or "meta" not in saved:
        raise Failure(f"--resume: {ck} is not a checkpoint of fdi-repro readings: {restart}")
    if saved["meta"] != meta:
        raise ValueError(
            f"--resume: {ck} is from a search with other --seeds, --axes, "
            "--max-factorial or --validation-seeds"
        )
    try:
        check_state(saved)
    except ValueError as exc:
        raise Failure(f"--resume: {ck} is truncated or corrupt ({exc}): {restart}") from None
    return saved


def message(exc: BaseException) -> str:
    """One line for an error of the work (a MemoryError has no message of its own)."""
    if isinstance(exc, MemoryError):
        return "out of memory" + (f" ({exc})" if str(exc) else "")
    return str(exc) or type(exc).__name__
