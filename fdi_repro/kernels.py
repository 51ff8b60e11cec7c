"""The compiled engine: every per-sample recursion of the scheme, once, as numba kernels.

This is the bottom of the package: it imports only numpy and numba, knows nothing of the
configuration objects, and trusts its inputs.  The modules above it (:mod:`~fdi_repro.simulation`,
:mod:`~fdi_repro.rls`, :mod:`~fdi_repro.detection`, :mod:`~fdi_repro.isolation`,
:mod:`~fdi_repro.diagnosis`, :mod:`~fdi_repro.controller`) validate their arguments, turn them
into contiguous ``float64``/``int64``/``bool`` arrays of the shapes documented here, call a
kernel and interpret its outputs.  A user never calls this module directly and never sees a
numba typing error.

Kernels are plain loops over time in the QuantEcon style: one ``@njit`` function per step of the
algorithm (``_pi_update``, ``_plant_update``, ``_rls_update``, ``_tau``, ``_window_push``,
``_alarm_update``, ``_isolate_row``) and entry points that loop over samples and, with
``prange``, over independent runs.  Each run's arithmetic is the same whatever the batch, the
number of threads or the chunking, so results are bit-for-bit independent of all three.  The
step-wise objects of the package (:class:`~fdi_repro.rls.RecursiveLeastSquares`,
:class:`~fdi_repro.detection.WindowDetector`) call the same step functions through the
``*_rows`` entry points, so the teaching interface and the whole-record engine agree exactly.

Compiled code is cached on disk (``cache=True``): next to this file when the package directory
is writable, otherwise in numba's user-wide cache or in ``NUMBA_CACHE_DIR`` (see the README).

Conventions: ``N`` runs (rows), ``K`` samples, ``nx`` plant states, ``m`` ARX parameters, ``a``
retained principal components, ``p`` influence vectors, ``L`` the sliding window, ``S`` segments
of piecewise-constant loop coefficients.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

# Array types of the kernels' arguments (C-contiguous, as the callers pass them).
FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

_Kernel = TypeVar("_Kernel", bound=Callable[..., Any])


def _kernel(parallel: bool = False) -> Callable[[_Kernel], _Kernel]:
    """``njit`` as every kernel uses it: cached on disk; ``error_model="numpy"`` (a division by
    zero gives inf/NaN like numpy instead of a per-division Python check: inputs are validated
    before they get here).

    Typed as returning the function itself: numba's dispatcher is called with the arguments of
    the Python function, so its annotations are what the type checker sees at the call sites.
    """
    return cast(
        Callable[[_Kernel], _Kernel], njit(cache=True, error_model="numpy", parallel=parallel)
    )


__all__ = [
    "LAW_BACK_CALCULATION",
    "LAW_CLAMPING",
    "LAW_NONE",
    "LAW_RELAY",
    "DEV_SAMPLE",
    "DEV_WINDOW",
    "DEV_SINCE_ONSET",
    "simulate_loop",
    "draw_noise",
    "pi_rows",
    "tau_values",
    "rls_series",
    "rls_rows",
    "online_series",
    "detector_rows",
    "scores_series",
    "t2_series",
    "centroid_series",
    "signal_t2_series",
    "alarm_series",
    "isolate_rows",
    "isolate_series",
    "cusum_kernel",
    "episodes_kernel",
    "switched_rss_kernel",
    "switched_response_kernel",
]

#: Control-law codes of :func:`simulate_loop` (controller.ANTIWINDUP_SCHEMES, then the relay).
LAW_BACK_CALCULATION, LAW_CLAMPING, LAW_NONE, LAW_RELAY = 0, 1, 2, 3
#: How the feature deviation of the isolation is formed (see :func:`isolate_series`).
DEV_SAMPLE, DEV_WINDOW, DEV_SINCE_ONSET = 0, 1, 2


# =============================================================================== loop
@_kernel()
def _pi_update(e, integ, Kp, ki, kt, u_min, u_max, law):
    """One sample of the PI law (controller.py): returns ``(u(k), I(k+1))``."""
    v = Kp * e + integ
    u = min(max(v, u_min), u_max)
    if law == LAW_BACK_CALCULATION:
        integ = integ + (ki * e + kt * (u - v))
    elif law == LAW_CLAMPING:
        winding = (v > u_max and e > 0.0) or (v < u_min and e < 0.0)
        if not winding:
            integ = integ + ki * e
    else:
        integ = integ + ki * e
    return u, integ


@_kernel()
def _plant_update(x, Ad, Bd, ua, out):
    """``out = Ad x + Bd ua`` (exact ZOH step), summed in column order."""
    nx = x.shape[0]
    for a in range(nx):
        acc = 0.0
        for b in range(nx):
            acc += Ad[a, b] * x[b]
        out[a] = acc + Bd[a] * ua


@_kernel(parallel=True)
def simulate_loop(
    r: FloatArray,
    v: FloatArray,
    x0: FloatArray,
    u0: FloatArray,
    seg_k: IntArray,
    Ad: FloatArray,
    Bd: FloatArray,
    C: FloatArray,
    Ks: FloatArray,
    Kp: FloatArray,
    ki: FloatArray,
    kt: FloatArray,
    law: int,
    u_min: float,
    u_max: float,
    relay_h: float,
    relay_eps: float,
    delay: int,
    y_out: FloatArray,
    u_out: FloatArray,
    x_out: FloatArray,
) -> None:
    """Hybrid closed loop of paper Fig. 1 for ``N`` runs (simulation.py).

    Per sample ``k``: ``y = Ks (C x) + v``; ``u = law(r - y)``; the motor sees ``u(k - d)``
    over the next period (ring buffer of ``d + 1`` outputs, filled with ``u0`` at start).

    Parameters
    ----------
    r, v : (N, K) reference with dither, sensor noise.
    x0 : (N, nx) initial state.  u0 : (N,) initial controller output (integrator, buffer,
        relay bias).
    seg_k : (N, S) int64, first sample of each coefficient segment (row-wise ascending,
        ``seg_k[:, 0] = 0``, padding entries ``>= K``).
    Ad : (N, S, nx, nx); Bd, C : (N, S, nx); Ks, Kp, ki, kt : (N, S).
    law : int, a ``LAW_*`` code.  relay_h, relay_eps : relay amplitude and hysteresis.
    delay : int, loop delay ``d`` [samples].
    y_out, u_out : (N, K) and x_out : (N, K, nx), written.
    """
    N, K = r.shape
    nx = x0.shape[1]
    S = seg_k.shape[1]
    nb = delay + 1
    for i in prange(N):
        buf = np.empty(nb)
        buf[:] = u0[i]
        x = x0[i].copy()
        xn = np.empty(nx)
        integ = u0[i]
        s = 1.0
        j = 0
        A = Ad[i, 0]
        Bv = Bd[i, 0]
        Cv = C[i, 0]
        ks, kp, kI, kT = Ks[i, 0], Kp[i, 0], ki[i, 0], kt[i, 0]
        nxt = seg_k[i, 1] if S > 1 else K + 1
        w = 0  # ring slot of u(k); the oldest, u(k - d), is the next one
        for k in range(K):
            if k >= nxt:
                j += 1
                A = Ad[i, j]
                Bv = Bd[i, j]
                Cv = C[i, j]
                ks, kp, kI, kT = Ks[i, j], Kp[i, j], ki[i, j], kt[i, j]
                nxt = seg_k[i, j + 1] if j + 1 < S else K + 1
            cx = 0.0
            for a in range(nx):
                x_out[i, k, a] = x[a]
                cx += Cv[a] * x[a]
            y = ks * cx + v[i, k]
            e = r[i, k] - y
            if law == LAW_RELAY:
                if e > relay_eps:
                    s = 1.0
                elif e < -relay_eps:
                    s = -1.0
                u = min(max(u0[i] + relay_h * s, u_min), u_max)
            else:
                u, integ = _pi_update(e, integ, kp, kI, kT, u_min, u_max, law)
            buf[w] = u
            w = w + 1 if w + 1 < nb else 0
            ua = buf[w]
            _plant_update(x, A, Bv, ua, xn)
            for a in range(nx):
                x[a] = xn[a]
            y_out[i, k] = y
            u_out[i, k] = u


@_kernel()
def draw_noise(
    gen: np.random.Generator,
    r0: float,
    sd_r: float,
    sd_v: float,
    r_out: FloatArray,
    v_out: FloatArray,
) -> None:
    """Dither then sensor noise of one run from its generator: ``r = r0 + sd_r z1``,
    ``v = sd_v z2`` with ``z1, z2`` the generator's next ``2 K`` standard normals (the same
    stream and values as ``gen.standard_normal(K)`` twice in numpy)."""
    K: int = r_out.shape[0]
    z = gen.standard_normal(K)
    for k in range(K):
        r_out[k] = r0 + sd_r * z[k]
    z = gen.standard_normal(K)
    for k in range(K):
        v_out[k] = sd_v * z[k]


@_kernel()
def pi_rows(
    e: FloatArray,
    integ: FloatArray,
    Kp: FloatArray,
    ki: FloatArray,
    kt: FloatArray,
    u_min: float,
    u_max: float,
    law: int,
    u_out: FloatArray,
) -> None:
    """One PI sample for ``N`` rows (controller.pi_step); ``integ`` updated in place."""
    for i in range(e.shape[0]):
        u_out[i], integ[i] = _pi_update(e[i], integ[i], Kp[i], ki[i], kt[i], u_min, u_max, law)


# =============================================================================== RLS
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


# =============================================================================== detection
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
    ``L``) and is returned updated.  The ring starts filled with zeros, so the mean is that of
    the last ``L`` pushes once ``L`` have been made.  Callers fill the ring in slot order
    0, 1, ..., L - 1, 0, ...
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
    pushes: IntArray,
    armed: BoolArray,
    below: IntArray,
    cd_out: FloatArray,
    fd_out: BoolArray,
    onset_out: BoolArray,
) -> None:
    """One step of the sliding-window detector for ``N`` rows (detection.WindowDetector).

    ring : (N, L, a) scores and sums (N, a) their running sums (:func:`_window_step`); pos,
    count, pushes, below : (N,) int64; armed : (N,) bool; updated in place for active rows
    (inactive rows are frozen and output 0 / False).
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
        pushes[i] = _window_step(ring[i], sums[i], pos[i], pushes[i], s, c)
        pos[i] = pos[i] + 1 if pos[i] + 1 < L else 0
        count[i] = min(count[i] + 1, L)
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


