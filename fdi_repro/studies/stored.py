"""Stored Monte Carlo runs: chosen columns of a Monte Carlo result
(:class:`~fdi_repro.studies.montecarlo.MonteCarloResult`) written once to a compressed file and
read back against the plan that produced it.

A chapter whose figures and tables need hundreds of runs per scenario loads them instead of
simulating them on every build (the book must build in minutes): a script runs the study once
(``tools/beyond_study.py``) and writes the per-run columns the chapter reads, with
:func:`save_runs`; the chapter rebuilds the plan (cheap: everything off-line) and reads the runs
with :func:`load_runs`, which checks that the file was written for that plan (the same
scenarios, schemes, runs and seed).  A unit test recomputes a few runs and compares them with
the file, so a file left stale by a change of the code fails the tests rather than the book.

Format (``numpy.savez_compressed``): ``meta`` (a JSON string: runs per scenario, seed, the
scenario and scheme names, the stored columns), then per table column ``t:<name>`` (numbers) or
``c:<name>`` and ``v:<name>`` (the codes and the vocabulary of a column of strings), per ROC
statistic ``r:<statistic>:<part>`` and the codes of ``roc_scenario``.  Rows are in the order of
the table (scheme, scenario, run), so the file reproduces the selected columns exactly.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from .montecarlo import ROC_PARTS, MonteCarloPlan, MonteCarloResult

__all__ = ["save_runs", "load_runs", "BASE_COLUMNS"]

#: Columns every stored file keeps: what :meth:`MonteCarloResult.rows` selects on, and each
#: run's identity.
BASE_COLUMNS = ("variant", "scenario", "run", "seed", "true_label", "true_delta")


def _check_path(path: str | os.PathLike[str], name: str = "path") -> Path:
    if not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"{name} must be a path, got {type(path).__name__}")
    return Path(path)


def save_runs(
    result: MonteCarloResult,
    path: str | os.PathLike[str],
    columns: Iterable[str],
    roc: Iterable[str] = (),
) -> Path:
    """Write the columns ``columns`` (and :data:`BASE_COLUMNS`) of ``result`` to ``path``.

    Parameters
    ----------
    result : MonteCarloResult
    path : path
        The ``.npz`` file to write.
    columns : iterable of str
        Table columns to keep (:data:`fdi_repro.studies.montecarlo.COLUMNS` and the others of
        ``result.table``).
    roc : iterable of str
        ROC statistics to keep (keys of ``result.roc``), each with its three scores.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        If ``result`` is not a result, or a column or statistic is not in it.
    """
    if not isinstance(result, MonteCarloResult):
        raise ValueError(f"result must be a MonteCarloResult, got {type(result).__name__}")
    path = _check_path(path)
    if isinstance(columns, str) or isinstance(roc, str):
        raise ValueError("columns and roc must be sequences of names, not one string")
    cols = list(dict.fromkeys([*BASE_COLUMNS, *columns]))
    for c in cols:
        if c not in result.table:
            raise ValueError(f"columns: {c!r} is not a column of the result")
    stats = list(dict.fromkeys(roc))
    for m in stats:
        if m not in result.roc:
            raise ValueError(
                f"roc: {m!r} is not a ROC statistic of the result ({list(result.roc)})"
            )
    plan = result.plan
    meta = {
        "n_runs": result.n_runs,
        "seed": result.seed,
        "scenarios": [s.name for s in plan.scenarios],
        "variants": list(plan.variant_names),
        "columns": cols,
        "roc": stats,
        "roc_limits": {m: result.roc_limits.get(m) for m in stats},
    }
    arrays: dict[str, np.ndarray] = {"meta": np.array(json.dumps(meta))}
    for c in cols:
        a = np.asarray(result.table[c])
        if a.dtype == object or a.dtype.kind in "US":
            vocab, codes = np.unique(a.astype(str), return_inverse=True)
            arrays[f"c:{c}"] = codes.astype(np.uint16)
            arrays[f"v:{c}"] = vocab
        else:
            arrays[f"t:{c}"] = a
    for m in stats:
        for part in ROC_PARTS:
            arrays[f"r:{m}:{part}"] = np.asarray(result.roc[m][part])
    if stats:
        vocab, codes = np.unique(result.roc_scenario.astype(str), return_inverse=True)
        arrays["c:roc_scenario"] = codes.astype(np.uint16)
        arrays["v:roc_scenario"] = vocab
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
    return path


def _strings(z: np.lib.npyio.NpzFile, name: str) -> np.ndarray:
    return np.asarray(z[f"v:{name}"], dtype=object)[z[f"c:{name}"]]


def load_runs(path: str | os.PathLike[str], plan: MonteCarloPlan) -> MonteCarloResult:
    """Read a file of :func:`save_runs` as a result of ``plan`` (its stored columns only).

    Parameters
    ----------
    path : path
        A file written by :func:`save_runs`.
    plan : MonteCarloPlan
        The plan of the stored runs: the same scenarios and schemes, in the same order.

    Returns
    -------
    MonteCarloResult
        ``table`` with the stored columns, ``roc`` with the stored statistics;
        ``elapsed_s`` 0, ``workers`` and ``chunk_size`` 0 (not recorded).

    Raises
    ------
    ValueError
        If ``plan`` is not a plan, the file is missing, or it was written for other scenarios
        or schemes.
    """
    path = _check_path(path)
    if not isinstance(plan, MonteCarloPlan):
        raise ValueError(f"plan must be a MonteCarloPlan, got {type(plan).__name__}")
    if not path.is_file():
        raise ValueError(f"path: no stored runs at {str(path)!r}")
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        scen = [s.name for s in plan.scenarios]
        if meta["scenarios"] != scen:
            raise ValueError(
                f"plan: the file holds the scenarios {meta['scenarios']}, the plan has {scen}"
            )
        if meta["variants"] != list(plan.variant_names):
            raise ValueError(
                f"plan: the file holds the schemes {meta['variants']}, the plan has "
                f"{list(plan.variant_names)}"
            )
        table = {
            c: (_strings(z, c) if f"c:{c}" in z.files else np.asarray(z[f"t:{c}"]))
            for c in meta["columns"]
        }
        roc = {m: {p: np.asarray(z[f"r:{m}:{p}"]) for p in ROC_PARTS} for m in meta["roc"]}
        roc_scenario = _strings(z, "roc_scenario") if meta["roc"] else np.array([], dtype=object)
    return MonteCarloResult(
        plan=plan,
        n_runs=int(meta["n_runs"]),
        seed=int(meta["seed"]),
        table=table,
        roc=roc,
        roc_scenario=roc_scenario,
        elapsed_s=0.0,
        workers=0,
        chunk_size=0,
        roc_limits={m: v for m, v in meta["roc_limits"].items() if v is not None},
    )
