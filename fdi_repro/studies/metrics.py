"""Performance metrics of a fault-diagnosis scheme over many runs (pure functions on arrays).

Every function here works on plain numpy arrays with a leading run axis and no knowledge of the
loop, so it can be tested on synthetic cases with known answers.  Conventions:

* ``onset`` is a boolean array of shape ``(N, K)``: True at the detection instants (the first
  sample of each alarm), as in :class:`fdi_repro.schemes.paper.diagnosis.DiagnosisResult`.
* ``fault_step`` is the sample index at which the fault takes effect, one per run, shape
  ``(N,)`` (or a scalar broadcast to all runs).  A fault-free run uses ``fault_step = K``:
  its "pre-fault" region is the whole run.
* ``start_step`` is the first monitored sample (end of start-up, 40 s in the paper set-up).
* Missing values (no detection, no isolation) are ``NaN`` for times and ``-1`` for indices.
* Times are in seconds: sample counts times the sampling period ``Ts``.
* Isolation codes follow ``DiagnosisResult.fi``: ``+j`` / ``-j`` for an increase / decrease of
  the ``j``-th parameter (1-based), 0 for no isolation.  :func:`code_labels` turns them into
  labels such as ``"R+"``, ``"Kp-"`` or ``"none"``.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import check_positive
from ..isolate.influence_matrix import UNKNOWN
from ..loop.scenarios import fault_label

__all__ = [
    "first_onset_after",
    "detection_delays",
    "false_alarm_counts",
    "false_alarm_rate",
    "missed_detections",
    "quantile_summary",
    "first_match_after",
    "isolation_delays",
    "values_at_offsets",
    "code_labels",
    "confusion_matrix",
    "magnitude_errors",
    "interval_max",
    "roc_curve",
    "auc_trapezoid",
    "auc_rank",
    "wilson_interval",
    "fraction_summary",
    "median_interval",
    "RUN_METRICS",
    "CENSORED",
    "run_metrics",
    "poisson_rate_interval",
]


# --------------------------------------------------------------------------- helpers
def _as_2d_bool(x, name: str) -> np.ndarray:
    arr = np.asarray(x)
    if arr.ndim != 2:
        raise ValueError(f"{name} must have shape (N, K), got {arr.shape}")
    return arr.astype(bool, copy=False)


def _steps(x, n: int, name: str, K: int | None = None) -> np.ndarray:
    """Broadcast a per-run sample index to shape (n,), as int64, checking the range."""
    arr = np.asarray(x)
    if not np.issubdtype(arr.dtype, np.integer):
        if (
            np.issubdtype(arr.dtype, np.floating)
            and np.all(np.isfinite(arr))
            and np.all(arr == np.round(arr))
        ):
            arr = arr.astype(np.int64)
        else:
            raise ValueError(f"{name} must hold integer sample indices, got {x!r}")
    try:
        arr = np.broadcast_to(arr.astype(np.int64), (n,))
    except ValueError:
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got {arr.shape}") from None
    if np.any(arr < 0) or (K is not None and np.any(arr > K)):
        raise ValueError(f"{name} must lie in [0, {K}], got min {arr.min()} max {arr.max()}")
    return arr


def _first_true(mask: np.ndarray) -> np.ndarray:
    """Index of the first True along the last axis, -1 where none."""
    hit = mask.any(axis=-1)
    return np.where(hit, np.argmax(mask, axis=-1), -1)


# --------------------------------------------------------------------------- detection
def first_onset_after(onset: ArrayLike, from_step: ArrayLike) -> NDArray[np.int64]:
    """First detection instant at or after ``from_step`` in each run.

    Plain-language definition: for every run, the earliest sample ``k >= from_step`` at which a
    new alarm starts; ``-1`` if no alarm starts from then to the end of the run.

    Parameters
    ----------
    onset : array_like of bool, shape (N, K)
    from_step : int or array_like of int, shape (N,)

    Returns
    -------
    ndarray of int64, shape (N,)
    """
    on = _as_2d_bool(onset, "onset")
    n, K = on.shape
    k0 = _steps(from_step, n, "from_step", K)
    mask = on & (np.arange(K)[None, :] >= k0[:, None])
    return _first_true(mask)


def detection_delays(onset: ArrayLike, fault_step: ArrayLike, Ts: float) -> NDArray[np.float64]:
    """Detection delay of each run [s].

    Plain-language definition: time from the fault to the first alarm that starts at or after
    the fault (an alarm that began before the fault and is still on does not count: it was a
    false alarm).  ``NaN`` for a run with no such alarm (a missed detection), and for fault-free
    runs (``fault_step = K``).

    Parameters
    ----------
    onset : array_like of bool, shape (N, K)
    fault_step : int or array_like of int, shape (N,)
        First sample with the fault (``K`` for fault-free runs).
    Ts : float
        Sampling period [s].

    Returns
    -------
    ndarray of float, shape (N,)
    """
    Ts = check_positive(Ts, "Ts")
    on = _as_2d_bool(onset, "onset")
    kf = _steps(fault_step, on.shape[0], "fault_step", on.shape[1])
    det = first_onset_after(on, kf)
    return np.where(det >= 0, (det - kf) * Ts, np.nan)


def false_alarm_counts(
    onset: ArrayLike, start_step: ArrayLike, fault_step: ArrayLike
) -> NDArray[np.int64]:
    """Number of false alarms of each run.

    Plain-language definition: how many alarms start in the monitored fault-free part of the
    run, i.e. at samples ``start_step <= k < fault_step`` (from the end of start-up to the
    fault, or to the end of a fault-free run).

    Returns
    -------
    ndarray of int64, shape (N,)
    """
    on = _as_2d_bool(onset, "onset")
    n, K = on.shape
    k0 = _steps(start_step, n, "start_step", K)
    kf = _steps(fault_step, n, "fault_step", K)
    k = np.arange(K)[None, :]
    return (on & (k >= k0[:, None]) & (k < kf[:, None])).sum(axis=1).astype(np.int64)


def false_alarm_rate(
    counts: ArrayLike,
    monitored_s: ArrayLike,
    rng: np.random.Generator | None = None,
    n_boot: int = 2000,
) -> dict[str, Any]:
    """False-alarm rate over a set of runs.

    Plain-language definition: the total number of false alarms divided by the total monitored
    fault-free time, in alarms per hour; and the fraction of runs that had at least one false
    alarm.

    Parameters
    ----------
    counts : array_like of int, shape (N,)
        False alarms per run (:func:`false_alarm_counts`).
    monitored_s : float or array_like, shape (N,)
        Monitored fault-free time of each run [s] (``(fault_step - start_step) * Ts``).

    rng : numpy.random.Generator, optional
        Draws of a run-level bootstrap of the rate (false alarms cluster within runs, so a
        Poisson interval would be too narrow); without it no ``per_hour_ci`` is given.
    n_boot : int
        Bootstrap resamples.

    Returns
    -------
    dict
        ``per_hour`` (and its 95 % bootstrap interval ``per_hour_ci`` when ``rng`` is given),
        ``fraction_runs`` (runs with >= 1 false alarm / N) with its Wilson interval
        ``fraction_runs_ci``, ``n_runs``, ``hours`` (total monitored time) and ``count`` (total
        false alarms).
    """
    c = np.asarray(counts)
    if c.ndim != 1 or c.size == 0:
        raise ValueError(f"counts must be a non-empty 1-D array, got shape {c.shape}")
    if np.any(c < 0):
        raise ValueError("counts must be >= 0")
    t = np.broadcast_to(np.asarray(monitored_s, dtype=float), c.shape)
    if np.any(~np.isfinite(t)) or np.any(t < 0):
        raise ValueError("monitored_s must be finite and >= 0")
    hours = float(t.sum()) / 3600.0
    total = int(c.sum())
    out: dict[str, Any] = {
        "per_hour": total / hours if hours > 0 else float("nan"),
        "fraction_runs": float(np.mean(c > 0)),
        "fraction_runs_ci": list(wilson_interval(int(np.sum(c > 0)), c.size)),
        "n_runs": int(c.size),
        "hours": hours,
        "count": total,
    }
    if rng is not None and hours > 0:
        # resamples drawn in blocks of about 2 million indices (a 15 000-run table would
        # otherwise hold three n_boot x N arrays at once); the draws are the same numbers
        # either way (int64 bounded integers consume the stream element by element)
        cs = np.empty(n_boot)
        ts = np.empty(n_boot)
        block = max(1, 2_000_000 // c.size)
        for b0 in range(0, n_boot, block):
            idx = rng.integers(0, c.size, size=(min(block, n_boot - b0), c.size))
            cs[b0 : b0 + idx.shape[0]] = c[idx].sum(axis=1)
            ts[b0 : b0 + idx.shape[0]] = t[idx].sum(axis=1)
        rate = np.where(ts > 0, cs / np.maximum(ts, 1e-300) * 3600.0, np.nan)
        out["per_hour_ci"] = [float(v) for v in np.nanquantile(rate, [0.025, 0.975])]
    return out


def missed_detections(delays: ArrayLike) -> NDArray[np.bool_]:
    """Missed-detection flag of each fault run.

    Plain-language definition: a fault run is missed when no alarm starts between the fault and
    the end of the run, i.e. its detection delay is ``NaN``.
    """
    d = np.asarray(delays, dtype=float)
    return np.isnan(d)


def quantile_summary(
    values: ArrayLike, quantiles: Sequence[float] = (0.05, 0.5, 0.95)
) -> dict[str, Any]:
    """Median and quantiles of the finite entries of ``values`` (e.g. detection delays).

    Plain-language definition: among the runs where the quantity exists (not ``NaN``), the
    values below which 5 %, 50 % and 95 % of them fall (linear interpolation), with their mean
    and how many runs there were.

    Returns
    -------
    dict
        ``n`` (finite values), ``n_missing`` (NaN), ``mean``, ``median`` with its 95 %
        order-statistic interval ``median_ci`` (:func:`median_interval`), and ``q05``, ``q50``,
        ``q95``... (keys ``q`` + two-digit percent); NaN entries when there are no values.
    """
    v = np.asarray(values, dtype=float).ravel()
    ok = v[np.isfinite(v)]
    out: dict[str, Any] = {"n": int(ok.size), "n_missing": int(v.size - ok.size)}
    qs = [float(q) for q in quantiles]
    if any(not 0 <= q <= 1 for q in qs):
        raise ValueError(f"quantiles must lie in [0, 1], got {quantiles!r}")
    if ok.size:
        out["mean"] = float(ok.mean())
        out["median"] = float(np.median(ok))
        vals = np.quantile(ok, qs)
    else:
        out["mean"] = out["median"] = float("nan")
        vals = [float("nan")] * len(qs)
    out["median_ci"] = list(median_interval(ok))
    for q, x in zip(qs, vals):
        out[f"q{round(100 * q):02d}"] = float(x)
    return out


# --------------------------------------------------------------------------- isolation
def first_match_after(
    codes: ArrayLike, from_step: ArrayLike, target: ArrayLike
) -> NDArray[np.int64]:
    """First sample at or after ``from_step`` where ``codes`` equals ``target``, per run.

    Parameters
    ----------
    codes : array_like of int, shape (N, K)
        Isolation signal ``fi``.
    from_step : array_like of int, shape (N,)
        ``-1`` = no start (result ``-1``).
    target : int or array_like of int, shape (N,)
        Code to find; 0 means "no target" (result ``-1``).

    Returns
    -------
    ndarray of int64, shape (N,)
        ``-1`` where not found.
    """
    c = np.asarray(codes)
    if c.ndim != 2:
        raise ValueError(f"codes must have shape (N, K), got {c.shape}")
    n, K = c.shape
    k0 = np.broadcast_to(np.asarray(from_step, dtype=np.int64), (n,))
    tg = np.broadcast_to(np.asarray(target, dtype=np.int64), (n,))
    ok = (k0 >= 0) & (tg != 0)
    mask = (c == tg[:, None]) & (np.arange(K)[None, :] >= np.where(ok, k0, K)[:, None])
    return _first_true(mask)


def isolation_delays(
    codes: ArrayLike,
    detection_step: ArrayLike,
    true_code: ArrayLike,
    fault_step: ArrayLike,
    Ts: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Time to the first correct isolation, from the fault and from the detection [s].

    Plain-language definition: after the first alarm that follows the fault, the first sample
    at which the isolation signal names the true parameter with the true sign of change; its
    time minus the fault time, and minus the detection time.  ``NaN`` when the fault was not
    detected, never correctly isolated, or is not one of the influence matrix's parameters
    (``true_code = 0``).

    Parameters
    ----------
    codes : array_like of int, shape (N, K)
        Isolation signal ``fi``.
    detection_step : array_like of int, shape (N,)
        First post-fault onset (:func:`first_onset_after`), -1 if none.
    true_code : int or array_like of int, shape (N,)
        ``+-(j + 1)`` of the true fault, 0 if none or not in the matrix.
    fault_step : int or array_like of int, shape (N,)
    Ts : float

    Returns
    -------
    from_fault, from_detection : ndarray of float, shape (N,)
    """
    Ts = check_positive(Ts, "Ts")
    c = np.asarray(codes)
    n = c.shape[0] if c.ndim == 2 else 0
    det = np.broadcast_to(np.asarray(detection_step, dtype=np.int64), (n,))
    kf = np.broadcast_to(np.asarray(fault_step, dtype=np.int64), (n,))
    hit = first_match_after(c, det, true_code)
    ok = hit >= 0
    return (np.where(ok, (hit - kf) * Ts, np.nan), np.where(ok, (hit - det) * Ts, np.nan))