@_kernel(parallel=True)
def online_series(
    y: FloatArray,
    r: FloatArray,
    na: int,
    nb: int,
    nk: int,
    start: int,
    arm_runs: IntArray,
    keep_from: int,
    p0: float,
    const_lam: float,
    Ts: float,
    tau_s: float,
    tau_n: float,
    tau_f: float,
    beta: float,
    startup_steps: int,
    recover_steps: int,
    release_steps: int,
    trace_max: float,
    mean: FloatArray,
    inv_scale: FloatArray,
    P: FloatArray,
    inv_eig: FloatArray,
    L: int,
    rearm: int,
    limits: FloatArray,
    q_limits: FloatArray,
    q_on: BoolArray,
    feedback: BoolArray,
    trace: IntArray,
    theta_out: FloatArray,
    scores_out: FloatArray,
    cd_out: FloatArray,
    q_out: FloatArray,
    tau_out: FloatArray,
    fd_out: BoolArray,
    onset_out: BoolArray,
) -> None:
    """The on-line loop of the scheme (diagnosis.online_arx) for ``G * N`` rows.

    Row ``g * N + i`` is run ``i`` of ``y, r`` (N, K) with limits ``limits[g]``,
    ``q_limits[g]``, Q computed when ``q_on[g]`` and detection onsets fed back to the RLS when
    ``feedback[g]``.  Per sample ``k >= start``: ARX(na, nb, nk) regressor from ``y`` and ``r``
    (eq. (1)), VFF-RLS step (II.C), and from ``arm_runs[i]`` (the arming sample of run ``i``)
    on the window detector (II.D): centroid
    T^2 ``cd`` (and Q) of the last ``L`` samples, alarm ``fd = cd > limit or Q > q_limit``,
    latched onsets.  An onset at ``k`` sets ``k_f = k + 1``.  With ``release_steps >= 0`` the
    estimator returns to the nominal law once the alarm has been off for ``release_steps``
    consecutive samples after an onset (a detection the data did not confirm).

    Outputs (every entry written): fd_out, onset_out (G N, K) bool; theta_out
    (G N, K - keep_from, m); scores_out (G N or 0, K - keep_from, a), the eq. (6) scores of
    ``theta`` when it has rows.  ``cd_out``, ``q_out``, ``tau_out`` (T N, K) hold the traced
    groups only: group ``g`` with ``trace[g] = j >= 0`` writes rows ``j N + i`` (0 where the
    statistic is not defined or not computed).
    """
    N, K = y.shape
    m = na + nb
    a = P.shape[1]
    G = limits.shape[0]
    want_scores = scores_out.shape[0] > 0
    tab = _law_table(K, const_lam, Ts, tau_s, tau_n, tau_f, beta, startup_steps, recover_steps)
    for row in prange(G * N):
        gi = row // N
        i = row - gi * N
        arm = arm_runs[i]
        lim = limits[gi]
        qlim = q_limits[gi]
        use_q = q_on[gi]
        fb = feedback[gi]
        tr = trace[gi] * N + i if trace[gi] >= 0 else -1
        theta = np.zeros(m)
        Pm = np.zeros((m, m))
        for b in range(m):
            Pm[b, b] = p0
        g = np.empty(m)
        phi = np.empty(m)
        x = np.empty(m)
        s = np.empty(a)
        c = np.empty(a)
        xb = np.empty(m)
        tmp = np.empty(a)
        sring = np.zeros((L, a))
        ssum = np.zeros(a)
        xring = np.zeros((L, m))
        xsum = np.zeros(m)
        pushes = 0
        slot = 0
        kf = -1
        armed = True
        below = 0
        clear = 0
        if want_scores:
            _standardize_project(theta, mean, inv_scale, P, x, s)
        for k in range(K):
            ph = _phase(k, kf, startup_steps, recover_steps)
            tau = tab[ph, 2]
            if k >= start:
                for b in range(na):
                    phi[b] = -y[i, k - 1 - b]
                for b in range(nb):
                    phi[na + b] = r[i, k - nk - b]
                _rls_update(theta, Pm, phi, y[i, k], tab[ph, 0], tab[ph, 1], trace_max, g)
                if k >= arm or (want_scores and k >= keep_from):
                    _standardize_project(theta, mean, inv_scale, P, x, s)
            if k >= keep_from:
                theta_out[row, k - keep_from] = theta
                if want_scores:
                    scores_out[row, k - keep_from] = s
            cd = 0.0
            q = 0.0
            exceed = False
            o = False
            if k >= arm:
                if use_q:
                    _window_step(xring, xsum, slot, pushes, x, xb)
                pushes = _window_step(sring, ssum, slot, pushes, s, c)
                slot = slot + 1 if slot + 1 < L else 0
                full = pushes >= L
                if full:
                    cd = _t2(c, inv_eig)
                    exceed = cd > lim
                    if use_q:
                        q = _spe(xb, P, tmp)
                        exceed = exceed or q > qlim
                o, armed, below = _alarm_update(exceed, full, armed, below, rearm)
                if o:
                    if fb:
                        kf = k + 1
                        clear = 0
                elif release_steps >= 0 and kf >= 0:
                    clear = 0 if exceed else clear + 1
                    if clear >= release_steps:
                        kf = -1
            fd_out[row, k] = exceed
            onset_out[row, k] = o
            if tr >= 0:
                cd_out[tr, k] = cd
                q_out[tr, k] = q
                tau_out[tr, k] = tau


