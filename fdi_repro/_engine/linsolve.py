"""Small dense linear algebra of the GLR scheme's kernels (:mod:`fdi_repro.schemes.glr`):
the solution of a symmetric positive-definite system by Gaussian elimination, and the
linear interpolation of a table of model rows on a uniform grid of log multipliers.
"""

from __future__ import annotations

import numpy as np

from .jit import _kernel

__all__ = ["_solve", "_interp"]


@_kernel()
def _solve(M, b, n):
    """Solve ``M x = b`` (n x n, symmetric positive definite) by Gaussian elimination."""
    A = M.copy()
    x = b.copy()
    for i in range(n):
        p = A[i, i]
        if p <= 0.0:
            return x * np.nan
        for j in range(i + 1, n):
            f = A[j, i] / p
            for c in range(i, n):
                A[j, c] -= f * A[i, c]
            x[j] -= f * x[i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for c in range(i + 1, n):
            s -= A[i, c] * x[c]
        x[i] = s / A[i, i]
    return x


@_kernel()
def _interp(tab, L0, dL, lm, out, slope):
    """Linear interpolation of table rows ``tab (G, c)`` at ``log m = lm``; value and slope."""
    G = tab.shape[0]
    x = (lm - L0) / dL
    if x < 0.0:
        x = 0.0
    if x > G - 1.000001:
        x = G - 1.000001
    i = int(x)
    w = x - i
    c = tab.shape[1]
    for j in range(c):
        a = tab[i, j]
        b = tab[i + 1, j]
        out[j] = a + w * (b - a)
        slope[j] = (b - a) / dL
