"""Kernels of the output-error fits of the GLR scheme (:mod:`fdi_repro.schemes.glr`): OE(2, 2, nk)
models with a free initial condition at the window start, fitted by Levenberg-Marquardt --
any second-order plant (the *generic* hypothesis, :func:`oe_generic_fit`) or one parameter
family in OE form with the nominal model's uncertainty as a penalised nuisance
(:func:`oe_family_fit`).
"""

from __future__ import annotations

import numpy as np

from .jit import _kernel
from .linsolve import _interp, _solve

__all__ = ["oe_generic_eval", "oe_generic_fit", "oe_family_eval", "oe_family_fit"]


@_kernel()
def _stable2(f1, f2):
    # roots of z^2 + f1 z + f2 inside the unit circle (Jury conditions)
    return abs(f2) < 1.0 and abs(f1) < 1.0 + f2


@_kernel()
def oe_generic_eval(y, u, s, k_end, th, c1, c2, nk, JtJ, Jte, grad):
    """OE(2, 2, nk) output ``yg`` over ``[s, k_end]`` with ``yg(s-1) = c1``, ``yg(s-2) = c2``;
    RSS of ``y - yg``; normal equations in ``(f1, f2, b0, b1, c1, c2)`` when ``grad``."""
    f1, f2, b0, b1 = th[0], th[1], th[2], th[3]
    p1 = c1
    p2 = c2
    # sensitivities at k-1 and k-2 for the 6 parameters
    S1 = np.zeros(6)
    S2 = np.zeros(6)
    S1[4] = 1.0
    S2[5] = 1.0
    S = np.zeros(6)
    rss = 0.0
    if grad:
        for i in range(6):
            Jte[i] = 0.0
            for j in range(6):
                JtJ[i, j] = 0.0
    for k in range(s, k_end + 1):
        ua1 = u[k - nk]
        ua2 = u[k - nk - 1]
        yk = -f1 * p1 - f2 * p2 + b0 * ua1 + b1 * ua2
        e = y[k] - yk
        rss += e * e
        if grad:
            for i in range(6):
                S[i] = -f1 * S1[i] - f2 * S2[i]
            S[0] -= p1
            S[1] -= p2
            S[2] += ua1
            S[3] += ua2
            for i in range(6):
                Jte[i] += S[i] * e
                for j in range(i, 6):
                    JtJ[i, j] += S[i] * S[j]
            for i in range(6):
                S2[i] = S1[i]
                S1[i] = S[i]
        p2 = p1
        p1 = yk
    if grad:
        for i in range(6):
            for j in range(i):
                JtJ[i, j] = JtJ[j, i]
    return rss


@_kernel()
def oe_generic_fit(y, u, s, k_end, th0, nk, n_iter):
    """Levenberg-Marquardt fit of any OE(2, 2, nk) with free initial condition on ``[s, k_end]``.

    Returns ``(theta (4,), rss)``.
    """
    JtJ = np.zeros((6, 6))
    Jte = np.zeros(6)
    p = np.empty(6)
    p[:4] = th0
    p[4] = y[s - 1]
    p[5] = y[s - 2]
    rss = oe_generic_eval(y, u, s, k_end, p[:4], p[4], p[5], nk, JtJ, Jte, True)
    mu = 1e-3
    M = np.zeros((6, 6))
    for _ in range(n_iter):
        improved = False
        conv = False
        for _t in range(10):
            for i in range(6):
                for j in range(6):
                    M[i, j] = JtJ[i, j]
                M[i, i] = JtJ[i, i] * (1.0 + mu) + 1e-300
            dp = _solve(M, Jte, 6)
            if not np.all(np.isfinite(dp)):
                mu *= 10.0
                continue
            q = p + dp
            if not _stable2(q[0], q[1]):
                mu *= 10.0
                continue
            JtJ2 = np.zeros((6, 6))
            Jte2 = np.zeros(6)
            r2 = oe_generic_eval(y, u, s, k_end, q[:4], q[4], q[5], nk, JtJ2, Jte2, True)
            if r2 < rss:
                conv = (rss - r2) <= 1e-9 * rss
                p = q
                rss = r2
                JtJ[:, :] = JtJ2
                Jte[:] = Jte2
                mu = max(mu * 0.1, 1e-9)
                improved = True
                break
            mu *= 10.0
        if not improved or conv:
            break
    return p[:4].copy(), rss


