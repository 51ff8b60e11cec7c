"""Kernels of the sliding-window detector (paper II.D, :mod:`fdi_repro.detect.window`): the
projection on the PCA scores and their T², the window means, the SPE of the window mean, the
alarm latch, and their whole-record and step-wise entry points.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from .jit import BoolArray, FloatArray, IntArray, _kernel

__all__ = [
    "detector_rows",
    "scores_series",
    "t2_series",
    "centroid_series",
    "signal_t2_series",
    "alarm_series",
]


@_kernel()
def _window_push(ring, pos, value):
    """Write ``value`` (length ``c``) at ring slot ``pos`` of ``ring`` (L, c)."""
    for c in range(ring.shape[1]):
        ring[pos, c] = value[c]


@_kernel()
def _window_step(ring, sums, slot, pushes, value, mean_out):
    """Push ``value`` into ring slot ``slot`` and return the window mean in ``mean_out``.

    The sums are running sums (``+ new - old``), re-synchronised from the ring whenever the
    ring wraps (``slot`` is the last one; summed oldest first) so that round-off cannot
    accumulate over long records; ``pushes`` counts pushes since the ring was empty (capped at
    ``L``) and is returned updated.  Callers fill the ring in slot order 0, 1, ..., L - 1, 0, ...
    from slot 0 when it is empty, so its first full window is at slot ``L - 1``, where the sums
    are re-synchronised: the mean is that of the last ``L`` pushes once ``L`` have been made,
    whatever the ring held before (zeros, or the values before a reset).
    """
    L, nc = ring.shape
    for c in range(nc):
        sums[c] += value[c] - ring[slot, c]
        ring[slot, c] = value[c]
    if slot == L - 1:
        for c in range(nc):
            acc = 0.0
            for j in range(L):
                acc += ring[j, c]
            sums[c] = acc
    inv = 1.0 / L
    for c in range(nc):
        mean_out[c] = sums[c] * inv
    return pushes + 1 if pushes < L else L


@_kernel()
def _t2(c, inv_eig):
    """``sum_i c_i^2 / lambda_i`` (left side of eq. (7))."""
    acc = 0.0
    for i in range(c.shape[0]):
        acc += c[i] * c[i] * inv_eig[i]
    return acc


@_kernel()
def _standardize_project(theta, mean, inv_scale, P, x_out, s_out):
    """``x = (theta - mean) / scale`` (eq. (4), ``inv_scale = 1 / scale``) and scores
    ``s = P^T x`` (eq. (6))."""
    m = theta.shape[0]
    for b in range(m):
        x_out[b] = (theta[b] - mean[b]) * inv_scale[b]
    for c in range(P.shape[1]):
        acc = 0.0
        for b in range(m):
            acc += x_out[b] * P[b, c]
        s_out[c] = acc


@_kernel(parallel=True)
def scores_series(
    theta: FloatArray, mean: FloatArray, inv_scale: FloatArray, P: FloatArray, out: FloatArray
) -> None:
    """Eq. (4)-(6) for ``B`` rows: ``theta`` (B, m) -> scores ``out`` (B, a), with the
    detector's arithmetic (:func:`_standardize_project`)."""
    B, m = theta.shape
    for i in prange(B):
        x = np.empty(m)
        _standardize_project(theta[i], mean, inv_scale, P, x, out[i])


@_kernel(parallel=True)
def t2_series(scores: FloatArray, inv_eig: FloatArray, out: FloatArray) -> None:
    """Left side of eq. (7) for ``B`` rows of scores (B, a), with the detector's arithmetic."""
    for i in prange(scores.shape[0]):
        out[i] = _t2(scores[i], inv_eig)


@_kernel()
def _spe(xb, P, tmp):
    """Q statistic ``||xb - P P^T xb||^2`` of a (window-mean) standardised vector."""
    m, a = P.shape
    for c in range(a):
        acc = 0.0
        for b in range(m):
            acc += xb[b] * P[b, c]
        tmp[c] = acc
    q = 0.0
    for b in range(m):
        acc = 0.0
        for c in range(a):
            acc += P[b, c] * tmp[c]
        res = xb[b] - acc
        q += res * res
    return q


@_kernel()
def _alarm_update(exceed, counted, armed, below, rearm):
    """Latch of the window detector (detection.py): returns ``(onset, armed, below)``.

    An onset is an excursion while armed; it disarms; ``rearm`` consecutive counted samples
    back inside the limit re-arm.
    """
    onset = exceed and armed
    if exceed:
        below = 0
    elif counted:
        below += 1
    armed = (not exceed) and (armed or below >= rearm)
    return onset, armed, below


