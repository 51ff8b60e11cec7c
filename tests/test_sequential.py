"""Tests for fdi_repro.detect.sequential and its kernels (CUSUM, log-likelihood ratios,
episodes)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from fdi_repro.detect.sequential import (
    alarm_episodes,
    cusum,
    cusum_delay,
    lorden_threshold,
    signature_llr,
    variance_llr,
)


def _cusum_oracle(llr, start):
    g = np.zeros_like(llr)
    last = np.zeros(llr.shape, dtype=np.int64)
    for i in range(llr.shape[0]):
        gi, l0 = 0.0, 0
        for k in range(llr.shape[1]):
            if k >= start:
                gi = max(0.0, gi + llr[i, k])
            if gi == 0.0:
                l0 = k
            g[i, k], last[i, k] = gi, l0
    return g, last


def test_variance_llr_is_the_gaussian_log_likelihood_ratio():
    z = np.linspace(-4, 4, 41)
    rho = 3.0
    oracle = stats.norm.logpdf(z, scale=np.sqrt(rho)) - stats.norm.logpdf(z)
    np.testing.assert_allclose(variance_llr(z, rho), oracle, rtol=1e-12, atol=1e-12)


def test_signature_llr_is_the_gaussian_log_likelihood_ratio():
    rng = np.random.default_rng(0)
    eps, psi = rng.standard_normal((2, 50))
    d, s = 0.3, 0.7
    sp, sm = signature_llr(eps, psi, d, s)
    np.testing.assert_allclose(
        sp,
        stats.norm.logpdf(eps, d * psi, s) - stats.norm.logpdf(eps, 0, s),
        rtol=1e-10,
        atol=1e-12,
    )
    np.testing.assert_allclose(
        sm,
        stats.norm.logpdf(eps, -d * psi, s) - stats.norm.logpdf(eps, 0, s),
        rtol=1e-10,
        atol=1e-12,
    )
    valid = np.arange(50) % 2 == 0
    sp2, _ = signature_llr(eps, psi, d, s, valid)
    assert np.all(sp2[~valid] == 0) and np.all(sp2[valid] == sp[valid])


def test_cusum_matches_the_recursion():
    rng = np.random.default_rng(1)
    llr = rng.standard_normal((4, 300)) - 0.2
    g, last = cusum(llr, start=20)
    go, lo = _cusum_oracle(llr, 20)
    np.testing.assert_allclose(g, go, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(last, lo)
    assert np.all(g[:, :20] == 0)


def test_cusum_false_alarm_interval_respects_lordens_bound():
    """Mean run length to the first alarm under no change >= exp(h) (Lorden)."""
    rng = np.random.default_rng(2)
    h, rho = 4.0, 4.0
    n, K = 400, 2000
    g, _ = cusum(variance_llr(rng.standard_normal((n, K)), rho))
    hit = g >= h
    first = np.where(hit.any(axis=1), np.argmax(hit, axis=1) + 1, K)  # censored at K
    assert first.mean() >= math.exp(h)


def test_cusum_detection_delay_is_walds_approximation():
    """Delay after a variance change rho: about h / K(rho), K the Kullback-Leibler rate."""
    rng = np.random.default_rng(3)
    h, rho = 12.0, 4.0
    n, K, k0 = 2000, 400, 100
    z = rng.standard_normal((n, K))
    z[:, k0:] *= math.sqrt(rho)
    g, _ = cusum(variance_llr(z, rho), start=k0)
    delay = np.argmax(g >= h, axis=1) - k0 + 1
    kl = 0.5 * (rho - 1 - math.log(rho))
    wald = cusum_delay(h, kl)
    assert wald <= delay.mean() <= wald + 3.0 / kl  # overshoot of at most a few increments


def test_last_zero_estimates_the_change_time():
    rng = np.random.default_rng(4)
    z = rng.standard_normal((500, 300))
    z[:, 150:] *= 6.0
    g, last = cusum(variance_llr(z, 4.0))
    k_alarm = np.argmax(g >= 15.0, axis=1)
    est = last[np.arange(500), k_alarm] + 1
    assert np.median(np.abs(est - 150)) <= 1


def test_alarm_episodes():
    g = np.zeros((1, 12, 2))
    g[0, 2:6, 0] = [1, 5, 7, 2]  # channel 0 crosses 4 at k = 3, back to 0 at 6
    g[0, 4:5, 1] = [9]  # channel 1 crosses inside the same episode
    g[0, 8:11, 1] = [3, 10, 1]  # a second episode, channel 1 only, onset at 9
    fd, onset, crossed = alarm_episodes(g, [4.0, 4.0])
    assert np.flatnonzero(onset[0]).tolist() == [3, 9]
    assert np.flatnonzero(fd[0]).tolist() == [3, 4, 5, 9, 10]
    assert crossed[0].tolist() == [0, 0, 0, 1, 3, 3, 0, 0, 0, 2, 2, 0]


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: variance_llr([1.0], 1.0), "rho must be > 1"),
        (lambda: variance_llr([np.nan], 2.0), "z contains NaN"),
        (lambda: signature_llr([1.0], [1.0, 2.0], 0.1, 1.0), "psi must have the shape"),
        (lambda: signature_llr([1.0], [1.0], 0.0, 1.0), "delta"),
        (lambda: signature_llr([1.0], [1.0], 0.1, 1.0, valid=[1]), "valid must be a bool"),
        (lambda: lorden_threshold(1.0), "arl0 must be > 1"),
        (lambda: cusum(np.zeros(5)), "llr must have shape"),
        (lambda: cusum(np.zeros((1, 5)), start=-1), "start"),
        (lambda: alarm_episodes(np.zeros((1, 5)), [1.0]), "stats must have shape"),
        (lambda: alarm_episodes(-np.ones((1, 5, 1)), [1.0]), "stats must be >= 0"),
        (lambda: alarm_episodes(np.zeros((1, 5, 2)), [1.0]), "thresholds must be 2"),
        (lambda: cusum_delay(1.0, 0.0), "kl"),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(ValueError, match="^" + match):
        call()


def test_lorden_threshold():
    assert lorden_threshold(1e8) == pytest.approx(8 * math.log(10))