# =============================================================================== isolation
#: |d|^2 within (_TINY, _HUGE) normalises without scaling (no underflow or overflow of the sum).
_TINY = 1e-280
_HUGE = 1e280


@_kernel()
def _isolate_row(d, unit, norms, weight, active, u, an_out, fm_out, angles=True):
    """Angles, eq. (12) magnitudes and the single-fault decision for one deviation ``d`` (m,).

    an_out (p,): direct angles [deg] between ``d`` and each unit column of ``unit`` (m, p):
    ``arccos`` of the cosine, or Kahan's ``2 atan2(|u - w|, |u + w|)`` where ``|cos| > 0.999``
    (``arccos`` loses digits there); 90 for ``d = 0``.  fm_out (p,): ``Omega_j^T d /
    |Omega_j|^2`` from the unit projection.  The decision is the largest ``weight_j |Omega_hat_j^T
    d|`` (``weight = 1``: eq. (14), the same decision as the minimum direct/indirect angle;
    ties to the lowest column; sign +1 for a non-negative projection).  Returns ``(index, sign,
    angle, magnitude)``, or ``(-1, 0, 90, 0)`` when not ``active`` or ``d = 0``.  ``u`` (m,) is
    scratch space.  ``angles=False`` skips the trigonometry (``an_out`` and the returned angle
    are NaN): the decision and the magnitudes only.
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
                    u[b] = d[b] * inv_n
                    dm += (u[b] - unit[b, j]) ** 2
                    dp += (u[b] + unit[b, j]) ** 2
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
    """:func:`_isolate_row` for ``B`` rows of ``D`` (B, m) (the functions of isolation.py),
    in blocks of rows (one scratch vector per block, not per row)."""
    B, m = D.shape
    nblk = (B + 1023) // 1024
    for blk in prange(nblk):
        u = np.empty(m)
        for i in range(blk * 1024, min(B, (blk + 1) * 1024)):
            idx, sg, ang, mag = _isolate_row(
                D[i], unit, norms, weight, active[i], u, an_out[i], fm_out[i], angles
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
        u = np.empty(m2)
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
                    u,
                    an_out[i, k - record_from],
                    fm_out[i, k - record_from],
                    True,
                )
            else:
                idx, sg, ang, mag = _isolate_row(
                    d, unit, norms, weight, active[i, k], u, an_tmp, fm_tmp, False
                )
            fi_out[i, k] = sg * (idx + 1) if idx >= 0 else 0


# =============================================================================== sequential tests
# The recursions of the structured diagnosis (fdi_repro.sequential, signatures, structured):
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
