"""Influence vectors, the on-line diagnosis loop and the paper's experiments end to end."""

import control
import numpy as np
import pytest
from _latch_oracle import latch_oracle as _latch_oracle

from fdi_repro.ident.arx import ARXOrder, regressor_matrix
from fdi_repro.ident.rls import ForgettingSchedule, rls
from fdi_repro.isolate.influence import fit_theta, influence_matrix, influence_study
from fdi_repro.isolate.influence_matrix import InfluenceMatrix
from fdi_repro.loop.plant import motor_tf
from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.schemes.paper.config import DiagnosisConfig
from fdi_repro.schemes.paper.diagnosis import diagnose
from fdi_repro.schemes.paper.nominal import threshold, train_nominal
from fdi_repro.studies.experiments import (
    DEFAULT_SEED,
    FAULT_TIME,
    experiment_config,
    run_experiments,
    setup,
    summarize,
)
from fdi_repro.studies.results import comparison, reproduce


@pytest.fixture(scope="module")
def paper_setup():
    return setup()


@pytest.fixture(scope="module")
def paper_runs(paper_setup):
    return run_experiments(["nominal", "F1a", "F1b"], [DEFAULT_SEED] * 3, paper_setup)


def _closed_loop_arx(cfg: LoopConfig):
    """Oracle: the exact ARX of the noise-free linear loop r -> y, from python-control's ZOH.

    ``T(z) = L / (1 + L)`` with ``L = Ks Ka C(z) G(z) z^-d``, ``C = Kp + ki / (z - 1)`` (the PI
    of fdi_repro.loop.controller, unsaturated) and ``G`` eq. (15) discretised by ``control.c2d``.
    ``T`` has a denominator of degree ``3 + d`` and a numerator of degree 2, so the loop is
    exactly ARX(3 + d, 3, d + 1): returns ``(theta, ARXOrder)``.
    """
    Gd = control.c2d(motor_tf(cfg.motor), cfg.Ts, "zoh")
    num, den = (np.ravel(v[0][0]) for v in control.tfdata(Gd))
    num = num[np.argmax(np.abs(num) > 1e-12 * np.abs(num).max()) :]  # drop a zero z^2 term
    c = cfg.controller
    ki = c.Kp * cfg.Ts / c.Ti
    NL = cfg.sensor_gain * cfg.actuator_gain * np.polymul([c.Kp, ki - c.Kp], num)
    DL = np.polymul(np.polymul([1.0, -1.0], den), np.r_[1.0, np.zeros(cfg.delay)])
    D = np.polyadd(DL, NL)
    return np.r_[D[1:], NL] / D[0], ARXOrder(len(D) - 1, len(NL), len(D) - len(NL))


@pytest.fixture(scope="module")
def noise_free():
    """The paper's loop without sensor noise (dither kept): an exact ARX(8, 3, 6)."""
    base = LoopConfig(duration=600.0, noise_var=0.0)
    theta, order = _closed_loop_arx(base)
    assert order == ARXOrder(8, 3, 6)
    return base, theta, order


def test_noise_free_loop_is_the_closed_form_arx(noise_free):
    base, theta, order = noise_free
    fit = fit_theta([base, base.scaled("R", 1.5)], (1,), order, skip=60.0)[:, 0]
    np.testing.assert_allclose(fit[0], theta, atol=1e-9)
    np.testing.assert_allclose(fit[1], _closed_loop_arx(base.scaled("R", 1.5))[0], atol=1e-9)
    # A(1) = B(1): unit static gain of the loop with integral action
    assert 1 + theta[:8].sum() == pytest.approx(theta[8:].sum(), abs=1e-12)


def test_central_influence_is_the_derivative_of_the_closed_form(noise_free):
    base, _, order = noise_free
    h = 0.05
    imx = influence_matrix(base, ("R", "Kp"), step=h, order=order, duration=600.0, seeds=(1,))
    for name in ("R", "Kp"):
        up, down = (_closed_loop_arx(base.scaled(name, 1 + s * h))[0] for s in (1, -1))
        np.testing.assert_allclose(imx.column(name), (up - down) / (2 * h), atol=1e-8)
        e = 1e-6
        up, down = (_closed_loop_arx(base.scaled(name, 1 + s * e))[0] for s in (1, -1))
        deriv = (up - down) / (2 * e)
        err = np.abs(imx.column(name) - deriv).max() / np.abs(deriv).max()
        if name == "Kp":
            # theta is exactly linear in Kp (the multi-linear case of eq. 8): exact derivative
            assert err < 1e-7
        else:
            # theta is not linear in R: central difference, O(h^2) relative error
            assert 1e-5 < err < 3 * h**2