@_kernel()
def detector_rows(
    theta: FloatArray,
    active: BoolArray,
    mean: FloatArray,
    inv_scale: FloatArray,
    P: FloatArray,
    inv_eig: FloatArray,
    limit: float,
    rearm: int,
    ring: FloatArray,
    sums: FloatArray,
    pos: IntArray,
    count: IntArray,
    armed: BoolArray,
    below: IntArray,
    cd_out: FloatArray,
    fd_out: BoolArray,
    onset_out: BoolArray,
) -> None:
    """One step of the sliding-window detector for ``N`` rows (detection.WindowDetector).

    ring : (N, L, a) scores and sums (N, a) their running sums (:func:`_window_step`); pos
    (the next ring slot), count (pushes since the window was empty, capped at ``L``: the
    window step's count), below : (N,) int64; armed : (N,) bool; updated in place for active
    rows (inactive rows are frozen and output 0 / False).
    """
    N, L, a = ring.shape
    m = theta.shape[1]
    x = np.empty(m)
    s = np.empty(a)
    c = np.empty(a)
    for i in range(N):
        if not active[i]:
            cd_out[i] = 0.0
            fd_out[i] = False
            onset_out[i] = False
            continue
        _standardize_project(theta[i], mean, inv_scale, P, x, s)
        count[i] = _window_step(ring[i], sums[i], pos[i], count[i], s, c)
        pos[i] = pos[i] + 1 if pos[i] + 1 < L else 0
        full = count[i] == L
        cd = 0.0
        if full:
            cd = _t2(c, inv_eig)
        exceed = full and cd > limit
        o, armed[i], below[i] = _alarm_update(exceed, full, armed[i], below[i], rearm)
        cd_out[i] = cd
        fd_out[i] = exceed
        onset_out[i] = o


@_kernel(parallel=True)
def centroid_series(x: FloatArray, L: int, out: FloatArray) -> None:
    """Trailing window means of ``x`` (N, K, c) into ``out`` (N, K, c) with the on-line
    detector's arithmetic (:func:`_window_step`); rows ``k < L - 1`` average the zeros the ring
    starts with (callers mark them invalid)."""
    N, K, nc = x.shape
    for i in prange(N):
        ring = np.zeros((L, nc))
        sums = np.zeros(nc)
        pushes = 0
        for k in range(K):
            pushes = _window_step(ring, sums, k % L, pushes, x[i, k], out[i, k])


@_kernel(parallel=True)
def signal_t2_series(
    r: FloatArray,
    y: FloatArray,
    u: FloatArray,
    lags: int,
    mean: FloatArray,
    inv_scale: FloatArray,
    P: FloatArray,
    inv_eig: FloatArray,
    L: int,
    arm: int,
    out: FloatArray,
) -> None:
    """Centroid T^2 of lagged loop signals (the "traditional" signal PCA, signalpca.py).

    ``z(k) = [r(k), y(k), u(k), r(k-1), ..., u(k-lags)]`` (zeros before the record), projected
    like the ARX parameters (:func:`_standardize_project`) and pushed from ``arm`` on into the
    detector's window (:func:`_window_step`); ``out`` (N, K) is the T^2 of the window mean once
    ``L`` samples are in, 0 before.
    """
    N, K = y.shape
    nz = 3 * (lags + 1)
    a = P.shape[1]
    for i in prange(N):
        z = np.zeros(nz)
        x = np.empty(nz)
        s = np.empty(a)
        c = np.empty(a)
        ring = np.zeros((L, a))
        sums = np.zeros(a)
        pushes = 0
        slot = 0
        for k in range(K):
            if k < arm:
                out[i, k] = 0.0
                continue
            for j in range(lags + 1):
                if k - j >= 0:
                    z[3 * j] = r[i, k - j]
                    z[3 * j + 1] = y[i, k - j]
                    z[3 * j + 2] = u[i, k - j]
                else:
                    z[3 * j] = 0.0
                    z[3 * j + 1] = 0.0
                    z[3 * j + 2] = 0.0
            _standardize_project(z, mean, inv_scale, P, x, s)
            pushes = _window_step(ring, sums, slot, pushes, s, c)
            slot = slot + 1 if slot + 1 < L else 0
            out[i, k] = _t2(c, inv_eig) if pushes >= L else 0.0


@_kernel()
def alarm_series(exceed: BoolArray, counted: BoolArray, rearm: int, onset_out: BoolArray) -> None:
    """The detector latch over whole records: exceed, counted (N, K) bool -> onset_out."""
    N, K = exceed.shape
    for i in range(N):
        armed = True
        below = 0
        for k in range(K):
            onset_out[i, k], armed, below = _alarm_update(
                exceed[i, k], counted[i, k], armed, below, rearm
            )