@_kernel()
def oe_family_eval(y, u, s, k_end, th0, tabo, L0, dL, p, nk, Fs, JtJ, Jte, grad, fix_lam):
    """One family in OE form with the nominal model's uncertainty and a free initial condition:
    ``theta = th0 + delta + tabo(lam) - tabo(0)``, ``p = [lam, delta (4), c1, c2]``; returns
    ``RSS + delta' Fs delta`` and the normal equations (``lam`` held when ``fix_lam``)."""
    v = np.empty(4)
    sl = np.empty(4)
    v0 = np.empty(4)
    sl0 = np.empty(4)
    _interp(tabo, L0, dL, p[0], v, sl)
    _interp(tabo, L0, dL, 0.0, v0, sl0)
    if fix_lam:
        for i in range(4):
            sl[i] = 0.0
    f1 = th0[0] + p[1] + v[0] - v0[0]
    f2 = th0[1] + p[2] + v[1] - v0[1]
    b0 = th0[2] + p[3] + v[2] - v0[2]
    b1 = th0[3] + p[4] + v[3] - v0[3]
    p1 = p[5]
    p2 = p[6]
    S1 = np.zeros(7)
    S2 = np.zeros(7)
    S1[5] = 1.0
    S2[6] = 1.0
    S = np.zeros(7)
    rss = 0.0
    if grad:
        for i in range(7):
            Jte[i] = 0.0
            for j in range(7):
                JtJ[i, j] = 0.0
    for k in range(s, k_end + 1):
        ua1 = u[k - nk]
        ua2 = u[k - nk - 1]
        yk = -f1 * p1 - f2 * p2 + b0 * ua1 + b1 * ua2
        e = y[k] - yk
        rss += e * e
        if grad:
            for i in range(7):
                S[i] = -f1 * S1[i] - f2 * S2[i]
            S[0] += -sl[0] * p1 - sl[1] * p2 + sl[2] * ua1 + sl[3] * ua2
            S[1] -= p1
            S[2] -= p2
            S[3] += ua1
            S[4] += ua2
            for i in range(7):
                Jte[i] += S[i] * e
                for j in range(i, 7):
                    JtJ[i, j] += S[i] * S[j]
            for i in range(7):
                S2[i] = S1[i]
                S1[i] = S[i]
        p2 = p1
        p1 = yk
    pen = 0.0
    for a in range(4):
        for b in range(4):
            pen += p[1 + a] * Fs[a, b] * p[1 + b]
    if grad:
        for a in range(4):
            for b in range(4):
                JtJ[1 + a, 1 + b] += Fs[a, b]
                Jte[1 + a] -= Fs[a, b] * p[1 + b]
        for i in range(7):
            for j in range(i):
                JtJ[i, j] = JtJ[j, i]
        if fix_lam:
            for i in range(7):
                JtJ[0, i] = 0.0
                JtJ[i, 0] = 0.0
            JtJ[0, 0] = 1.0
            Jte[0] = 0.0
    return rss + pen


@_kernel()
def oe_family_fit(y, u, s, k_end, th0, tabo, L0, dL, lam0, nk, n_iter, Fs, fix_lam):
    """Levenberg-Marquardt of ``(lam, delta, c1, c2)``; returns ``(lam, objective)``."""
    n = 7
    JtJ = np.zeros((n, n))
    Jte = np.zeros(n)
    lo = L0 + 1e-6
    hi = L0 + dL * (tabo.shape[0] - 1) - 1e-6
    p = np.zeros(n)
    p[0] = min(max(lam0, lo), hi)
    p[5] = y[s - 1]
    p[6] = y[s - 2]
    rss = oe_family_eval(y, u, s, k_end, th0, tabo, L0, dL, p, nk, Fs, JtJ, Jte, True, fix_lam)
    mu = 1e-3
    M = np.zeros((n, n))
    JtJ2 = np.zeros((n, n))
    Jte2 = np.zeros(n)
    for _ in range(n_iter):
        improved = False
        conv = False
        for _t in range(10):
            for i in range(n):
                for j in range(n):
                    M[i, j] = JtJ[i, j]
                M[i, i] = JtJ[i, i] * (1.0 + mu) + 1e-300
            dp = _solve(M, Jte, n)
            if not np.all(np.isfinite(dp)):
                mu *= 10.0
                continue
            q = p + dp
            q[0] = min(max(q[0], lo), hi)
            r2 = oe_family_eval(
                y, u, s, k_end, th0, tabo, L0, dL, q, nk, Fs, JtJ2, Jte2, True, fix_lam
            )
            if r2 < rss:
                conv = (rss - r2) <= 1e-9 * rss
                p = q
                rss = r2
                JtJ[:, :] = JtJ2
                Jte[:] = Jte2
                mu = max(mu * 0.1, 1e-9)
                improved = True
                break
            mu *= 10.0
        if not improved or conv:
            break
    return p[0], rss