def test_secant_is_the_closed_form_chord_and_central_approximates_it(noise_free):
    base, theta, order = noise_free
    st = influence_study(base, ("R", "Kp"), factors=(1.5,), order=order, duration=600.0, seeds=(1,))
    chord = (_closed_loop_arx(base.scaled("R", 1.5))[0] - theta) / 0.5
    np.testing.assert_allclose(st.secant["1.5"].column("R"), chord, atol=1e-8)
    np.testing.assert_allclose(
        st.secant["1.5"].column("Kp"),
        (_closed_loop_arx(base.scaled("Kp", 1.5))[0] - theta) / 0.5,
        atol=1e-8,
    )
    # the derivative is a fair first-order prediction of the 50 % change (within 30 deg)
    assert st.angle_central_secant("R", 1.5) < 30.0
    assert 0.3 < st.norm_ratio("R", 1.5) < 3.0
    assert st.angle_central_secant("Kp", 1.5) < 1e-4  # linear in Kp: chord = derivative


def test_influence_bad_inputs():
    with pytest.raises(ValueError, match=r"^parameters: unknown parameter 'Rx'"):
        influence_matrix(parameters=("Rx",))
    with pytest.raises(ValueError, match=r"^step must be in \(0, 1\)"):
        influence_matrix(step=1.5)
    with pytest.raises(ValueError, match=r"^factor is required for method='secant'"):
        influence_matrix(method="secant")
    with pytest.raises(ValueError, match=r"^method must be 'central' or 'secant'"):
        influence_matrix(method="forward")


def test_training_gives_paper_like_pca(paper_setup):
    nom = paper_setup.nominal
    assert nom.samples.shape == (2400, 5)
    assert nom.pca.n_components == 2
    assert 0.8 < nom.pca.cumulative_variance[1] < 0.97
    # the fifth eigenvalue is ~0: A(1) = B(1) ties the parameters (closed-loop unit static gain)
    assert nom.pca.eigenvalues[4] < 1e-6 * nom.pca.eigenvalues[0]
    s = nom.samples
    np.testing.assert_allclose(1 + s[:, :3].sum(1), s[:, 3:].sum(1), atol=1e-3)
    assert nom.limit == pytest.approx(2 * 14 * 16 / (15 * 13) * 12.97 * 1.2)


def test_diagnose_matches_offline_rls_before_the_first_detection(paper_runs):
    res = paper_runs
    rec = res.record
    order = ARXOrder()
    Phi = regressor_matrix(rec.y, rec.r, order)
    off = rls(Phi, rec.y, start=order.start, Ts=rec.Ts)
    first = [np.flatnonzero(res.onset[i]) for i in range(3)]
    for i in range(3):
        k1 = first[i][0] if first[i].size else rec.y.shape[1] - 1
        np.testing.assert_array_equal(res.theta[i, : k1 + 1], off.theta[i, : k1 + 1])
    # after a detection the post-fault law is in force from the next sample
    i = 2
    k = first[i][0]
    assert res.tau[i, k] == pytest.approx(360.0) and res.tau[i, k + 1] == pytest.approx(30.0)


def test_end_to_end_paper_faults_detected_no_false_alarm(paper_runs):
    s_nom, s_a, s_b = (summarize(paper_runs, i) for i in range(3))
    assert s_nom.false_alarms_before_fault == 0 and s_nom.detection_delay_s is None
    assert s_a.false_alarms_before_fault == 0 and s_b.false_alarms_before_fault == 0
    assert s_a.detection_delay_s is not None
    assert s_b.detection_delay_s is not None and s_b.detection_delay_s <= 10.0
    # isolation only from the first detection onset on (isolate="latched")
    started = np.logical_or.accumulate(paper_runs.onset, axis=1)
    assert np.all(paper_runs.fi[~started] == 0) and np.all(paper_runs.fi[started] != 0)


def _oracle_fi(dtheta, Omega):
    """fi by the paper's rule written out: smallest of the direct and indirect angles."""
    U = Omega / np.linalg.norm(Omega, axis=0)
    cos = (dtheta / np.linalg.norm(dtheta, axis=-1, keepdims=True)) @ U
    ang = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    both = np.concatenate([ang, 180.0 - ang], axis=-1)  # +1, +2, ..., -1, -2, ...
    best = np.argmin(both, axis=-1)
    p = Omega.shape[1]
    return np.where(best < p, best + 1, -(best - p + 1))