def values_at_offsets(
    x: ArrayLike, base_step: ArrayLike, offsets: Sequence[int], fill: bool | int | float = 0
) -> np.ndarray:
    """``x[i, base_step[i] + offset]`` per run and offset, ``fill`` where out of range.

    Plain-language definition: the value of a signal a fixed number of samples after an event
    (e.g. the isolation signal 1 s, 30 s and 120 s after the detection).  Runs without the event
    (``base_step = -1``) or whose offset falls past the end get ``fill``.  An offset of ``-1``
    means the last sample of the run whenever the event happened.

    Returns
    -------
    ndarray, shape (N, len(offsets))
    """
    arr = np.asarray(x)
    if arr.ndim != 2:
        raise ValueError(f"x must have shape (N, K), got {arr.shape}")
    n, K = arr.shape
    b = np.broadcast_to(np.asarray(base_step, dtype=np.int64), (n,))
    out = np.full((n, len(offsets)), fill, dtype=np.result_type(arr.dtype, np.asarray(fill).dtype))
    rows = np.arange(n)
    for j, off in enumerate(offsets):
        off = int(off)
        k = np.full(n, K - 1) if off == -1 else b + off
        ok = (b >= 0) & (k < K)
        out[ok, j] = arr[rows[ok], k[ok]]
    return out


