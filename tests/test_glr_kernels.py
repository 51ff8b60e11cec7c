"""Tests of the GLR scheme's kernels (fdi_repro._engine.linsolve, selfnorm, switchfit, oefit)
against independent oracles: numpy solves and least squares, scipy's optimisers, pure-python
recursions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import least_squares, minimize_scalar

from fdi_repro._engine.linsolve import _interp, _solve
from fdi_repro._engine.oefit import oe_family_fit, oe_generic_fit
from fdi_repro._engine.selfnorm import lin_monitor, monitor_kernel
from fdi_repro._engine.switchfit import (
    hyp_monitor_q,
    nominal_states,
    ridge_rss,
    switch_fit_q,
    switch_nuisance_q,
)

RNG = np.random.default_rng(18)


def test_solve_and_interp_against_numpy():
    A = RNG.normal(size=(6, 6))
    M = A @ A.T + 6 * np.eye(6)
    b = RNG.normal(size=6)
    np.testing.assert_allclose(_solve(M, b, 6), np.linalg.solve(M, b), rtol=1e-12)
    assert np.isnan(_solve(-np.eye(3), np.ones(3), 3)).all()  # not positive definite
    tab = RNG.normal(size=(11, 3))
    v, sl = np.empty(3), np.empty(3)
    _interp(tab, -1.0, 0.2, -0.1, v, sl)  # x = 4.5: halfway between rows 4 and 5
    np.testing.assert_allclose(v, 0.5 * (tab[4] + tab[5]), rtol=1e-12)
    np.testing.assert_allclose(sl, (tab[5] - tab[4]) / 0.2, rtol=1e-12)


# ----------------------------------------------------------------------------- OE fits
def _oe_out(th, u, s, k_end, c1, c2, nk):
    f1, f2, b0, b1 = th
    p1, p2, out = c1, c2, []
    for k in range(s, k_end + 1):
        yk = -f1 * p1 - f2 * p2 + b0 * u[k - nk] + b1 * u[k - nk - 1]
        out.append(yk)
        p1, p2 = yk, p1
    return np.array(out)


def test_generic_oe_fit_reaches_scipys_least_squares():
    nk, s, k_end = 6, 40, 400
    u = 0.5 + 0.05 * RNG.normal(size=k_end + 1)
    th_true = np.array([-1.5, 0.6, 0.04, 0.03])
    y = np.zeros(k_end + 1)
    y[s:] = _oe_out(th_true, u, s, k_end, 1.2, 1.1, nk) + 1e-3 * RNG.normal(size=k_end - s + 1)
    y[s - 2 : s] = [1.1, 1.2]
    th0 = th_true + np.array([0.02, -0.02, 0.005, -0.005])
    th, rss = oe_generic_fit(y, u, s, k_end, th0, nk, 20)

    def res(p):
        return y[s : k_end + 1] - _oe_out(p[:4], u, s, k_end, p[4], p[5], nk)

    ref = least_squares(res, np.r_[th0, y[s - 1], y[s - 2]], xtol=1e-14, ftol=1e-14, gtol=1e-14)
    assert rss <= 2 * ref.cost * (1 + 1e-6)  # cost = rss / 2
    np.testing.assert_allclose(th, ref.x[:4], rtol=1e-4, atol=1e-6)


def test_family_oe_fit_recovers_the_multiplier_of_its_table():
    nk, s, k_end = 6, 40, 500
    th0 = np.array([-1.5, 0.6, 0.04, 0.03])
    L0, dL, G = math.log(0.5), 0.01, 140
    lms = L0 + dL * np.arange(G)
    tabo = np.stack([th0 * np.array([1.0, 1.0, math.exp(lm), math.exp(lm)]) for lm in lms])
    tabo[:, :2] = th0[:2]  # the family moves the gain only
    lam_true = math.log(1.3)
    u = 0.5 + 0.05 * RNG.normal(size=k_end + 1)
    th_f = th0 * np.array([1.0, 1.0, 1.3, 1.3])
    y = np.zeros(k_end + 1)
    y[s:] = _oe_out(th_f, u, s, k_end, 0.8, 0.8, nk) + 1e-4 * RNG.normal(size=k_end - s + 1)
    y[s - 2 : s] = 0.8
    Fs = 1e6 * np.eye(4)  # the nominal model's error held near zero
    lam, obj = oe_family_fit(y, u, s, k_end, th0, tabo, L0, dL, 0.0, nk, 30, Fs, False)
    assert abs(lam - lam_true) < 2e-3
    _, obj0 = oe_family_fit(y, u, s, k_end, th0, tabo, L0, dL, 0.0, nk, 30, Fs, True)
    assert obj < 0.01 * obj0  # lam held at 0 (no change) explains far less


# ----------------------------------------------------------------------------- switched fits
def _model(k):
    """A stable 2-state row [A (4), B (2), C (2)] whose input gain is ``k``."""
    return np.array([0.9, 0.05, -0.1, 0.7, 0.05 * k, 0.1 * k, 1.0, 0.5])


def _switch_problem():
    L0, dL, G = math.log(0.3), 0.005, 500
    tab = np.stack([_model(math.exp(L0 + g * dL)) for g in range(G)])
    row = _model(1.0)
    K, t0 = 400, 150
    u = 0.4 + 0.05 * RNG.normal(size=K)
    Ad, Bd, C = row[:4].reshape(2, 2).copy(), row[4:6].copy(), row[6:8].copy()
    ua, xm, ym = np.empty(K), np.empty((K, 2)), np.empty(K)
    nominal_states(u, 0, Ad, Bd, C, 0.4, ua, xm, ym)
    return L0, dL, tab, u, ua, xm, ym, K, t0


def _switched_delta(tab, L0, dL, lam, t0, ua, xm, ym, K):
    """Pure-python switched response: the state carried over, the model at exp(lam) after t0."""
    v, sl = np.empty(8), np.empty(8)
    _interp(tab, L0, dL, lam, v, sl)
    A, B, C = v[:4].reshape(2, 2), v[4:6], v[6:8]
    x = xm[t0].copy()
    out = np.zeros(K)
    for k in range(t0, K):
        out[k] = C @ x - ym[k]
        x = A @ x + B * ua[k]
    return out


def test_nominal_states_against_a_python_loop():
    _, _, _, u, ua, xm, ym, K, _ = _switch_problem()
    row = _model(1.0)
    A, B, C = row[:4].reshape(2, 2), row[4:6], row[6:8]
    x = np.linalg.solve(np.eye(2) - A, B) * 0.4
    for k in range(K):
        np.testing.assert_allclose(xm[k], x, rtol=1e-12)
        assert ym[k] == pytest.approx(C @ x, rel=1e-12)
        x = A @ x + B * u[k]


def test_ridge_rss_against_augmented_least_squares():
    K = 300
    e = RNG.normal(size=K)
    Sn = np.ascontiguousarray(RNG.normal(size=(K, 4)))
    Fs = np.diag([2.0, 5.0, 1.0, 0.5])
    s, k_end = 20, 250
    X = np.vstack([Sn[s : k_end + 1], np.linalg.cholesky(Fs).T])
    t = np.r_[e[s : k_end + 1], np.zeros(4)]
    d, *_ = np.linalg.lstsq(X, t, rcond=None)
    ref = float(np.sum((t - X @ d) ** 2))
    assert ridge_rss(e, Sn, s, k_end, Fs) == pytest.approx(ref, rel=1e-10)


def test_switch_fit_finds_scipys_minimum_of_the_profiled_objective():
    L0, dL, tab, u, ua, xm, ym, K, t0 = _switch_problem()
    lam_true = math.log(1.6)
    r0 = _switched_delta(tab, L0, dL, lam_true, t0, ua, xm, ym, K) + 1e-3 * RNG.normal(size=K)
    Sn = np.ascontiguousarray(1e-3 * RNG.normal(size=(K, 4)))
    Fs = np.eye(4)
    tabs = np.ascontiguousarray(tab[None])
    yms = np.ascontiguousarray(ym[None])
    x0s = np.ascontiguousarray(xm[t0][None])

    def profiled(lam):  # numpy oracle: the nuisance by augmented least squares
        e = (r0 - _switched_delta(tab, L0, dL, lam, t0, ua, xm, ym, K))[t0:]
        X = np.vstack([Sn[t0:], np.eye(4)])
        t = np.r_[e, np.zeros(4)]
        d, *_ = np.linalg.lstsq(X, t, rcond=None)
        return float(np.sum((t - X @ d) ** 2))

    lam, Q = switch_fit_q(r0, ua, yms, x0s, tabs, L0, dL, 0.0, t0, 1.0, K - 1, 20, Sn, Fs, 0.0, 0.5)
    ref = minimize_scalar(
        profiled, bounds=(math.log(0.5), math.log(2.5)), method="bounded", options={"xatol": 1e-10}
    )
    assert Q == pytest.approx(profiled(lam), rel=1e-9)  # the kernel's objective is the oracle's
    assert Q <= ref.fun * (1 + 1e-6)
    assert abs(lam - lam_true) < 0.01
    # the profiled nuisance solves the same ridge problem
    coef = switch_nuisance_q(r0, ua, yms, x0s, tabs, L0, dL, lam, t0, 1.0, K - 1, Sn, Fs, 0.5)
    e = (r0 - _switched_delta(tab, L0, dL, lam, t0, ua, xm, ym, K))[t0:]
    np.testing.assert_allclose(
        coef, np.linalg.solve(Sn[t0:].T @ Sn[t0:] + Fs, Sn[t0:].T @ e), rtol=1e-8
    )


def _cusum_first(e, s2, rho, h, start):
    """Pure-python variance CUSUM: first sample at which it reaches h, or -1."""
    a, b, G = 1.0 - 1.0 / rho, math.log(rho), 0.0
    for k in range(start, len(e)):
        G = max(0.0, G + 0.5 * (a * e[k] ** 2 / s2 - b))
        if G >= h:
            return k
    return -1


def test_the_hypothesis_monitors_against_a_python_cusum():
    L0, dL, tab, u, ua, xm, ym, K, t0 = _switch_problem()
    lam = math.log(1.4)
    delta = _switched_delta(tab, L0, dL, lam, t0, ua, xm, ym, K)
    r0 = delta + 1e-3 * RNG.normal(size=K)
    r0[300:] += 6e-3  # the hypothesis stops explaining the data at 300
    Sn = np.zeros((K, 4))
    coef = np.zeros(4)
    args = (r0, ua, ym[None].copy(), xm[t0][None].copy(), tab[None].copy(), L0, dL, lam, t0, 1.0)
    k = hyp_monitor_q(*args, 200, K - 1, Sn, coef, 0.5, 1e-6, 9.0, math.log(1e4))
    ref = _cusum_first(r0 - delta, 1e-6, 9.0, math.log(1e4), 200)
    assert k == ref and 300 <= k < 330
    # the controller channel's: residual eps - X coef
    X = np.ascontiguousarray(RNG.normal(size=(K, 1)))
    eps = 0.3 * X[:, 0] + 1e-3 * RNG.normal(size=K)
    eps[250:] += 5e-3
    valid = np.ones(K, dtype=bool)
    kc = lin_monitor(eps, X, np.array([0.3]), valid, 100, K - 1, 1e-6, 9.0, math.log(1e4))
    assert kc == _cusum_first(eps - 0.3 * X[:, 0], 1e-6, 9.0, math.log(1e4), 100)
    assert lin_monitor(eps, X, np.array([0.3]), valid, 100, 240, 1e-6, 9.0, 10.0) == -1


def _monitor_oracle(
    rp, rc, vc, arm, s2p0, s2c0, floor, lam_s, n_init, clip2, kappa, rho, h, cap, n_off, off, vm
):
    """Pure-python self-normalised detection (the recursion of monitor_kernel, written out)."""
    K = len(rp)
    s2p, s2c, npp, ncc, gp, gc, on, zeros = s2p0, s2c0, 0.0, 0.0, 0.0, 0.0, False, 0
    a, b = 1.0 - 1.0 / rho, math.log(rho)
    fd, onset, G = np.zeros(K, bool), np.zeros(K, bool), np.zeros((K, 2))
    for k in range(K):
        up = s2p * (1 + kappa * math.sqrt(2 / max(npp, 2))) + vm[k]
        uc = max(s2c * (1 + kappa * math.sqrt(2 / max(ncc, 2))), floor)
        if k >= arm:
            gp = min(max(0.0, gp + 0.5 * (a * rp[k] ** 2 / up - b)), cap)
            if vc[k]:
                gc = min(max(0.0, gc + 0.5 * (a * rc[k] ** 2 / uc - b)), cap)
        G[k] = gp, gc
        if not on and (gp >= h or gc >= h) and k >= arm:
            on, onset[k], zeros = True, True, 0
        if on:
            zeros = zeros + 1 if (gp < off and gc < off) else 0
            if zeros >= n_off:
                on = False
        fd[k] = on
        if (not on) and gp < 0.25 * h and gc < 0.25 * h and k >= 10:
            for which in ("p", "c"):
                if which == "c" and not vc[k]:
                    continue
                n, s2, r = (npp, s2p, rp[k]) if which == "p" else (ncc, s2c, rc[k])
                if n < n_init:
                    n += 1.0
                    w = 1.0 / n
                else:
                    w = lam_s
                    n = min(n + 1.0, 2.0 / lam_s)
                x = r * r if n <= n_init else min(r * r, clip2 * s2)
                s2 = (1 - w) * s2 + w * x
                if which == "p":
                    npp, s2p = n, s2
                else:
                    ncc, s2c = n, s2
    return fd, onset, G


def test_monitor_kernel_against_a_python_recursion():
    K = 3000
    rp = 1e-3 * RNG.normal(size=K)
    rc = 2e-3 * RNG.normal(size=K)
    rp[1200:1300] *= 4.0  # an episode of the plant channel, then quiet: the alarm ends
    rc[2000:] *= 3.0  # the controller channel from 2000 on
    vc = RNG.random(K) > 0.05
    vm = np.full(K, 1e-8)
    h = math.log(1e8)
    pars = (40, 1e-6, 4e-6, 1e-9, 1 / 1800, 90.0, 9.0, 2.0, 9.0, h, 2 * h, 15, 0.25 * h)
    out = [
        np.zeros(K, bool),
        np.zeros(K, bool),
        np.zeros(K),
        np.zeros(K),
        np.zeros(K, np.int64),
        np.zeros(K, np.int64),
        np.zeros(K),
        np.zeros(K),
        np.zeros(K, np.int64),
    ]
    arm, s2p0, s2c0, floor, lam_s, n_init, clip2, kappa, rho, h_, cap, n_off, off = pars
    monitor_kernel(
        rp,
        rc,
        vc,
        arm,
        s2p0,
        s2c0,
        floor,
        lam_s,
        n_init,
        clip2,
        kappa,
        rho,
        rho,
        h_,
        cap,
        n_off,
        *out,
        off,
        vm,
    )
    fd, onset, G = _monitor_oracle(
        rp,
        rc,
        vc,
        arm,
        s2p0,
        s2c0,
        floor,
        lam_s,
        n_init,
        clip2,
        kappa,
        rho,
        h_,
        cap,
        n_off,
        off,
        vm,
    )
    np.testing.assert_array_equal(out[0], fd)
    np.testing.assert_array_equal(out[1], onset)
    np.testing.assert_allclose(np.c_[out[2], out[3]], G, rtol=1e-9, atol=1e-12)
    assert onset.sum() == 2 and fd[1250] and not fd[1900] and fd[2500]
    assert out[2].max() <= cap  # capped
    # chan: bit 1 plant in the first episode, bit 2 controller in the second
    assert out[8][1250] == 1 and out[8][2500] == 2
