"""Kernels of VFF-RLS (paper II.C, :mod:`fdi_repro.ident.rls`): the forgetting schedule's
phases and laws (memory horizon ``tau(k)``, ``lambda(k)``, tabulated per phase), the RLS update,
and its whole-record (:func:`rls_series`) and step-wise (:func:`rls_rows`) entry points.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from .jit import BoolArray, FloatArray, IntArray, _kernel

__all__ = ["tau_values", "rls_series", "rls_rows", "PHASE_STARTUP", "PHASE_NOMINAL"]


@_kernel()
def _tau(k, kf, Ts, tau_s, tau_n, tau_f, beta, startup_steps, recover_steps):
    """Memory horizon ``tau(k)`` [samples] of the paper's schedule (rls.ForgettingSchedule).

    ``kf < 0``: no detection in force.  ``recover_steps < 0``: never return to ``tau_n``.
    """
    j = _phase(k, kf, startup_steps, recover_steps)
    if j >= 0:
        eta = math.exp(-j * Ts / beta)
        return (tau_f * eta + tau_s * (1.0 - eta)) / Ts
    return tau_s / Ts if j == PHASE_STARTUP else tau_n / Ts


#: Phases of the schedule other than "``j >= 0`` samples after the detection in force".
PHASE_STARTUP = -1
PHASE_NOMINAL = -2


@_kernel()
def _phase(k, kf, startup_steps, recover_steps):
    """Which law of the schedule acts at sample ``k``: ``k - kf >= 0`` while the detection at
    ``kf`` is in force, else :data:`PHASE_STARTUP` or :data:`PHASE_NOMINAL`.  The laws depend
    on ``k`` through the phase only, so the kernels tabulate them (:func:`_law_table`)."""
    if kf >= 0 and k >= kf and (recover_steps < 0 or k - kf < recover_steps):
        return k - kf
    return PHASE_STARTUP if k < startup_steps else PHASE_NOMINAL


@_kernel()
def tau_values(
    k: IntArray,
    kf: IntArray,
    Ts: float,
    tau_s: float,
    tau_n: float,
    tau_f: float,
    beta: float,
    startup_steps: int,
    recover_steps: int,
    out: FloatArray,
) -> None:
    """:func:`_tau` over flat int64 arrays ``k`` and ``kf`` (same length), into ``out``."""
    for i in range(k.shape[0]):
        out[i] = _tau(k[i], kf[i], Ts, tau_s, tau_n, tau_f, beta, startup_steps, recover_steps)


@_kernel()
def _rls_update(theta, P, phi, y, lam, inv_lam, trace_max, g):
    """One RLS step in place (rls.py module docstring); returns ``(lambda used, guarded)``.

    ``g = P phi``, ``den = lambda + phi^T g``, ``theta += g (y - phi^T theta) / den`` and
    ``P = (P - g g^T / den) / lambda`` (``inv_lam = 1 / lambda`` given, so the only division
    on the recursion's critical path is ``1 / den``); ``(g_a g_b) / den`` is symmetric in
    ``a, b``, so a symmetric ``P`` stays exactly symmetric.  ``lambda`` is replaced by 1 while
    ``trace(P) > trace_max`` (wind-up guard).
    """
    m = theta.shape[0]
    tr = 0.0
    for a in range(m):
        tr += P[a, a]
    guarded = tr > trace_max
    if guarded:
        lam = 1.0
        inv_lam = 1.0
    for a in range(m):
        acc = 0.0
        for b in range(m):
            acc += P[a, b] * phi[b]
        g[a] = acc
    pg = 0.0
    pt = 0.0
    for a in range(m):
        pg += phi[a] * g[a]
        pt += phi[a] * theta[a]
    inv_den = 1.0 / (lam + pg)
    gain = (y - pt) * inv_den
    for a in range(m):
        theta[a] += g[a] * gain
    for a in range(m):
        for b in range(m):
            P[a, b] = (P[a, b] - g[a] * g[b] * inv_den) * inv_lam
    return lam, guarded


@_kernel()
def _lambda(k, kf, const_lam, Ts, tau_s, tau_n, tau_f, beta, startup_steps, recover_steps):
    """``(lambda(k), 1 / lambda(k), tau(k))``: the schedule, or a constant ``lambda`` when
    ``const_lam > 0`` (``tau = 1 / (1 - lambda)``)."""
    if const_lam > 0.0:
        tau = 1.0 / (1.0 - const_lam) if const_lam < 1.0 else np.inf
        return const_lam, 1.0 / const_lam, tau
    tau = _tau(k, kf, Ts, tau_s, tau_n, tau_f, beta, startup_steps, recover_steps)
    lam = 1.0 - 1.0 / tau
    return lam, 1.0 / lam, tau


@_kernel()
def _law_table(K, const_lam, Ts, tau_s, tau_n, tau_f, beta, startup_steps, recover_steps):
    """``(lambda, 1 / lambda, tau)`` of every phase of a ``K``-sample record, shape (K + 2, 3):
    row ``j`` the law ``j`` samples after a detection, rows -1 and -2 (:data:`PHASE_STARTUP`,
    :data:`PHASE_NOMINAL`) the start-up and nominal laws; row ``_phase(k, kf, ...)`` holds the
    very values of ``_lambda(k, kf, ...)``, so the recursions divide and call ``exp`` once per
    phase instead of once per sample."""
    tab = np.empty((K + 2, 3))
    for j in range(K):
        tab[j, 0], tab[j, 1], tab[j, 2] = _lambda(
            j, 0, const_lam, Ts, tau_s, tau_n, tau_f, beta, startup_steps, recover_steps
        )
    for ph, k in ((PHASE_STARTUP, 0), (PHASE_NOMINAL, startup_steps)):
        tab[ph, 0], tab[ph, 1], tab[ph, 2] = _lambda(
            k, -1, const_lam, Ts, tau_s, tau_n, tau_f, beta, startup_steps, recover_steps
        )
    return tab


@_kernel(parallel=True)
def rls_series(
    Phi: FloatArray,
    y: FloatArray,
    theta0: FloatArray,
    p0: float,
    start: int,
    det: BoolArray,
    const_lam: float,
    Ts: float,
    tau_s: float,
    tau_n: float,
    tau_f: float,
    beta: float,
    startup_steps: int,
    recover_steps: int,
    trace_max: float,
    theta_out: FloatArray,
    lam_out: FloatArray,
    tau_out: FloatArray,
    guarded_out: BoolArray,
    P_out: FloatArray,
) -> None:
    """Whole-record RLS for ``N`` runs (rls.rls).

    Phi : (N, K, m); y : (N, K); theta0 : (N, m); det : (N, K) bool, True at every ``k_f``
    (the post-fault law acts from that sample on).  Outputs theta_out (N, K, m) (rows before
    ``start`` hold ``theta0``), lam_out, tau_out (N, K) (1 and the initial horizon before
    ``start``), guarded_out (N, K) bool, P_out (N, m, m) final covariance.
    """
    N, K, m = Phi.shape
    tab = _law_table(K, const_lam, Ts, tau_s, tau_n, tau_f, beta, startup_steps, recover_steps)
    for i in prange(N):
        theta = theta0[i].copy()
        P = np.zeros((m, m))
        for a in range(m):
            P[a, a] = p0
        g = np.empty(m)
        kf = -1
        for k in range(start):
            theta_out[i, k] = theta
            lam_out[i, k] = 1.0
            tau_out[i, k] = tab[_phase(k, kf, startup_steps, recover_steps), 2]
        for k in range(start, K):
            if det[i, k]:
                kf = k
            ph = _phase(k, kf, startup_steps, recover_steps)
            used, guarded = _rls_update(
                theta, P, Phi[i, k], y[i, k], tab[ph, 0], tab[ph, 1], trace_max, g
            )
            theta_out[i, k] = theta
            lam_out[i, k] = used
            tau_out[i, k] = tab[ph, 2]
            guarded_out[i, k] = guarded
        P_out[i] = P


@_kernel()
def rls_rows(
    theta: FloatArray,
    P: FloatArray,
    Phi: FloatArray,
    y: FloatArray,
    lam: FloatArray,
    trace_max: float,
    lam_out: FloatArray,
    guarded_out: BoolArray,
) -> None:
    """One RLS step for ``N`` rows in place (the step-wise RecursiveLeastSquares)."""
    m = theta.shape[1]
    g = np.empty(m)
    for i in range(theta.shape[0]):
        lam_out[i], guarded_out[i] = _rls_update(
            theta[i], P[i], Phi[i], y[i], lam[i], 1.0 / lam[i], trace_max, g
        )