def code_labels(
    codes: ArrayLike, names: Sequence[str], unknown_code: int | None = None
) -> NDArray[np.str_]:
    """Labels ``"R+"``, ``"Kp-"``... of isolation codes ``+-(j + 1)``; ``"none"`` for 0.

    Parameters
    ----------
    codes : array_like of int
    names : sequence of str
    unknown_code : int, optional
        A code outside ``[-p, p]`` that means "unknown fault" (e.g.
        :data:`fdi_repro.isolate.influence_matrix.UNKNOWN`), labelled ``"unknown"``.

    Returns
    -------
    ndarray of str, shape of ``codes``
    """
    c = np.asarray(codes, dtype=np.int64)
    p = len(names)
    if p == 0:
        raise ValueError("names must not be empty")
    unk = np.zeros(c.shape, dtype=bool) if unknown_code is None else c == unknown_code
    if unknown_code is not None and abs(int(unknown_code)) <= p:
        raise ValueError(f"unknown_code must lie outside [-{p}, {p}], got {unknown_code}")
    if np.any(np.abs(c[~unk]) > p):
        raise ValueError(f"codes must lie in [-{p}, {p}], got {c.min()}..{c.max()}")
    options = np.asarray(
        [fault_label(nm, -1) for nm in reversed(names)]
        + ["none"]
        + [fault_label(nm, +1) for nm in names]
        + ["unknown"]
    )
    return options[np.where(unk, 2 * p + 1, np.clip(c, -p, p) + p)]


