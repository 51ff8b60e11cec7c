"""Kernels of the fault signatures (:mod:`fdi_repro.isolate.signatures`): the response of the
plant model switched at one sample, and the residual sum of squares of every switch
hypothesis.
"""

from __future__ import annotations

import numpy as np

from .jit import FloatArray, IntArray, _kernel

__all__ = ["switched_rss_kernel", "switched_response_kernel"]


@_kernel()
def _response_step(dl, phi_k, j, na, Fg, Dg, Wg):
    """Next value of the switched response ``j`` samples after the switch (``j >= 1``)."""
    m = phi_k.shape[0]
    acc = 0.0
    if j < na:
        for q in range(m):
            acc += phi_k[q] * Wg[j - 1, q]
        return acc
    for q in range(m):
        acc += phi_k[q] * Dg[q]
    for q in range(na):
        acc -= Fg[q] * dl[q]
    return acc


@_kernel()
def switched_response_kernel(
    phi: FloatArray, t0: int, k_end: int, F: FloatArray, D: FloatArray, W: FloatArray
) -> FloatArray:
    """Switched responses ``Delta_g(k)``, ``k = t0 .. k_end``, of ``G`` hypotheses (G, n).

    ``Delta(t0) = 0`` (the switch sample's output is unaffected); for ``1 <= j < na``
    ``Delta(t0 + j) = phi(t0 + j) . W[g, j - 1]`` (learned first steps); from ``j = na`` on
    ``Delta(k) = -sum_q F[g, q] Delta(k - 1 - q) + phi(k) . D[g]``.
    ``phi`` (K, m) regressors of the nominal noise-free output; ``F`` (G, na), ``D`` (G, m),
    ``W`` (G, max(na - 1, 1), m).
    """
    G, na = F.shape
    n = k_end - t0 + 1
    out = np.zeros((G, n))
    dl = np.zeros(na)
    for h in range(G):
        for q in range(na):
            dl[q] = 0.0
        for j in range(1, n):
            d = _response_step(dl, phi[t0 + j], j, na, F[h], D[h], W[h])
            for q in range(na - 1, 0, -1):
                dl[q] = dl[q - 1]
            dl[0] = d
            out[h, j] = d
    return out


@_kernel()
def switched_rss_kernel(
    r0: FloatArray,
    phi: FloatArray,
    s: int,
    k_end: int,
    t0s: IntArray,
    F: FloatArray,
    D: FloatArray,
    W: FloatArray,
) -> FloatArray:
    """Residual sums of squares of switched hypotheses over the span ``[s, k_end]``.

    Hypothesis ``(g, c)``: nominal up to the switch sample ``t0s[c] >= s``, then the response
    of template ``g`` (see :func:`switched_response_kernel`).  The residual is ``r0(k)``
    before the switch and ``r0(k) - Delta(k)`` after.  Returns ``rss`` (G, C).
    """
    G, na = F.shape
    m = phi.shape[1]
    C = t0s.shape[0]
    rss = np.zeros((G, C))
    dl = np.zeros(na)
    for c in range(C):
        t0 = t0s[c]
        pre = 0.0
        for k in range(s, t0 + 1):
            pre += r0[k] * r0[k]
        for h in range(G):
            for q in range(na):
                dl[q] = 0.0
            acc = pre
            for k in range(t0 + 1, k_end + 1):
                j = k - t0
                d = 0.0
                if j < na:
                    for q in range(m):
                        d += phi[k, q] * W[h, j - 1, q]
                else:
                    for q in range(m):
                        d += phi[k, q] * D[h, q]
                    for q in range(na):
                        d -= F[h, q] * dl[q]
                for q in range(na - 1, 0, -1):
                    dl[q] = dl[q - 1]
                dl[0] = d
                e = r0[k] - d
                acc += e * e
            rss[h, c] = acc
    return rss