def test_f1b_isolation_outcome_and_its_comparison_status(paper_runs):
    """F1b (R -> 0.5 R) at the default seed: detected, but isolated as Kp+, not the paper's R-."""
    res = paper_runs
    det = res.fd[2]
    k = np.flatnonzero(det)
    assert k.size > 0
    dtheta = res.theta[2, k] - res.imx.theta_nom
    np.testing.assert_array_equal(res.fi[2, k], _oracle_fi(dtheta, res.imx.Omega))
    fi = res.fi[2, k]
    # R- and Kp+ are the two nearly parallel templates (Omega_R, Omega_Kp ~169 deg apart):
    # F1b's deviation lands between them, and nearer Kp+ on almost every detected sample
    assert set(np.unique(fi)) <= {-1, 2}
    assert np.mean(fi == 2) > 0.95 and np.mean(fi == -1) < 0.05
    sm = summarize(res, 2)
    assert (sm.isolated_parameter, sm.isolated_sign) == ("Kp", 1)
    assert sm.correct_fraction == pytest.approx(np.mean(fi == -1))
    assert 100.0 < sm.isolation_after_detection_s < 300.0  # R- only briefly, late
    # the comparison table of the same run says so
    rows = {r.quantity: r for r in comparison(reproduce())}
    row = rows["F1b: isolated as R- within 1 s of detection"]
    assert row.status == "not reproduced"
    assert row.ours.startswith("Kp+ at end")


def test_batched_diagnosis_equals_per_run(paper_setup, paper_runs):
    one = run_experiments(["F1b"], [DEFAULT_SEED], paper_setup)
    np.testing.assert_array_equal(one.cd[0], paper_runs.cd[2])
    np.testing.assert_array_equal(one.fi[0], paper_runs.fi[2])


def test_constant_forgetting_and_threshold_modes(paper_setup):
    cfg = DiagnosisConfig(forgetting=1 - (1 / 3) / 120, threshold="mean")
    nom = train_nominal(simulate(LoopConfig(), [cfg.training_seed]), cfg)
    assert nom.limit == pytest.approx(threshold(cfg, 2, 2400))
    assert nom.limit < 2.0  # the independent-sample limit for a 15-mean is far below the paper's
    rec = simulate(experiment_config("F1b"), [3])
    res = diagnose(rec, nom, paper_setup.imx, cfg)
    assert np.all(res.tau == pytest.approx(360.0))


def test_experiment_names_and_bad_config():
    assert experiment_config("F1a").faults[0].factor == 1.5
    assert experiment_config("Kp-").faults[0].parameter == "Kp"
    assert experiment_config("F1b").faults[0].time == FAULT_TIME
    with pytest.raises(ValueError, match=r"^name must be one of"):
        experiment_config("F2")
    with pytest.raises(ValueError, match=r"^window must be >= 2"):
        DiagnosisConfig(window=1)
    with pytest.raises(ValueError, match=r"^threshold must be one of"):
        DiagnosisConfig(threshold="magic")
    with pytest.raises(ValueError, match=r"^training_window must be"):
        DiagnosisConfig(training_window=(900.0, 800.0))
    with pytest.raises(ValueError, match=r"^isolation must be"):
        DiagnosisConfig(isolation="nearest")


def test_diagnose_rejects_mismatched_models(paper_setup):
    rec = simulate(LoopConfig(duration=100.0), [1])
    bad = InfluenceMatrix(np.ones((4, 2)), ("R", "Kp"))
    with pytest.raises(ValueError, match=r"^imx and nominal must have m = 5"):
        diagnose(rec, paper_setup.nominal, bad)
    with pytest.raises(ValueError, match=r"^nominal must be a NominalModel"):
        diagnose(rec, "model", paper_setup.imx)


# --------------------------------------------------------------------- training="same-run"
def test_same_run_training_uses_the_nominal_region_of_the_diagnosed_runs(paper_setup):
    s = setup(diagnosis=DiagnosisConfig(training="same-run"))
    res = run_experiments(["nominal", "F1a", "F1b"], [7, 8, 9], s)
    nom = res.nominal
    k0, k1, m = 120, 2520, 5  # 40-840 s
    assert nom.samples.shape == (3 * 2400, m)
    # pooled in run order; the diagnosis RLS is the training RLS up to each run's first onset
    # (seed 9 has one at the first full window, 134: it feeds back and the two part)
    for i in range(3):
        on = np.flatnonzero(res.onset[i])
        end = min(k1, on[0] + 1) if on.size else k1
        np.testing.assert_allclose(
            nom.samples[i * 2400 : (i + 1) * 2400][: end - k0],
            res.theta[i, k0:end],
            rtol=1e-12,
            atol=1e-15,
        )
    assert np.flatnonzero(res.onset[0]).size == 0 and np.flatnonzero(res.onset[1])[0] > k1
    # eq. (5) by numpy: eigenvalues of the correlation matrix of the pooled samples
    eig = np.linalg.eigvalsh(np.corrcoef(nom.samples.T))[::-1]
    np.testing.assert_allclose(nom.pca.eigenvalues, eig, rtol=1e-9, atol=1e-12)
    # theta_nom of the isolation is theirs, not the separate training run's
    np.testing.assert_allclose(nom.theta_nom, nom.samples.mean(axis=0), rtol=1e-12)
    np.testing.assert_array_equal(res.imx.theta_nom, nom.theta_nom)
    assert np.abs(nom.theta_nom - paper_setup.nominal.theta_nom).max() > 1e-3
    np.testing.assert_array_equal(res.imx.Omega, paper_setup.imx.Omega)
    assert nom.limit == paper_setup.nominal.limit  # paper mode: depends on L only