def confusion_matrix(
    true_labels: ArrayLike,
    predicted: ArrayLike,
    rows: Sequence[str] | None = None,
    cols: Sequence[str] | None = None,
) -> tuple[NDArray[np.int64], list[str], list[str]]:
    """Counts of (true label, predicted label) pairs.

    Plain-language definition: entry ``[i, j]`` is the number of runs whose true fault is
    ``rows[i]`` (e.g. ``"R+"``, an increase of R) and whose isolation named ``cols[j]`` (e.g.
    ``"R+"``, ``"Kp-"`` or ``"none"``).  Runs whose labels are not in ``rows``/``cols`` are
    ignored.

    Parameters
    ----------
    true_labels, predicted : array_like of str, shape (N,)
    rows, cols : sequence of str, optional
        Label order; default the sorted distinct labels that occur.

    Returns
    -------
    counts : ndarray of int64, shape (len(rows), len(cols))
    rows, cols : list of str
    """
    t = np.asarray(true_labels).astype(str).ravel()
    p = np.asarray(predicted).astype(str).ravel()
    if t.shape != p.shape:
        raise ValueError(
            f"true_labels and predicted must have the same length, got {t.size} and {p.size}"
        )
    rows = sorted(set(t.tolist())) if rows is None else list(rows)
    cols = sorted(set(p.tolist())) if cols is None else list(cols)
    ri = {r: i for i, r in enumerate(rows)}
    ci = {c: j for j, c in enumerate(cols)}
    out = np.zeros((len(rows), len(cols)), dtype=np.int64)
    for a, b in zip(t.tolist(), p.tolist()):
        if a in ri and b in ci:
            out[ri[a], ci[b]] += 1
    return out, rows, cols


def magnitude_errors(estimates: ArrayLike, true_value: ArrayLike) -> dict[str, float]:
    """Bias and RMSE of fault-magnitude estimates.

    Plain-language definition: with ``e = estimate - true`` over the runs where the estimate
    exists (finite), the bias is the mean of ``e`` (systematic over- or under-estimation), the
    RMSE the square root of the mean of ``e^2`` (typical size of the error, bias included).
    ``true_value`` is ``Delta gamma = factor - 1`` (+0.5 for ``R -> 1.5 R``).

    Returns
    -------
    dict
        ``n``, ``mean`` (of the estimates), ``bias``, ``rmse``, ``std`` (of the estimates).
    """
    e = np.asarray(estimates, dtype=float).ravel()
    tv = np.broadcast_to(np.asarray(true_value, dtype=float), e.shape)
    ok = np.isfinite(e) & np.isfinite(tv)
    if not ok.any():
        nan = float("nan")
        return {"n": 0, "mean": nan, "bias": nan, "rmse": nan, "std": nan}
    err = e[ok] - tv[ok]
    return {
        "n": int(ok.sum()),
        "mean": float(e[ok].mean()),
        "bias": float(err.mean()),
        "rmse": float(np.sqrt(np.mean(err**2))),
        "std": float(e[ok].std(ddof=1)) if ok.sum() > 1 else 0.0,
    }


# --------------------------------------------------------------------------- ROC
def interval_max(x: ArrayLike, start: ArrayLike, stop: ArrayLike) -> NDArray[np.float64]:
    """Maximum of ``x[i, start[i]:stop[i]]`` per run; ``-inf`` for an empty interval.

    Used with first-crossing semantics: a threshold ``h`` is crossed somewhere in the interval
    exactly when this maximum exceeds ``h``.
    """
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 2:
        raise ValueError(f"x must have shape (N, K), got {arr.shape}")
    n, K = arr.shape
    a = np.clip(np.broadcast_to(np.asarray(start, dtype=np.int64), (n,)), 0, K)
    b = np.clip(np.broadcast_to(np.asarray(stop, dtype=np.int64), (n,)), 0, K)
    out = np.full(n, -np.inf)
    # a Monte Carlo has a few distinct intervals (fault-free or faulty runs): slice per interval
    pairs, inv = np.unique(np.stack([a, b], axis=1), axis=0, return_inverse=True)
    for j, (lo, hi) in enumerate(pairs):
        if hi > lo:
            rows = np.flatnonzero(inv.ravel() == j)
            out[rows] = arr[rows, lo:hi].max(axis=1)
    return out


