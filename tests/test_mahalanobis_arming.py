"""Tests for fdi_repro.isolate.mahalanobis and fdi_repro.schemes.mahalanobis (GLR isolation with
the nominal covariance) and fdi_repro.schemes.settled (arming when the estimator has settled,
the registry's settled-arming scheme)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import optimize, stats

from fdi_repro.isolate.influence_matrix import UNKNOWN
from fdi_repro.isolate.mahalanobis import GaussianTemplates, mahalanobis_glr, mahalanobis_isolation
from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.schemes.paper.diagnosis import run_paper
from fdi_repro.schemes.registry import get
from fdi_repro.schemes.settled import settled_arm
from fdi_repro.studies.experiments import setup

OMEGA = np.array([[1.0, 0.2], [0.5, -1.0], [0.0, 0.3]])


def _model(cov):
    return GaussianTemplates(
        theta_nom=np.zeros(3), precision=np.linalg.inv(cov), rank=3, Omega=OMEGA, names=("R", "Kp")
    )


def test_glr_is_the_maximised_gaussian_log_likelihood_ratio():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((3, 3))
    cov = A @ A.T + np.eye(3)
    model = _model(cov)
    d = rng.standard_normal(3)
    lam, dg, res = mahalanobis_glr(d, model)
    for j in range(2):

        def negll(g, d=d, j=j):
            return -(
                stats.multivariate_normal.logpdf(d, OMEGA[:, j] * g[0], cov)
                - stats.multivariate_normal.logpdf(d, np.zeros(3), cov)
            )

        opt = optimize.minimize(negll, [0.0])
        assert lam[j] == pytest.approx(-opt.fun, rel=1e-6)
        assert dg[j] == pytest.approx(opt.x[0], abs=1e-5)
    assert res == pytest.approx(d @ np.linalg.solve(cov, d) - 2 * lam)


def test_identity_metric_gives_the_papers_magnitude():
    model = _model(np.eye(3))
    d = 0.7 * OMEGA[:, 1]
    _, dg, res = mahalanobis_glr(d, model)
    assert dg[1] == pytest.approx(0.7)  # eq. (12)
    assert res[1] == pytest.approx(0.0, abs=1e-12)


def test_unexplained_part_is_chi_square():
    rng = np.random.default_rng(1)
    cov = np.diag([1.0, 4.0, 0.25])
    model = _model(cov)
    e = rng.multivariate_normal(np.zeros(3), cov, size=20000)
    _, _, res = mahalanobis_glr(e + 2.0 * OMEGA[:, 0], model)
    assert res[:, 0].mean() == pytest.approx(2.0, rel=0.03)  # m - 1 = 2 degrees of freedom
    assert stats.kstest(res[:, 0], stats.chi2(2).cdf).pvalue > 1e-3


def test_isolation_states():
    model = _model(np.eye(3) * 1e-4)
    d = np.stack(
        [3.0 * OMEGA[:, 0], -2.0 * OMEGA[:, 1], 1e-3 * OMEGA[:, 0], np.array([0.0, 0.0, 5.0])]
    )
    code, mag = mahalanobis_isolation(d, model, margin=9.2, alpha=1e-3)
    assert code.tolist() == [1, -2, 0, UNKNOWN]
    assert mag[0] == pytest.approx(3.0) and mag[1] == pytest.approx(-2.0)
    assert np.isnan(mag[2]) and np.isnan(mag[3])
    code, _ = mahalanobis_isolation(d, model, active=np.array([True, False, True, True]))
    assert code[1] == 0


def test_settled_arm():
    cd = np.array(
        [
            [0, 0, 50, 40, 10, 10, 10, 10, 30, 10],
            [0, 0, 10, 10, 10, 50, 50, 50, 50, 50],
            [0, 0, 60, 60, 60, 60, 60, 60, 60, 60],
        ],
        dtype=float,
    )
    arm = settled_arm(cd, limit=40.0, window=3, earliest=0, latest=8)
    # run 0: <= 20 at 4, 5, 6 -> settled at 6; run 1: 2..4 -> 4; run 2: never -> latest
    assert arm.tolist() == [6, 4, 8]
    with pytest.raises(ValueError, match=r"^fraction must be in"):
        settled_arm(cd, 40.0, 3, 0, 8, fraction=2.0)
    with pytest.raises(ValueError, match=r"^latest must be <"):
        settled_arm(cd, 40.0, 3, 0, 10)


def test_settled_arming_removes_the_start_up_alarms():
    """On fault-free runs whose paper scheme (armed at 40 s) raises its start-up false alarm at
    the first complete window, arming each run when its estimator has settled leaves no alarm
    there, nor anywhere before the latest arming (160 s) has had a full window."""
    s = setup()
    rec = simulate(LoopConfig(duration=300.0), list(range(100, 112)))
    fixed = run_paper(rec, s.nominal, s.imx, s.diagnosis)
    scheme = get("settled-arming")
    res = scheme.run(rec, scheme.fit(simulate(LoopConfig(), [20051]), LoopConfig()))
    cfg = s.diagnosis
    first_window = cfg.arm_step(rec.Ts) + cfg.window - 1  # 44.7 s
    startup_alarm = fixed.onset[:, first_window]
    assert startup_alarm.sum() >= 2  # the start-up alarms there are to remove (4 of 12 runs)
    late = int(round(160.0 / rec.Ts)) + cfg.window - 1
    assert not res.onset[:, :late].any()
    assert not res.fd[startup_alarm, first_window].any()
    assert res.fi.shape == rec.y.shape


def test_bad_input():
    with pytest.raises(ValueError, match=r"^dtheta must have shape"):
        mahalanobis_glr(np.zeros(4), _model(np.eye(3)))
    with pytest.raises(ValueError, match=r"^model must be"):
        mahalanobis_glr(np.zeros(3), "m")
    with pytest.raises(ValueError, match=r"^alpha"):
        mahalanobis_isolation(np.zeros(3), _model(np.eye(3)), alpha=2.0)
