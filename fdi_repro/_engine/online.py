"""The on-line loop of the paper's scheme (III.C) as one kernel: per sample, VFF-RLS
(:mod:`~fdi_repro._engine.rls`), the sliding-window detector (:mod:`~fdi_repro._engine.window`)
and the detection onset fed back to the RLS (``k_f``), for stacked rows of runs and limits
(behind :func:`fdi_repro.schemes.paper.online.online_arx`).

Callers go through :func:`run_online`, which takes the kernel's 41 arguments as four named
groups (the ARX order and arming, :class:`Law`, :class:`Detector`, :class:`Outputs`) and fills
the groups a caller does not use (:func:`detector_off`, :func:`estimates_only`): the kernel's
flat positional signature is what numba compiles, and no caller spells it out.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import prange

from .jit import BoolArray, FloatArray, IntArray, _kernel
from .rls import _law_table, _phase, _rls_update
from .window import _alarm_update, _spe, _standardize_project, _t2, _window_step

__all__ = [
    "online_series",
    "run_online",
    "Law",
    "Detector",
    "Outputs",
    "detector_off",
    "estimates_only",
]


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


class Law(NamedTuple):
    """The estimator's law, shared by every row: the initial covariance ``p0``, the forgetting
    schedule in samples (:meth:`fdi_repro.ident.rls.ForgettingSchedule.kernel_args`, with
    ``const_lam > 0`` for a constant ``lambda``), the release of the fault law
    (``release_steps``; -1: never) and the wind-up guard ``trace_max``."""

    p0: float
    const_lam: float
    Ts: float
    tau_s: float
    tau_n: float
    tau_f: float
    beta: float
    startup_steps: int
    recover_steps: int
    release_steps: int
    trace_max: float


class Detector(NamedTuple):
    """The window detector of ``G`` stacked limit groups: PCA standardisation and projection
    (``mean``, ``inv_scale`` (m,), ``loadings`` (m, a), ``inv_eig`` (a,)), window length and
    re-arming [samples], and per group (G,) the T² and Q limits, whether Q is computed,
    whether onsets feed back to the RLS, and the row of the traced statistics (-1: none)."""

    mean: FloatArray
    inv_scale: FloatArray
    loadings: FloatArray
    inv_eig: FloatArray
    window: int
    rearm: int
    limits: FloatArray
    q_limits: FloatArray
    q_on: BoolArray
    feedback: BoolArray
    trace: IntArray


class Outputs(NamedTuple):
    """The kernel's output arrays, written in place: ``theta`` (G N, K - keep_from, m),
    ``scores`` (G N or 0, K - keep_from, a), the traced ``cd``, ``q``, ``tau`` (T N, K) and
    ``fd``, ``onset`` (G N, K)."""

    theta: FloatArray
    scores: FloatArray
    cd: FloatArray
    q: FloatArray
    tau: FloatArray
    fd: BoolArray
    onset: BoolArray


def detector_off(m: int, window: int, rearm: int) -> Detector:
    """A detector that never alarms (one group, infinite limits, no feedback, nothing
    traced): the loop then runs the RLS's start-up and nominal law only."""
    return Detector(
        np.zeros(m),
        np.ones(m),
        np.eye(m, 1),
        np.ones(1),
        window,
        rearm,
        np.array([np.inf]),
        np.array([np.inf]),
        np.zeros(1, np.bool_),
        np.zeros(1, np.bool_),
        np.array([-1], np.int64),
    )


def estimates_only(N: int, K: int, keep_from: int, m: int) -> Outputs:
    """Outputs of ``N`` runs with nothing traced and no scores: only ``theta`` (and the
    unused alarm arrays) allocated."""
    none = np.zeros((0, K))
    return Outputs(
        np.empty((N, K - keep_from, m)),
        np.zeros((0, 0, 1)),
        none,
        none.copy(),
        none.copy(),
        np.empty((N, K), dtype=np.bool_),
        np.empty((N, K), dtype=np.bool_),
    )


def run_online(
    y: FloatArray,
    r: FloatArray,
    orders: tuple[int, int, int, int],
    arm_runs: IntArray,
    keep_from: int,
    law: Law,
    detector: Detector,
    out: Outputs,
) -> None:
    """:func:`online_series` with its arguments in named groups: ``orders`` is the ARX
    ``(na, nb, nk, start)``, ``arm_runs`` (N,) the arming sample of each run, the estimates
    kept from sample ``keep_from`` on."""
    na, nb, nk, start = orders
    online_series(y, r, na, nb, nk, start, arm_runs, keep_from, *law, *detector, *out)