def roc_curve(
    positive: ArrayLike, negative: ArrayLike, thresholds: ArrayLike | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Receiver operating characteristic of a score thresholded as ``score > h``.

    Plain-language definition: for each threshold ``h``, the detection probability is the
    fraction of fault runs whose score exceeds ``h`` and the false-alarm probability the
    fraction of fault-free runs whose score exceeds ``h``.  Scores are per run (e.g. the maximum
    of ``cd`` over an interval, see :func:`interval_max`).

    Parameters
    ----------
    positive : array_like, shape (P,)
        Scores of the fault runs.
    negative : array_like, shape (Q,)
        Scores of the fault-free runs.
    thresholds : array_like, optional
        Thresholds ``h``; default every distinct score plus ``+inf`` (the full empirical curve,
        from (0, 0) to (1, 1)).

    Returns
    -------
    thresholds, pfa, pd : ndarray
        Thresholds in decreasing order, and the false-alarm and detection probabilities
        (both non-decreasing).
    """
    pos = np.asarray(positive, dtype=float).ravel()
    neg = np.asarray(negative, dtype=float).ravel()
    if pos.size == 0 or neg.size == 0:
        raise ValueError(f"positive and negative must be non-empty, got {pos.size} and {neg.size}")
    if np.isnan(pos).any() or np.isnan(neg).any():
        raise ValueError("positive and negative must not contain NaN")
    if thresholds is None:
        h = np.unique(np.concatenate([pos, neg]))
        h = np.concatenate([[np.inf], h[::-1], [-np.inf]])
    else:
        h = np.sort(np.asarray(thresholds, dtype=float).ravel())[::-1]
        if h.size == 0:
            raise ValueError("thresholds must not be empty")
    ps = np.sort(pos)
    ns = np.sort(neg)
    pd = 1.0 - np.searchsorted(ps, h, side="right") / ps.size
    pfa = 1.0 - np.searchsorted(ns, h, side="right") / ns.size
    return h, pfa, pd


def auc_trapezoid(pfa: ArrayLike, pd: ArrayLike) -> float:
    """Area under an ROC curve by the trapezoidal rule (points sorted by ``pfa``).

    Plain-language definition: 1 for a perfect detector (it reaches detection probability 1
    at zero false alarms), 0.5 for one that cannot tell fault runs from fault-free runs.
    Give the whole curve (including (0, 0) and (1, 1)) for the full area.
    """
    x = np.asarray(pfa, dtype=float).ravel()
    y = np.asarray(pd, dtype=float).ravel()
    if x.shape != y.shape or x.size < 2:
        raise ValueError("pfa and pd must have the same length >= 2")
    o = np.lexsort((y, x))
    return float(np.trapezoid(y[o], x[o]))


def auc_rank(positive: ArrayLike, negative: ArrayLike) -> float:
    """Area under the ROC curve from the ranks (Mann–Whitney), ties counted one half.

    Plain-language definition: the probability that a randomly chosen fault run has a larger
    score than a randomly chosen fault-free run.  Equals :func:`auc_trapezoid` of the full
    empirical :func:`roc_curve`.
    """
    pos = np.asarray(positive, dtype=float).ravel()
    neg = np.asarray(negative, dtype=float).ravel()
    if pos.size == 0 or neg.size == 0:
        raise ValueError(f"positive and negative must be non-empty, got {pos.size} and {neg.size}")
    ns = np.sort(neg)
    below = np.searchsorted(ns, pos, side="left")
    ties = np.searchsorted(ns, pos, side="right") - below
    return float((below.sum() + 0.5 * ties.sum()) / (pos.size * neg.size))


# --------------------------------------------------------------------------- intervals
def wilson_interval(
    successes: int | np.integer[Any], n: int | np.integer[Any], confidence: float = 0.95
) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``successes / n``.

    Plain-language definition: the range of true proportions that are compatible, at the given
    confidence, with having seen ``successes`` out of ``n`` runs (Wilson 1927).  Unlike the
    normal ``p +- 1.96 sqrt(p (1 - p) / n)`` interval it stays inside [0, 1] and does not
    collapse to a point at 0 % or 100 % (0 of 1000 gives about [0, 0.4 %]).

    Returns
    -------
    low, high : float
        ``(nan, nan)`` for ``n = 0``.
    """
    from scipy import stats

    arr = np.asarray(successes)
    if arr.ndim != 0 or not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"successes must be an integer count, got {successes!r}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"n must be a non-negative integer, got {n!r}")
    k = int(arr)
    if not 0 <= k <= n:
        raise ValueError(f"successes must lie in [0, n = {n}], got {k}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    if n == 0:
        return float("nan"), float("nan")
    z = float(stats.norm.ppf(0.5 + confidence / 2))
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return float(max(0.0, mid - half)), float(min(1.0, mid + half))


def poisson_rate_interval(
    count: int | np.integer[Any], exposure: float, confidence: float = 0.95
) -> tuple[float, float]:
    """Exact (Garwood) interval of a Poisson rate ``count / exposure``.

    Plain-language definition: the range of event rates (e.g. false alarms per hour) compatible
    at the given confidence with ``count`` events in ``exposure`` units of time; 0 events in
    10 h gives [0, 0.37] per hour.
    """
    from scipy import stats

    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 0:
        raise ValueError(f"count must be a non-negative integer, got {count!r}")
    exposure = check_positive(exposure, "exposure")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    a = 1 - confidence
    lo = 0.0 if count == 0 else stats.chi2.ppf(a / 2, 2 * count) / 2
    hi = stats.chi2.ppf(1 - a / 2, 2 * count + 2) / 2
    return float(lo / exposure), float(hi / exposure)


def fraction_summary(flags: ArrayLike, level: float = 0.95) -> dict[str, Any]:
    """``{"value", "ci", "k", "n"}`` of a boolean per-run outcome (NaN entries ignored)."""
    f = np.asarray(flags, dtype=float).ravel()
    f = f[np.isfinite(f)]
    k, n = int(np.sum(f > 0)), int(f.size)
    lo, hi = wilson_interval(k, n, level)
    return {"value": k / n if n else float("nan"), "ci": [lo, hi], "k": k, "n": n}


def median_interval(values: ArrayLike, level: float = 0.95) -> tuple[float, float]:
    """Distribution-free confidence interval of the median from order statistics.

    Plain-language definition: the ``j``-th and ``k``-th smallest of the ``n`` finite values,
    with ``j, k`` the binomial(n, 1/2) quantiles, cover the true median with probability at
    least ``level`` whatever the distribution (e.g. of detection delays).  ``(nan, nan)`` when
    there are too few values for the level.
    """
    from scipy import stats

    v = np.sort(np.asarray(values, dtype=float).ravel())
    v = v[np.isfinite(v)]
    n = v.size
    if n == 0:
        return float("nan"), float("nan")
    a = (1.0 - level) / 2.0
    j = int(stats.binom.ppf(a, n, 0.5))  # P(B <= j - 1) <= a
    k = int(n - j)
    if j < 1 or k > n:
        return float("nan"), float("nan")
    return float(v[j - 1]), float(v[k - 1])


# --------------------------------------------------------------------------- per-run table
#: Columns of :func:`run_metrics`, in order.
RUN_METRICS = (
    "detected",
    "detection_delay_s",
    "false_alarms",
    "monitored_nominal_s",
    "first_false_alarm_s",
    "isolated_parameter",
    "isolated_sign",
    "isolation_delay_s",
    "isolation_after_detection_s",
    "held_isolation_s",
    "label_1s",
    "label_30s",
    "label_120s",
    "label_end",
    "label_majority",
    "named_template",
    "correct_fraction",
    "magnitude",
    "magnitude_error",
    "detected_fraction_after",
    "time_in_alarm",
    "alarm_at_end",
    "observed_after_fault_s",
    "label_after_drift",
    "cleared_after_end",
    "second_detected",
)

#: The label of a run whose horizon (e.g. 120 s after its detection) falls past its end: not
#: observed, neither correct nor wrong (issue 16).
CENSORED = "censored"


def _event_steps(x: ArrayLike | None, n: int, name: str, K: int) -> np.ndarray:
    """A per-run sample index of an event, -1 for none, as (n,) int64 (None: no event)."""
    if x is None:
        return np.full(n, -1, dtype=np.int64)
    arr = np.asarray(x)
    if not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{name} must hold integer sample indices (-1: none), got {x!r}")
    try:
        arr = np.broadcast_to(arr.astype(np.int64), (n,))
    except ValueError:
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got {arr.shape}") from None
    if np.any(arr < -1) or np.any(arr > K):
        raise ValueError(
            f"{name} must be -1 (none) or lie in [0, {K}], got {arr.min()}..{arr.max()}"
        )
    return arr


def _after_events(
    onset: np.ndarray,
    fd: np.ndarray,
    codes: np.ndarray | None,
    det: np.ndarray,
    names: Sequence[str],
    drift_end: np.ndarray,
    end: np.ndarray,
    nxt: np.ndarray,
    W: int,
) -> dict[str, np.ndarray]:
    """``label_after_drift``, ``cleared_after_end`` and ``second_detected`` of
    :func:`run_metrics` (``codes``: the isolation over the whole run, 0 where not kept; None
    for a detection-only scheme)."""
    n, K = fd.shape
    rows = np.arange(n)
    # the label W samples after the drift's end
    has = drift_end >= 0
    h = np.where(has, drift_end + W, K)
    inside = has & (h < K)
    hk = np.where(inside, h, 0)
    alarm = fd[rows, hk] & inside
    if codes is None:
        lab = np.full(n, "none", dtype=object)
    else:
        c = np.where(inside, codes[rows, hk], 0)
        lab = code_labels(c, names, unknown_code=UNKNOWN).astype(object)
        lab[(c == 0) & alarm] = "not yet"
    lab[has & ~inside] = CENSORED
    lab[(det < 0) | (inside & (det > h))] = "undetected"  # not detected by then
    lab[~has] = ""
    # alarm off and label none at a sample of [end, end + W], before the next fault starts
    k = np.arange(K)[None, :]
    hi = np.where(nxt >= 0, np.minimum(end + W + 1, nxt), end + W + 1)
    win = (end >= 0)[:, None] & (k >= end[:, None]) & (k < hi[:, None])
    quiet = ~fd if codes is None else ~fd & (codes == 0)
    clr = (win & quiet).any(axis=1)
    cens = ~clr & (hi > K)  # the window runs past the end of the run
    cleared = np.where((end < 0) | cens, np.nan, clr.astype(float))
    # an onset at or after the next fault's start
    sd = first_onset_after(onset, np.where(nxt >= 0, nxt, K))
    second = np.where(nxt >= 0, (sd >= 0).astype(float), np.nan)
    return {"label_after_drift": lab, "cleared_after_end": cleared, "second_detected": second}


def run_metrics(
    onset: ArrayLike,
    fd: ArrayLike,
    fault_step: ArrayLike,
    start_step: int,
    Ts: float,
    names: Sequence[str],
    true_code: ArrayLike,
    true_delta: ArrayLike,
    fi: ArrayLike | None = None,
    fi_from: int = 0,
    fm_tail: ArrayLike | None = None,
    an_tail: ArrayLike | None = None,
    horizons: Sequence[float] = (1.0, 30.0, 120.0),
    magnitude_tail: ArrayLike | None = None,
    drift_end_step: ArrayLike | None = None,
    end_step: ArrayLike | None = None,
    next_step: ArrayLike | None = None,
    after_s: float = 120.0,
) -> dict[str, np.ndarray]:
    """Every per-run number of a diagnosed batch (the one definition of them all).

    Used by :func:`fdi_repro.studies.experiments.summarize` (the book's single runs) and by the
    Monte Carlo (thousands of runs), so both report the same quantities the same way.

    Parameters
    ----------
    onset, fd : array_like of bool, shape (N, K)
        Detection onsets and detection signal over the whole runs.
    fault_step : int or array_like, shape (N,)
        First faulty sample (``K`` for a fault-free run).
    start_step : int
        First monitored sample (false alarms are counted from it).
    Ts : float
        Sampling period [s].
    names : sequence of str
        Influence-vector names (columns of the isolation).
    true_code : int or array_like, shape (N,)
        ``+-(j + 1)`` of the true fault in ``names``, 0 if none / not in the matrix.
    true_delta : float or array_like, shape (N,)
        True relative change of the faulty parameter (0 for none).
    fi : array_like of int, shape (N, K - fi_from), optional
        Isolation signal from sample ``fi_from`` on; None for a detection-only scheme.
    fm_tail, an_tail : array_like, shape (N, T, p), optional
        Eq. (12) magnitudes and direct angles over the final ``T`` samples.
    horizons : sequence of float
        Times after the detection [s] at which the isolation is read (plus the end of run).
    magnitude_tail : array_like, shape (N, T), optional
        For a scheme without per-template magnitudes and angles: its estimated ``Delta gamma``
        of the isolated parameter over the final ``T`` samples (NaN where none); the angles
        are then NaN.
    drift_end_step : int or array_like of int, shape (N,), optional
        First sample at or after the end of the run's (last) drift, -1 (or None: every run)
        without a drift (:attr:`fdi_repro.studies.pipeline.Truth.drift_end_step`).
    end_step : int or array_like of int, shape (N,), optional
        First sample after the end of the run's (first-ending) intermittent fault, -1 (None)
        without one.
    next_step : int or array_like of int, shape (N,), optional
        First sample of the fault that starts after ``end_step`` (the second fault), -1 (None)
        without one.
    after_s : float
        Time after the drift's end at which its label is read, and within which the alarm
        and label must clear after an intermittent fault's end [s] (120 s: issue 18).

    Returns
    -------
    dict of str -> ndarray, shape (N,)
        The :data:`RUN_METRICS` columns, plus ``magnitude_<name>`` and ``angle_<name>`` (final
        means) per influence vector.  Labels are ``"R+"``-style strings (object arrays),
        ``"undetected"`` when there was no detection, ``"none"`` when detected but not isolated,
        :data:`CENSORED` when the horizon (the detection plus ``h``) falls past the end of the
        run: the label was not observed.  ``time_in_alarm`` is the fraction of the monitored
        samples (``start_step`` to the end) with the alarm on, ``alarm_at_end`` whether the
        alarm is on at the last sample, ``observed_after_fault_s`` the time from the fault to
        the end of the run (0 without a fault).

        ``label_after_drift`` is the label ``after_s`` after the drift's end (``""`` without a
        drift; ``"undetected"`` when nothing was detected after the fault by then,
        :data:`CENSORED` past the end of the run).  ``cleared_after_end`` is 1.0 when at some
        sample from the intermittent fault's end to ``after_s`` later, and before the next
        fault starts, the alarm is off and the label is "none" (code 0; a run that never
        detected the fault is cleared), 0.0 when not, NaN without an intermittent fault or when
        that window runs past the end of the run uncleared (censored).  ``second_detected``
        is 1.0 when an alarm starts at or after the next fault's start (an alarm still on from
        before does not count), 0.0 when none does, NaN without a next fault.

    Notes
    -----
    Codes: ``+-(j + 1)`` name a template, 0 is "none" (or "not yet" while the alarm is on: a
    scheme that waits for evidence), :data:`fdi_repro.isolate.influence_matrix.UNKNOWN` is
    "unknown". ``held_isolation_s`` is the time from the fault to the first sample from which the
    code is the true one at every remaining sample (NaN if never held); ``named_template`` whether
    any template was named after the fault.
    """
    onset = _as_2d_bool(onset, "onset")
    fd = _as_2d_bool(fd, "fd")
    n, K = onset.shape
    Ts = check_positive(Ts, "Ts")
    kf = _steps(fault_step, n, "fault_step", K)
    arm = int(start_step)
    tc = np.broadcast_to(np.asarray(true_code, dtype=np.int64), (n,))
    td = np.broadcast_to(np.asarray(true_delta, dtype=float), (n,))
    det = first_onset_after(onset, kf)
    pre = onset & (np.arange(K)[None, :] < kf[:, None])
    first_fa = first_onset_after(pre, arm)
    after = np.arange(K)[None, :] >= np.where(det >= 0, det, K)[:, None]
    cnt = after.sum(axis=1)
    out = {
        "detected": det >= 0,
        "detection_delay_s": np.where(det >= 0, (det - kf) * Ts, np.nan),
        "false_alarms": false_alarm_counts(onset, arm, kf),
        "monitored_nominal_s": (kf - arm) * Ts,
        "first_false_alarm_s": np.where(first_fa >= 0, first_fa * Ts, np.nan),
        "detected_fraction_after": np.where(
            det >= 0, (fd & after).sum(axis=1) / np.maximum(cnt, 1), 0.0
        ),
        "time_in_alarm": fd[:, arm:].sum(axis=1) / max(K - arm, 1),
        "alarm_at_end": fd[:, -1].copy(),
        "observed_after_fault_s": (K - kf) * Ts,
    }
    nan = np.full(n, np.nan)
    offs = [int(round(h / Ts)) for h in horizons] + [-1]
    events = (
        _event_steps(drift_end_step, n, "drift_end_step", K),
        _event_steps(end_step, n, "end_step", K),
        _event_steps(next_step, n, "next_step", K),
        int(round(check_positive(after_s, "after_s") / Ts)),
    )
    if fi is None:
        out.update(_after_events(onset, fd, None, det, names, *events))
        lab = np.where(det >= 0, "none", "undetected").astype(object)
        for h, off in zip(horizons, offs):
            out[f"label_{h:g}s"] = np.where((det >= 0) & (det + off >= K), CENSORED, lab).astype(
                object
            )
        out.update(
            isolated_parameter=np.full(n, "", dtype=object),
            isolated_sign=np.zeros(n, dtype=np.int64),
            isolation_delay_s=nan,
            isolation_after_detection_s=nan.copy(),
            held_isolation_s=nan.copy(),
            named_template=np.zeros(n, dtype=bool),
            correct_fraction=nan.copy(),
            magnitude=nan.copy(),
            magnitude_error=nan.copy(),
            unknown_ever=np.zeros(n, dtype=bool),
            label_end=lab.copy(),
            label_majority=lab.copy(),
        )
        for nm in names:
            out[f"magnitude_{nm}"] = nan.copy()
            out[f"angle_{nm}"] = nan.copy()
        return {k: out[k] for k in RUN_METRICS if k in out} | {
            k: v for k, v in out.items() if k not in RUN_METRICS
        }
    fi = np.asarray(fi, dtype=np.int64)
    if fi.ndim != 2 or fi.shape[0] != n or fi.shape[1] != K - fi_from:
        raise ValueError(f"fi must have shape ({n}, {K - fi_from}), got {fi.shape}")
    full = np.zeros((n, K), dtype=np.int64)  # the isolation over the whole run, 0 before fi_from
    full[:, fi_from:] = fi
    out.update(_after_events(onset, fd, full, det, names, *events))
    del full
    p = len(names)
    unk = fi == UNKNOWN
    det_k = np.where(det >= 0, det - fi_from, -1)
    d_from, d_after = isolation_delays(np.where(unk, 0, fi), det_k, tc, kf - fi_from, Ts)
    last = fi[:, -1]
    out["isolated_parameter"] = np.array(
        ["unknown" if c == UNKNOWN else names[abs(c) - 1] if c else "" for c in last], dtype=object
    )
    out["isolated_sign"] = np.where(last == UNKNOWN, 0, np.sign(last)).astype(np.int64)
    out["isolation_delay_s"] = d_from
    out["isolation_after_detection_s"] = d_after
    # the first sample from which the code is the true one to the end of the run
    post = np.arange(fi.shape[1])[None, :] >= (kf - fi_from)[:, None]
    wrong = (fi != tc[:, None]) & post
    anyw = wrong.any(axis=1)
    last_wrong = np.where(
        anyw, fi.shape[1] - 1 - np.argmax(wrong[:, ::-1], axis=1), (kf - fi_from) - 1
    )
    held = (tc != 0) & (last_wrong < fi.shape[1] - 1) & (kf < K)
    out["held_isolation_s"] = np.where(held, (last_wrong + 1 - (kf - fi_from)) * Ts, np.nan)
    out["named_template"] = np.any((fi != 0) & ~unk & post, axis=1)
    codes = values_at_offsets(fi, det_k, offs, fill=0)
    alarm = values_at_offsets(fd[:, fi_from:], det_k, offs, fill=False)
    labels = code_labels(codes, names, unknown_code=UNKNOWN).astype(object)
    labels[(codes == 0) & alarm] = "not yet"
    inside = values_at_offsets(np.ones(fi.shape, dtype=bool), det_k, offs, fill=False)
    labels[~inside] = CENSORED  # detected, but the horizon falls past the end of the run
    labels[det_k < 0] = "undetected"
    for j, key in enumerate([f"label_{h:g}s" for h in horizons] + ["label_end"]):
        out[key] = labels[:, j]
    out["unknown_ever"] = np.any(unk & post, axis=1)
    # the isolation signal's most frequent non-zero value from the detection on
    aft = np.arange(fi.shape[1])[None, :] >= np.where(det_k >= 0, det_k, fi.shape[1])[:, None]
    cand = [c for j in range(p) for c in (j + 1, -(j + 1))] + [UNKNOWN]
    counts = np.stack([((fi == c) & aft).sum(axis=1) for c in cand], axis=1)
    best = np.array(cand)[np.argmax(counts, axis=1)]
    maj = code_labels(
        np.where(counts.max(axis=1) > 0, best, 0), names, unknown_code=UNKNOWN
    ).astype(object)
    maj[det_k < 0] = "undetected"
    out["label_majority"] = maj
    # fraction of the detected samples after the fault at which fi names the true fault
    post = (np.arange(fi.shape[1])[None, :] >= (kf - fi_from)[:, None]) & fd[:, fi_from:]
    hits = ((fi == tc[:, None]) & post).sum(axis=1)
    npost = post.sum(axis=1)
    out["correct_fraction"] = np.where(
        (det >= 0) & (tc != 0), np.where(npost > 0, hits / np.maximum(npost, 1), 0.0), np.nan
    )
    col = np.abs(tc) - 1
    has = tc != 0
    if fm_tail is None and magnitude_tail is not None:
        mt = np.asarray(magnitude_tail, dtype=float)
        if mt.ndim != 2 or mt.shape[0] != n:
            raise ValueError(f"magnitude_tail must have shape ({n}, T), got {mt.shape}")
        with warnings.catch_warnings():  # all-NaN rows: "mean of empty slice"
            warnings.simplefilter("ignore", RuntimeWarning)
            mag = np.where(has & np.isfinite(mt).any(axis=1), np.nanmean(mt, axis=1), np.nan)
        out["magnitude"] = mag
        out["magnitude_error"] = np.where(has, mag - td, np.nan)
        for nm in names:
            out[f"magnitude_{nm}"] = np.full(n, np.nan)
            out[f"angle_{nm}"] = np.full(n, np.nan)
        return {k: out[k] for k in RUN_METRICS if k in out} | {
            k: v for k, v in out.items() if k not in RUN_METRICS
        }
    if fm_tail is None or an_tail is None:
        raise ValueError("fm_tail and an_tail (or magnitude_tail) are required with fi")
    fm_mean = np.asarray(fm_tail, dtype=float).mean(axis=1)
    an_mean = np.asarray(an_tail, dtype=float).mean(axis=1)
    if fm_mean.shape != (n, p) or an_mean.shape != (n, p):
        raise ValueError(f"fm_tail and an_tail must have shape ({n}, T, {p})")
    mag = np.where(has, fm_mean[np.arange(n), np.maximum(col, 0)], np.nan)
    out["magnitude"] = mag
    out["magnitude_error"] = np.where(has, mag - td, np.nan)
    for j, nm in enumerate(names):
        out[f"magnitude_{nm}"] = fm_mean[:, j]
        out[f"angle_{nm}"] = an_mean[:, j]
    return {k: out[k] for k in RUN_METRICS if k in out} | {
        k: v for k, v in out.items() if k not in RUN_METRICS
    }
