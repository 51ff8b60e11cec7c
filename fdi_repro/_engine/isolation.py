"""Kernels of the influence-matrix isolation (paper II.E, eqs. (12)–(14),
:mod:`fdi_repro.isolate.influence_matrix`): per deviation, the angles to the influence vectors,
the eq. (12) magnitudes and the single-fault decision; over stacked rows (:func:`isolate_rows`)
and over the records of the on-line scheme (:func:`isolate_series`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from .jit import BoolArray, FloatArray, IntArray, _kernel
from .window import _window_push

__all__ = ["DEV_SAMPLE", "DEV_WINDOW", "DEV_SINCE_ONSET", "isolate_rows", "isolate_series"]


#: How the feature deviation of the isolation is formed (see :func:`isolate_series`).
DEV_SAMPLE, DEV_WINDOW, DEV_SINCE_ONSET = 0, 1, 2


#: |d|^2 within (_TINY, _HUGE) normalises without scaling (no underflow or overflow of the sum).
_TINY = 1e-280
_HUGE = 1e280


@_kernel()
def _isolate_row(d, unit, norms, weight, active, an_out, fm_out, angles):
    """Angles, eq. (12) magnitudes and the single-fault decision for one deviation ``d`` (m,).

    an_out (p,): direct angles [deg] between ``d`` and each unit column of ``unit`` (m, p):
    ``arccos`` of the cosine, or Kahan's ``2 atan2(|u - w|, |u + w|)`` where ``|cos| > 0.999``
    (``arccos`` loses digits there); 90 for ``d = 0``.  fm_out (p,): ``Omega_j^T d /
    |Omega_j|^2`` from the unit projection.  The decision is the largest ``weight_j |Omega_hat_j^T
    d|`` (``weight = 1``: eq. (14), the same decision as the minimum direct/indirect angle;
    ties to the lowest column; sign +1 for a non-negative projection).  Returns ``(index, sign,
    angle, magnitude)``, or ``(-1, 0, 90, 0)`` when not ``active`` or ``d = 0``.
    ``angles=False`` skips the trigonometry (``an_out`` and the returned angle are NaN): the
    decision and the magnitudes only.
    """
    m, p = unit.shape
    n2 = 0.0
    for b in range(m):
        n2 += d[b] * d[b]
    if n2 > _TINY and n2 < _HUGE:
        zero = False
        inv_n = 1.0 / math.sqrt(n2) if angles else 0.0  # 1 / |d|, for the cosines only
    else:
        # |d| of 1e-300 or 1e300: scaled by the largest entry first, so d keeps its direction
        smax = 0.0
        for b in range(m):
            ab = abs(d[b])
            if ab > smax:
                smax = ab
        zero = smax == 0.0
        inv_n = 0.0
        if not zero:
            inv_s = 1.0 / smax
            n2 = 0.0
            for b in range(m):
                t = d[b] * inv_s
                n2 += t * t
            inv_n = inv_s / math.sqrt(n2)
    best = -1
    bestscore = -1.0
    bestproj = 0.0
    for j in range(p):
        proj = 0.0
        for b in range(m):
            proj += d[b] * unit[b, j]
        fm_out[j] = proj / norms[j]
        if not angles:
            an_out[j] = np.nan
        elif zero:
            an_out[j] = 90.0
        else:
            cs = proj * inv_n
            if abs(cs) > 0.999:
                dm = 0.0
                dp = 0.0
                for b in range(m):
                    ub = d[b] * inv_n  # the unit deviation
                    dm += (ub - unit[b, j]) ** 2
                    dp += (ub + unit[b, j]) ** 2
                ang = 2.0 * math.atan2(math.sqrt(dm), math.sqrt(dp))
            else:
                ang = math.acos(cs)
            an_out[j] = min(max(ang * (180.0 / math.pi), 0.0), 180.0)
        score = abs(proj) * weight[j]
        if score > bestscore:
            bestscore = score
            best = j
            bestproj = proj
    if zero or not active:
        return -1, 0, 90.0, 0.0
    sign = 1 if bestproj >= 0.0 else -1
    angle = an_out[best] if sign > 0 else 180.0 - an_out[best]
    return best, sign, angle, fm_out[best]


@_kernel(parallel=True)
def isolate_rows(
    D: FloatArray,
    unit: FloatArray,
    norms: FloatArray,
    weight: FloatArray,
    active: BoolArray,
    angles: bool,
    an_out: FloatArray,
    fm_out: FloatArray,
    index_out: IntArray,
    sign_out: IntArray,
    angle_out: FloatArray,
    mag_out: FloatArray,
) -> None:
    """:func:`_isolate_row` for each of the ``B`` rows of ``D`` (B, m) (the functions of
    isolate/influence_matrix.py), rows in parallel: each row is written by one iteration only."""
    for i in prange(D.shape[0]):
        idx, sg, ang, mag = _isolate_row(
            D[i], unit, norms, weight, active[i], an_out[i], fm_out[i], angles
        )
        index_out[i] = idx
        sign_out[i] = sg
        angle_out[i] = ang
        mag_out[i] = mag


@_kernel(parallel=True)
def isolate_series(
    theta: FloatArray,
    theta_nom: FloatArray,
    T: FloatArray,
    identity: bool,
    unit: FloatArray,
    norms: FloatArray,
    weight: FloatArray,
    active: BoolArray,
    onset: BoolArray,
    deviation: int,
    L: int,
    record_from: int,
    an_out: FloatArray,
    fm_out: FloatArray,
    fi_out: IntArray,
) -> None:
    """Isolation along whole records (diagnosis.diagnose): theta (N, K, m) -> an, fm (N, K, p),
    fi (N, K) int64 (``sign * (index + 1)``, 0 where not ``active``).

    The deviation is ``T (theta_dev - theta_nom)`` with ``T`` (m2, m) the comparison space
    (identity — then ``identity`` is True and ``T`` is not used —, ``diag(1/sigma)`` or
    ``P^T diag(1/sigma)``) and ``unit``/``norms`` those of the
    transformed influence vectors; ``theta_dev`` is ``theta(k)`` (``DEV_SAMPLE``), the mean of
    the last ``L`` estimates (``DEV_WINDOW``; of the ``k + 1`` available at the start) or the
    mean of the estimates since the latest detection onset (``DEV_SINCE_ONSET``; ``theta(k)``
    before any onset).  ``an_out``/``fm_out`` (N, K - record_from, p) hold the angles and
    magnitudes of samples ``k >= record_from`` only (the trigonometry is skipped before it).
    """
    N, K, m = theta.shape
    m2 = m if identity else T.shape[0]
    for i in prange(N):
        ring = np.zeros((L, m))
        acc = np.zeros(m)
        dv = np.empty(m)
        d = np.empty(m2)
        an_tmp = np.empty(unit.shape[1])
        fm_tmp = np.empty(unit.shape[1])
        cnt = -1
        for k in range(K):
            if deviation == DEV_WINDOW:
                slot = k % L
                _window_push(ring, slot, theta[i, k])
                n = min(k + 1, L)
                for b in range(m):
                    dv[b] = 0.0
                for j in range(n - 1, -1, -1):
                    s = (slot - j) % L
                    for b in range(m):
                        dv[b] += ring[s, b]
                for b in range(m):
                    dv[b] /= n
            elif deviation == DEV_SINCE_ONSET:
                if onset[i, k]:
                    cnt = 0
                    for b in range(m):
                        acc[b] = 0.0
                if cnt >= 0:
                    for b in range(m):
                        acc[b] += theta[i, k, b]
                    cnt += 1
                    for b in range(m):
                        dv[b] = acc[b] / cnt
                else:
                    for b in range(m):
                        dv[b] = theta[i, k, b]
            else:
                for b in range(m):
                    dv[b] = theta[i, k, b]
            if identity:
                for b in range(m):
                    d[b] = dv[b] - theta_nom[b]
            else:
                for c in range(m2):
                    t = 0.0
                    for b in range(m):
                        t += T[c, b] * (dv[b] - theta_nom[b])
                    d[c] = t
            if k >= record_from:
                idx, sg, ang, mag = _isolate_row(
                    d,
                    unit,
                    norms,
                    weight,
                    active[i, k],
                    an_out[i, k - record_from],
                    fm_out[i, k - record_from],
                    True,
                )
            else:
                idx, sg, ang, mag = _isolate_row(
                    d, unit, norms, weight, active[i, k], an_tmp, fm_tmp, False
                )
            fi_out[i, k] = sg * (idx + 1) if idx >= 0 else 0
