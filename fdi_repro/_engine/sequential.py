"""Kernels of the sequential tests of the structured diagnosis
(:mod:`fdi_repro.detect.sequential`): Page's CUSUM and the alarm episodes of several CUSUM
channels.
"""

from __future__ import annotations

import numpy as np

from .jit import BoolArray, FloatArray, IntArray, _kernel

__all__ = ["cusum_kernel", "episodes_kernel"]


# The recursions of the structured diagnosis (fdi_repro.detect.sequential, signatures, structured):
# CUSUMs, alarm episodes, and the switched fault responses of the fault signatures.


@_kernel()
def cusum_kernel(llr: FloatArray, start: int) -> tuple[FloatArray, IntArray]:
    """Page's CUSUM ``g(k) = max(0, g(k-1) + llr(k))`` per row from sample ``start`` on.

    ``llr`` (N, K) float64.  Returns ``g`` (N, K) (0 before ``start``) and ``last0`` (N, K)
    int64, the last sample ``j <= k`` with ``g(j) = 0`` (the CUSUM's change-time estimate:
    the change is taken to act from ``j + 1`` on).
    """
    n, K = llr.shape
    g = np.zeros((n, K))
    last0 = np.empty((n, K), dtype=np.int64)
    for i in range(n):
        gi = 0.0
        l0 = 0
        for k in range(K):
            if k >= start:
                gi = gi + llr[i, k]
                if gi <= 0.0:
                    gi = 0.0
            if gi == 0.0:
                l0 = k
            g[i, k] = gi
            last0[i, k] = l0
    return g, last0


@_kernel()
def episodes_kernel(g: FloatArray, thr: FloatArray) -> tuple[BoolArray, BoolArray, IntArray]:
    """Alarm episodes from channel statistics ``g`` (N, K, C) and thresholds ``thr`` (C,).

    An episode starts (``onset``) at the first sample where some channel reaches its
    threshold while the detector is armed; it lasts (``fd``) while any channel is above zero
    and ends at the first sample where all are back at zero, which re-arms the detector.
    ``crossed`` (N, K) int64 is the bit mask (bit ``c`` for channel ``c``) of the channels that
    have reached their threshold since the episode began (0 outside episodes).
    """
    n, K, C = g.shape
    fd = np.zeros((n, K), dtype=np.bool_)
    onset = np.zeros((n, K), dtype=np.bool_)
    crossed = np.zeros((n, K), dtype=np.int64)
    for i in range(n):
        on = False
        mask = 0
        for k in range(K):
            hit = 0
            pos = False
            for c in range(C):
                if g[i, k, c] >= thr[c]:
                    hit |= 1 << c
                if g[i, k, c] > 0.0:
                    pos = True
            if on:
                if not pos:
                    on = False
                    mask = 0
                else:
                    mask |= hit
            elif hit != 0:
                on = True
                onset[i, k] = True
                mask = hit
            fd[i, k] = on
            crossed[i, k] = mask
    return fd, onset, crossed
