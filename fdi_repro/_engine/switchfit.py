"""Kernels of the switched physical hypotheses of the GLR scheme (:mod:`fdi_repro.schemes.glr`).

A hypothesis is the calibrated motor model switched at ``t0`` to one parameter times
``gamma`` (its state carried over the switch; a ramp of ``n_r`` samples when ``n_r > 1``),
``lam = log gamma`` free, with nuisance columns profiled out under a Gaussian prior: the
nominal model's sensitivities ``Sn`` (K, 4) and ``m`` model-uncertainty columns (the
hypothesis on the model perturbed along its unidentified directions).  Tables ``tabs``
(1 + m, G, 8) hold the ZOH rows ``[A11, A12, A21, A22, B1, B2, C1, C2]`` at multipliers
``exp(L0 + g dL)``.  The accumulator layout of ``q = 4 + m`` columns is
``[ee, ed, dd, Se (q), Sd (q), SS (q (q + 1) / 2, upper, row-major)]``.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import _kernel
from .linsolve import _interp, _solve

__all__ = [
    "nominal_states",
    "switch_eval_q",
    "profile_q",
    "nuisance_q",
    "switch_nuisance_q",
    "hyp_monitor_q",
    "switch_fit_q",
    "switch_scan_q",
    "switch_check_q",
    "ridge_rss",
]


@_kernel()
def nominal_states(u, d, Ad, Bd, C, ua_ss, ua, xm, ym):
    """Calibrated nominal model driven by ``u(k - d)`` from the steady state ``ua_ss``."""
    K = u.shape[0]
    xp1 = 0.0
    xp2 = 0.0
    # steady state: x = (I - Ad)^-1 Bd ua_ss
    a11 = 1.0 - Ad[0, 0]
    a12 = -Ad[0, 1]
    a21 = -Ad[1, 0]
    a22 = 1.0 - Ad[1, 1]
    det = a11 * a22 - a12 * a21
    xp1 = (a22 * Bd[0] - a12 * Bd[1]) / det * ua_ss
    xp2 = (-a21 * Bd[0] + a11 * Bd[1]) / det * ua_ss
    for k in range(K):
        ua[k] = u[k - d] if k >= d else ua_ss
        xm[k, 0] = xp1
        xm[k, 1] = xp2
        ym[k] = C[0] * xp1 + C[1] * xp2
        n1 = Ad[0, 0] * xp1 + Ad[0, 1] * xp2 + Bd[0] * ua[k]
        n2 = Ad[1, 0] * xp1 + Ad[1, 1] * xp2 + Bd[1] * ua[k]
        xp1 = n1
        xp2 = n2


@_kernel()
def switch_eval_q(r0, ua, yms, x0s, tabs, L0, dL, lam, t0, n_r, k_end, grad, Sn, hstep, acc, k_acc):
    """:func:`switch_eval` with ``m = tabs.shape[0] - 1`` model-uncertainty columns
    ``D_l = (Delta_l - Delta_0) / hstep`` (the hypothesis on the calibrated model perturbed along
    its l-th unidentified direction, each with its own nominal trajectory ``yms[l]``) appended to
    the four nominal-model columns ``Sn``.  ``q = 4 + m``; ``acc`` receives
    ``[ee, ed, dd, Se (q), Sd (q), SS (q (q + 1) / 2, upper, row-major)]``."""
    M1 = tabs.shape[0]
    m = M1 - 1
    q = 4 + m
    v = np.empty((M1, 8))
    sl = np.empty(8)
    sl2 = np.empty(8)
    col = np.empty(q)
    for j in range(acc.shape[0]):
        acc[j] = 0.0
    X1 = np.empty(M1)
    X2 = np.empty(M1)
    for ll in range(M1):
        X1[ll] = x0s[ll, 0]
        X2[ll] = x0s[ll, 1]
    s1 = 0.0
    s2 = 0.0
    g = math.exp(lam)
    for k in range(t0, k_end + 1):
        rho = (k - t0 + 1.0) / n_r
        if rho > 1.0:
            rho = 1.0
        mm = 1.0 + (g - 1.0) * rho
        if mm < 1e-6:
            mm = 1e-6
        lm = math.log(mm)
        _interp(tabs[0], L0, dL, lm, v[0], sl)
        for ll in range(1, M1):
            _interp(tabs[ll], L0, dL, lm, v[ll], sl2)
        dlm = g * rho / mm
        d0 = v[0, 6] * X1[0] + v[0, 7] * X2[0] - yms[0, k]
        e = r0[k] - d0
        if k >= k_acc:
            for a in range(4):
                col[a] = Sn[k, a]
            for ll in range(1, M1):
                dl = v[ll, 6] * X1[ll] + v[ll, 7] * X2[ll] - yms[ll, k]
                col[3 + ll] = (dl - d0) / hstep
            acc[0] += e * e
            p = 3 + 2 * q
            for a in range(q):
                acc[3 + a] += col[a] * e
                for b in range(a, q):
                    acc[p] += col[a] * col[b]
                    p += 1
        if grad:
            dd = v[0, 6] * s1 + v[0, 7] * s2 + dlm * (sl[6] * X1[0] + sl[7] * X2[0])
            if k >= k_acc:
                acc[1] += e * dd
                acc[2] += dd * dd
                for a in range(q):
                    acc[3 + q + a] += col[a] * dd
            n1 = v[0, 0] * s1 + v[0, 1] * s2 + dlm * (sl[0] * X1[0] + sl[1] * X2[0] + sl[4] * ua[k])
            n2 = v[0, 2] * s1 + v[0, 3] * s2 + dlm * (sl[2] * X1[0] + sl[3] * X2[0] + sl[5] * ua[k])
            s1 = n1
            s2 = n2
        for ll in range(M1):
            y1 = v[ll, 0] * X1[ll] + v[ll, 1] * X2[ll] + v[ll, 4] * ua[k]
            y2 = v[ll, 2] * X1[ll] + v[ll, 3] * X2[ll] + v[ll, 5] * ua[k]
            X1[ll] = y1
            X2[ll] = y2


@_kernel()
def profile_q(acc, q, pre, Fs, grad):
    """:func:`_profile` for ``q`` nuisance columns (prior ``Fs`` (q, q))."""
    M = np.empty((q, q))
    p = 3 + 2 * q
    for a in range(q):
        for b in range(a, q):
            M[a, b] = acc[p] + Fs[a, b]
            M[b, a] = M[a, b]
            p += 1
    be = acc[3 : 3 + q].copy()
    dl = _solve(M, be, q)
    Q = acc[0] + pre
    for a in range(q):
        Q -= be[a] * dl[a]
    step = 0.0
    if grad:
        sd = acc[3 + q : 3 + 2 * q].copy()
        md = _solve(M, sd, q)
        num = acc[1]
        den = acc[2]
        for a in range(q):
            num -= dl[a] * sd[a]
            den -= sd[a] * md[a]
        if den > 0.0:
            step = num / den
    return Q, step


@_kernel()
def nuisance_q(acc, q, Fs):
    """The profiled nuisance coefficients of :func:`profile_q`."""
    M = np.empty((q, q))
    p = 3 + 2 * q
    for a in range(q):
        for b in range(a, q):
            M[a, b] = acc[p] + Fs[a, b]
            M[b, a] = M[a, b]
            p += 1
    return _solve(M, acc[3 : 3 + q].copy(), q)


@_kernel()
def switch_nuisance_q(r0, ua, yms, x0s, tabs, L0, dL, lam, t0, n_r, k_end, Sn, Fs, hstep):
    q = 4 + tabs.shape[0] - 1
    acc = np.zeros(3 + 2 * q + q * (q + 1) // 2)
    switch_eval_q(r0, ua, yms, x0s, tabs, L0, dL, lam, t0, n_r, k_end, False, Sn, hstep, acc, -1)
    return nuisance_q(acc, q, Fs)


@_kernel()
def hyp_monitor_q(
    r0, ua, yms, x0s, tabs, L0, dL, lam, t0, n_r, k_from, k_end, Sn, coef, hstep, s2, rho, h
):
    """:func:`hyp_monitor` of the hypothesis with its fitted nuisance ``coef`` (q,) applied."""
    M1 = tabs.shape[0]
    v = np.empty((M1, 8))
    sl = np.empty(8)
    X1 = np.empty(M1)
    X2 = np.empty(M1)
    for ll in range(M1):
        X1[ll] = x0s[ll, 0]
        X2[ll] = x0s[ll, 1]
    g = math.exp(lam)
    a = 1.0 - 1.0 / rho
    b = math.log(rho)
    G = 0.0
    for k in range(t0, k_end + 1):
        rr = (k - t0 + 1.0) / n_r
        if rr > 1.0:
            rr = 1.0
        mm = 1.0 + (g - 1.0) * rr
        if mm < 1e-6:
            mm = 1e-6
        lm = math.log(mm)
        for ll in range(M1):
            _interp(tabs[ll], L0, dL, lm, v[ll], sl)
        if k >= k_from:
            d0 = v[0, 6] * X1[0] + v[0, 7] * X2[0] - yms[0, k]
            pred = d0
            for c in range(4):
                pred += Sn[k, c] * coef[c]
            for ll in range(1, M1):
                dl = v[ll, 6] * X1[ll] + v[ll, 7] * X2[ll] - yms[ll, k]
                pred += coef[3 + ll] * (dl - d0) / hstep
            e = r0[k] - pred
            G = max(0.0, G + 0.5 * (a * e * e / s2 - b))
            if G >= h:
                return k
        for ll in range(M1):
            y1 = v[ll, 0] * X1[ll] + v[ll, 1] * X2[ll] + v[ll, 4] * ua[k]
            y2 = v[ll, 2] * X1[ll] + v[ll, 3] * X2[ll] + v[ll, 5] * ua[k]
            X1[ll] = y1
            X2[ll] = y2
    return -1


@_kernel()
def switch_fit_q(r0, ua, yms, x0s, tabs, L0, dL, lam0, t0, n_r, k_end, n_iter, Sn, Fs, pre, hstep):
    """Gauss-Newton on ``lam`` with both nuisances profiled; returns ``(lam, Q)``."""
    q = 4 + tabs.shape[0] - 1
    lo = L0 + 1e-6
    hi = L0 + dL * (tabs.shape[1] - 1) - 1e-6
    lam = min(max(lam0, lo), hi)
    acc = np.zeros(3 + 2 * q + q * (q + 1) // 2)
    switch_eval_q(r0, ua, yms, x0s, tabs, L0, dL, lam, t0, n_r, k_end, True, Sn, hstep, acc, -1)
    Q, step = profile_q(acc, q, pre, Fs, True)
    for _ in range(n_iter):
        if step == 0.0 or not np.isfinite(step):
            break
        ok = False
        for _h in range(12):
            cand = min(max(lam + step, lo), hi)
            switch_eval_q(
                r0, ua, yms, x0s, tabs, L0, dL, cand, t0, n_r, k_end, True, Sn, hstep, acc, -1
            )
            Q2, step2 = profile_q(acc, q, pre, Fs, True)
            if Q2 <= Q:
                ok = True
                break
            step *= 0.5
        if not ok:
            break
        done = abs(cand - lam) < 1e-7 or (Q - Q2) <= 1e-10 * Q
        lam, Q, step = cand, Q2, step2
        if done:
            break
    return lam, Q


@_kernel()
def switch_scan_q(
    r0, ua, yms, xms, tabs, L0, dL, lams, t0s, n_r, k_end, Sn, Fs, r0sq_cum, t_s, hstep
):
    """Objective at each ``(t0, lam)`` (coarse start); xms (1 + m, K, 2)."""
    q = 4 + tabs.shape[0] - 1
    out = np.empty((t0s.shape[0], lams.shape[0]))
    acc = np.zeros(3 + 2 * q + q * (q + 1) // 2)
    x0s = np.empty((tabs.shape[0], 2))
    for i in range(t0s.shape[0]):
        t0 = t0s[i]
        for ll in range(tabs.shape[0]):
            x0s[ll, 0] = xms[ll, t0, 0]
            x0s[ll, 1] = xms[ll, t0, 1]
        pre = r0sq_cum[t0] - r0sq_cum[t_s]
        for j in range(lams.shape[0]):
            switch_eval_q(
                r0, ua, yms, x0s, tabs, L0, dL, lams[j], t0, n_r, k_end, False, Sn, hstep, acc, -1
            )
            out[i, j] = profile_q(acc, q, pre, Fs, False)[0]
    return out


@_kernel()
def switch_check_q(r0, ua, yms, x0s, tabs, L0, dL, lam, t0, n_r, k_from, k_end, Sn, Fs, hstep):
    q = 4 + tabs.shape[0] - 1
    acc = np.zeros(3 + 2 * q + q * (q + 1) // 2)
    switch_eval_q(
        r0, ua, yms, x0s, tabs, L0, dL, lam, t0, n_r, k_end, False, Sn, hstep, acc, k_from
    )
    return profile_q(acc, q, 0.0, Fs, False)[0]


@_kernel()
def ridge_rss(e, Sn, s, k_end, Fs):
    """``min_delta |e - S delta|^2 + delta' Fs delta`` over ``[s, k_end]``: the "no fault"
    hypothesis with the nominal model's uncertainty (``Sn`` (K, 4), prior ``Fs`` (4, 4))."""
    q = 4
    acc = np.zeros(3 + 2 * q + q * (q + 1) // 2)
    for k in range(s, k_end + 1):
        acc[0] += e[k] * e[k]
        p = 3 + 2 * q
        for a in range(q):
            acc[3 + a] += Sn[k, a] * e[k]
            for b in range(a, q):
                acc[p] += Sn[k, a] * Sn[k, b]
                p += 1
    return profile_q(acc, q, 0.0, Fs, False)[0]