# --------------------------------------------------------------------- re-alarming on-line
@pytest.mark.parametrize("rearm, n_onsets", [(1, 5), (30, 4), (300, 2)])
def test_diagnosis_realarms_by_the_documented_latch(rearm, n_onsets):
    cfg = DiagnosisConfig(rearm=rearm)
    s = setup(diagnosis=cfg)
    res = run_experiments(["F1a"], [DEFAULT_SEED], s)
    K = res.record.y.shape[1]
    full = np.arange(K) >= cfg.arm_step(res.record.Ts) + cfg.window - 1
    np.testing.assert_array_equal(res.onset[0], _latch_oracle(res.fd[0], full, rearm))
    # F1a at the default seed re-alarms after the first detection: dips back inside the
    # ellipse shorter than `rearm` samples merge excursions
    assert res.onset[0].sum() == n_onsets
    if rearm == 1:
        rising = res.fd[0] & ~np.r_[False, res.fd[0, :-1]]
        np.testing.assert_array_equal(res.onset[0], rising)


# --------------------------------------------------------------------- other sampling periods
def _paper_lambda(Ts: float, K: int, kf_mask: np.ndarray) -> np.ndarray:
    """lambda(k) = 1 - 1/tau(k) from the paper's law (II.C, III.C) with times in seconds."""
    k = np.arange(K)
    tau = np.where(k < round(40.0 / Ts), 20.0, 120.0) / Ts
    last = np.maximum.accumulate(np.where(kf_mask, k, -1))
    since = k - last
    eta = np.exp(-since * Ts / 12.0)
    tau = np.where(last >= 0, (10.0 * eta + 20.0 * (1.0 - eta)) / Ts, tau)
    return 1.0 - 1.0 / tau


@pytest.mark.parametrize("Ts", [0.25, 0.5])
def test_other_sampling_periods_through_simulation_and_diagnosis(Ts):
    loop = LoopConfig(Ts=Ts)
    sched = ForgettingSchedule(Ts=Ts)
    cfg = DiagnosisConfig(forgetting=sched)
    s = setup(loop, cfg)
    assert s.nominal.samples.shape == (round(800.0 / Ts), 5)  # 40-840 s at this Ts
    res = run_experiments(["F1b"], [DEFAULT_SEED], s)
    rec = res.record
    K = rec.y.shape[1]
    assert K == round(1200.0 / Ts)
    np.testing.assert_allclose(res.t, np.arange(K) * Ts)
    kf = round(840.0 / Ts)
    assert rec.fault[0, kf - 1] == 0 and rec.fault[0, kf] == -1
    onsets = np.flatnonzero(res.onset[0])
    after = onsets[onsets >= kf]
    sm = summarize(res, 0)
    assert sm.detection_delay_s == pytest.approx((after[0] - kf) * Ts)
    assert sm.detection_delay_s <= 10.0
    # the on-line RLS is the off-line one with k_f = onset + 1, and its forgetting factor is the
    # paper's law with every time divided by this Ts
    order = cfg.order
    kf_mask = np.zeros_like(res.onset)
    kf_mask[:, 1:] = res.onset[:, :-1]
    off = rls(
        regressor_matrix(rec.y, rec.r, order),
        rec.y,
        forgetting=sched,
        start=order.start,
        detections=kf_mask,
    )
    np.testing.assert_allclose(res.theta, off.theta, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(
        off.lam[0, order.start :], _paper_lambda(Ts, K, kf_mask[0])[order.start :], rtol=1e-12
    )
    # the period is given once: the default schedule takes the loop's; an explicit other is refused
    assert DiagnosisConfig().schedule_for(Ts).Ts == Ts
    with pytest.raises(ValueError, match=r"^forgetting\.Ts = 0\.3333333333333333 differs"):
        setup(loop, DiagnosisConfig(forgetting=ForgettingSchedule(Ts=1 / 3)))
