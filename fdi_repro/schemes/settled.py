"""Arm the paper's detector when its estimator has settled, not at a fixed time.

Almost every false alarm of the paper's scheme comes at the first complete window after the
detector is armed at 40 s (the Monte Carlo chapter): the RLS has just left its 20 s start-up memory
and its window centroid has not yet come into the nominal region.  Here each run is armed at
the first sample from which its *own* estimator has settled — the centroid statistic of the
estimates (computed without feedback: before arming the detector cannot act on the RLS) has
stayed at or below ``fraction`` of the detection limit for ``window`` consecutive samples — and
at ``latest`` if that never happens (a fault present from the start must still be caught).

:func:`settled_arm` is the one rule; the scheme with it is the registry's ``settled-arming``, a
member of the paper's family (:class:`fdi_repro.schemes.paper.scheme.PaperScheme` with
``arming="settled"``): the arming sample of each run is read off the family's open-loop row and
the on-line loop :func:`fdi_repro.schemes.paper.online.online_arx` runs with one arming sample
per run, everything else unchanged.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import as_finite_array, check_int, check_positive

__all__ = ["settled_arm"]


def settled_arm(
    cd: ArrayLike, limit: float, window: int, earliest: int, latest: int, fraction: float = 0.5
) -> NDArray[np.int64]:
    """First sample of each run at which the estimator counts as settled.

    Parameters
    ----------
    cd : array_like, shape (N, K)
        Centroid statistic of the estimates without detection feedback, with its window
        pushed from ``earliest`` on (0 before it is full).
    limit : float
        Detection limit.
    window : int
        Consecutive samples required at or below ``fraction * limit`` (the detector's ``L``).
    earliest, latest : int
        Arming is never before ``earliest + window - 1`` (the first full window) nor after
        ``latest``.
    fraction : float in (0, 1]

    Returns
    -------
    ndarray of int64, shape (N,)
    """
    c = as_finite_array(cd, "cd", ndim=2)
    limit = check_positive(limit, "limit")
    window = check_int(window, "window", minimum=1)
    earliest = check_int(earliest, "earliest", minimum=0)
    latest = check_int(latest, "latest", minimum=earliest)
    fraction = check_positive(fraction, "fraction")
    if fraction > 1:
        raise ValueError(f"fraction must be in (0, 1], got {fraction!r}")
    N, K = c.shape
    if latest >= K:
        raise ValueError(f"latest must be < K = {K}, got {latest}")
    first = earliest + window - 1
    ok = c <= fraction * limit
    ok[:, :first] = False
    # run length of consecutive ok samples ending at k, via the last not-ok index
    idx = np.where(~ok, np.arange(K)[None, :], -1)
    last_bad = np.maximum.accumulate(idx, axis=1)
    run = np.arange(K)[None, :] - last_bad
    settled = run >= window
    hit = settled.any(axis=1)
    arm = np.where(hit, np.argmax(settled, axis=1), latest)
    return np.minimum(arm, latest).astype(np.int64)
