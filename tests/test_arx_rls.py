"""ARX conventions and RLS against batch least squares and filterpy's Kalman filter."""

import numpy as np
import pytest
from _match import whole as _msg
from filterpy.kalman import KalmanFilter

from fdi_repro._engine import rls as _rls
from fdi_repro.ident.arx import (
    ARXOrder,
    arx_tf,
    fit_arx,
    predict_arx,
    regressor_matrix,
    simulate_arx,
)
from fdi_repro.ident.rls import ForgettingSchedule, RecursiveLeastSquares, rls
from fdi_repro.loop.simulation import LoopConfig, simulate

THETA_TRUE = np.array([-1.2, 0.45, -0.05, 0.3, 0.2])  # a stable ARX(3,2,6)
TS = 1.0 / 3.0  # the paper's sampling period [s]: the schedule's times need it


def _arx_data(K=3000, seed=0, noise=1e-3, theta=THETA_TRUE, order=ARXOrder()):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(K)
    y = simulate_arx(theta, u, order) + 0.0
    # equation-error noise: add e(k) inside the recursion
    e = noise * rng.standard_normal(K)
    a, b = theta[:3], theta[3:]
    y = np.zeros(K)
    for k in range(K):
        acc = e[k]
        for i in range(1, 4):
            if k - i >= 0:
                acc -= a[i - 1] * y[k - i]
        for j in range(2):
            if k - 6 - j >= 0:
                acc += b[j] * u[k - 6 - j]
        y[k] = acc
    return y, u


def test_sign_and_delay_conventions_on_a_hand_made_case():
    order = ARXOrder(na=1, nb=2, nk=2)
    y = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    u = np.array([10.0, 20.0, 30.0, 40.0, 50.0])
    Phi = regressor_matrix(y, u, order)
    # phi(4) = [-y(3), u(2), u(1)]
    np.testing.assert_array_equal(Phi[4], [-4.0, 30.0, 20.0])
    np.testing.assert_array_equal(Phi[2], [-2.0, 10.0, 0.0])
    assert order.start == 3 and order.names == ("a1", "b0", "b1")
    # y(k) = -a1 y(k-1) + b0 u(k-2) + b1 u(k-3): an impulse reaches y two samples later
    th = np.array([-0.5, 1.0, 0.0])
    imp = simulate_arx(th, np.array([1.0, 0, 0, 0, 0]), order)
    np.testing.assert_allclose(imp, [0, 0, 1.0, 0.5, 0.25])


def test_arx_tf_impulse_matches_simulation():
    order = ARXOrder()
    G = arx_tf(THETA_TRUE, order, 1 / 3)
    import control

    pulse = np.r_[1.0, np.zeros(29)]
    resp = control.forced_response(G, T=np.arange(30) / 3, U=pulse)
    imp = simulate_arx(THETA_TRUE, pulse, order)
    np.testing.assert_allclose(np.ravel(resp.outputs), imp, atol=1e-12)


def test_batch_ls_recovers_known_arx326():
    y, u = _arx_data()
    th = fit_arx(y, u, ARXOrder())
    np.testing.assert_allclose(th, THETA_TRUE, atol=5e-3)
    yhat = predict_arx(th, y, u, ARXOrder())
    assert np.std(y[10:] - yhat[10:]) == pytest.approx(1e-3, rel=0.1)


def test_fit_arx_batched_over_records():
    y1, u1 = _arx_data(seed=1)
    y2, u2 = _arx_data(seed=2)
    th = fit_arx(np.stack([y1, y2]), np.stack([u1, u2]), ARXOrder())
    np.testing.assert_allclose(th[0], fit_arx(y1, u1, ARXOrder()), rtol=1e-12)
    np.testing.assert_allclose(th[1], fit_arx(y2, u2, ARXOrder()), rtol=1e-12)


def test_rls_lambda_one_equals_batch_least_squares():
    y, u = _arx_data(K=800)
    order = ARXOrder()
    Phi = regressor_matrix(y, u, order)
    res = rls(Phi, y, forgetting=1.0, start=order.start, p0=1e8, trace_max=1e12)
    th_ls = fit_arx(y, u, order)
    np.testing.assert_allclose(res.theta[0, -1], th_ls, atol=1e-6)
    # and at an intermediate sample: RLS(k) equals LS on samples up to k
    k = 300
    np.testing.assert_allclose(res.theta[0, k], fit_arx(y[: k + 1], u[: k + 1], order), atol=1e-6)


def _filterpy_vff(Phi, y, lam, start, p0):
    m = Phi.shape[1]
    kf = KalmanFilter(dim_x=m, dim_z=1)
    kf.x = np.zeros((m, 1))
    kf.F = np.eye(m)
    kf.Q = np.zeros((m, m))
    kf.R = np.eye(1)
    kf.P = p0 * np.eye(m)
    out = np.zeros((len(y), m))
    for k in range(start, len(y)):
        kf.alpha = 1.0 / np.sqrt(lam[k])
        kf.H = Phi[k][None, :]
        kf.predict()
        kf.update(np.array([[y[k]]]))
        out[k] = kf.x[:, 0]
    return out


def test_vff_rls_equals_filterpy_kalman_at_every_step():
    cfg = LoopConfig(duration=300.0).with_fault("R", 0.5, 150.0)
    rec = simulate(cfg, [4])
    order = ARXOrder()
    Phi = regressor_matrix(rec.y[0], rec.r[0], order)
    sched = ForgettingSchedule(Ts=cfg.Ts)
    det = np.array([465])  # a detection at 155 s switches the schedule to its post-fault law
    res = rls(Phi, rec.y[0], forgetting=sched, start=order.start, p0=100.0, detections=det)
    lam = res.lam[0]
    assert lam[100] == pytest.approx(1 - 1 / 60) and lam[200] == pytest.approx(1 - 1 / 360)
    assert lam[465] == pytest.approx(1 - 1 / 30) and lam[-1] > 1 - 1 / 59
    ref = _filterpy_vff(Phi, rec.y[0], lam, order.start, 100.0)
    np.testing.assert_allclose(
        res.theta[0, order.start :], ref[order.start :], rtol=1e-7, atol=1e-9
    )


def test_stepwise_equals_whole_record_and_batched_equals_per_run():
    base = LoopConfig(duration=200.0)
    cfgs = [base, base.with_fault("R", 1.5, 100.0), base.with_fault("Kp", 0.5, 80.0)]
    rec = simulate(cfgs, [1, 2, 3])
    order = ARXOrder()
    Phi = regressor_matrix(rec.y, rec.r, order)
    det = np.array([-1, 320, 250])
    batch = rls(Phi, rec.y, start=order.start, detections=det, Ts=TS)
    for i in range(3):
        one = rls(Phi[i], rec.y[i], start=order.start, detections=det[i : i + 1], Ts=TS)
        np.testing.assert_array_equal(batch.theta[i], one.theta[0])
    est = RecursiveLeastSquares(5, 3, k0=order.start, Ts=TS)
    for k in range(order.start, Phi.shape[1]):
        if np.any(det == k):
            est.fault_detected(det == k)
        th = est.step(Phi[:, k], rec.y[:, k])
        np.testing.assert_array_equal(th, batch.theta[:, k])


def test_schedule_values_and_post_fault_law():
    s = ForgettingSchedule(Ts=TS)
    assert s.startup_steps == 120
    assert s.tau(0) == pytest.approx(60) and s.tau(119) == pytest.approx(60)
    assert s.tau(120) == pytest.approx(360)
    kf = 1000
    assert s.tau(kf, kf) == pytest.approx(30)
    eta = np.exp(-1.0)
    assert s.tau(kf + 36, kf) == pytest.approx(30 * eta + 60 * (1 - eta))
    assert s.tau(kf + 5000, kf) == pytest.approx(60, rel=1e-6)
    assert s.tau(kf - 1, kf) == pytest.approx(360)
    r = ForgettingSchedule(Ts=TS, recover=100.0)
    assert r.tau(kf + 301, kf) == pytest.approx(360)


@pytest.mark.parametrize(
    "forgetting",
    [
        ForgettingSchedule(Ts=TS),
        ForgettingSchedule(Ts=1.0, tau_s=3.0, tau_n=9.0, tau_f=2.0, beta=2.0, startup=1.0),
        ForgettingSchedule(Ts=1.0, tau_s=3.0, tau_n=9.0, tau_f=2.0, beta=2.0, startup=0.0),
        ForgettingSchedule(
            Ts=1.0, tau_s=3.0, tau_n=9.0, tau_f=2.0, beta=2.0, startup=4.0, recover=6.0
        ),
        ForgettingSchedule(
            Ts=1.0, tau_s=3.0, tau_n=9.0, tau_f=2.0, beta=2.0, startup=8.0, recover=3.0
        ),
        0.98,
        1.0,
    ],
    ids=["paper", "startup-1", "startup-0", "recover", "recover-in-startup", "0.98", "1.0"],
)
def test_law_table_holds_every_phase_of_the_schedule(forgetting):
    """The RLS kernels read lambda, 1/lambda and tau from a table indexed by the phase: one row
    per sample after a detection and the start-up and nominal rows, each row the schedule's own
    law (ForgettingSchedule.tau / lam, or the constant lambda) at every (k, k_f) of the record."""
    K = 12
    if isinstance(forgetting, ForgettingSchedule):
        args = (0.0, *forgetting.kernel_args())
        Ts, tau_s, tau_n, tau_f, beta, startup, recover = forgetting.kernel_args()
    else:
        args = (forgetting, *ForgettingSchedule(Ts=TS).kernel_args())
        startup, recover = ForgettingSchedule(Ts=TS).startup_steps, -1
    tab = _rls._law_table(K, *args)
    assert tab.shape == (K + 2, 3)  # rows 0 .. K-1, then PHASE_NOMINAL and PHASE_STARTUP
    k, kf = (a.ravel() for a in np.meshgrid(np.arange(K), np.arange(-1, K)))
    rows = tab[[_rls._phase(a, b, startup, recover) for a, b in zip(k, kf, strict=True)]]
    if isinstance(forgetting, ForgettingSchedule):
        tau, lam = forgetting.tau(k, kf), forgetting.lam(k, kf)
        # and the closed form of each phase (k - k_f samples after a detection in force)
        in_force = (kf >= 0) & (k >= kf) & ((recover < 0) | (k - kf < recover))
        eta = np.exp(-(k - kf) * Ts / beta)
        closed = (
            np.where(in_force, tau_f * eta + tau_s * (1 - eta), np.where(k < startup, tau_s, tau_n))
            / Ts
        )
        np.testing.assert_allclose(rows[:, 2], closed, rtol=1e-14)
        # the row "j samples after a detection" is the law at (k, k_f) = (j, 0), recover or not
        np.testing.assert_array_equal(tab[:K, 2], forgetting.tau(np.arange(K), 0))
    else:
        lam = np.full(k.size, forgetting)
        tau = np.full(k.size, 1 / (1 - forgetting) if forgetting < 1 else np.inf)
        np.testing.assert_array_equal(
            tab, np.tile([forgetting, 1 / forgetting, tau[0]], (K + 2, 1))
        )
    np.testing.assert_array_equal(rows[:, 2], tau)
    np.testing.assert_array_equal(rows[:, 0], lam)
    np.testing.assert_array_equal(rows[:, 1], 1 / lam)


@pytest.mark.slow
def test_covariance_stays_symmetric_pd_finite_over_a_million_samples_without_excitation():
    # dither off: the reference is constant, the regressor excites ~one direction only
    K = 1_000_000
    rng = np.random.default_rng(0)
    y = 0.5 + 3e-4 * rng.standard_normal((2, K))
    u = np.full((2, K), 0.5)
    u[1] += 0.01 * rng.standard_normal(K)  # run 1: with dither, for contrast
    order = ARXOrder()
    est = RecursiveLeastSquares(5, 2, forgetting=1 - 1 / 30, k0=order.start)
    Phi = regressor_matrix(y[:, :2000], u[:, :2000], order)
    guarded = np.zeros(2, dtype=bool)
    chunk = 20000
    for c0 in range(0, K, chunk):
        sl = slice(max(c0 - 8, 0), c0 + chunk)
        Phi = regressor_matrix(y[:, sl], u[:, sl], order)[:, (c0 - sl.start) :]
        for j in range(Phi.shape[1]):
            if c0 + j < order.start:
                continue
            est.step(Phi[:, j], y[:, c0 + j])
            guarded |= est.guarded
    P = est.P
    assert np.all(np.isfinite(P)) and np.all(np.isfinite(est.theta))
    np.testing.assert_array_equal(P, np.transpose(P, (0, 2, 1)))
    assert np.all(np.linalg.eigvalsh(P) > 0)
    tr = np.trace(P, axis1=1, axis2=2)
    assert np.all(tr <= est.trace_max / (1 - 1 / 30) * (1 + 1e-9))
    assert guarded[0]  # without excitation the wind-up guard had to act


def test_unguarded_covariance_would_blow_up():
    # the guard is what keeps P bounded: with a huge trace_max the same run overflows P's scale
    rng = np.random.default_rng(1)
    K = 3000
    y = 0.5 + 3e-4 * rng.standard_normal(K)
    u = np.full(K, 0.5)
    order = ARXOrder()
    Phi = regressor_matrix(y, u, order)
    res = rls(Phi, y, forgetting=1 - 1 / 30, start=order.start, trace_max=1e300)
    assert np.trace(res.P[0]) > 1e20


@pytest.mark.parametrize(
    "kwargs, name",
    [(dict(na=-1), "na"), (dict(nb=0), "nb"), (dict(nk=-2), "nk"), (dict(na=1.5), "na")],
)
def test_bad_orders(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} must be"):
        ARXOrder(**kwargs)


def test_bad_data_and_forgetting():
    o = ARXOrder()
    y = np.ones(50)
    with pytest.raises(ValueError, match=r"^y and u must have the same shape"):
        fit_arx(y, np.ones(49), o)
    with pytest.raises(ValueError, match=r"^y contains NaN"):
        fit_arx(np.r_[y[:-1], np.nan], y, o)
    with pytest.raises(ValueError, match=r"^y is too short"):
        fit_arx(np.ones(8), np.ones(8), o)
    with pytest.raises(ValueError, match=r"^forgetting must be in \(0, 1\]"):
        rls(np.ones((50, 5)), y, forgetting=1.2)
    with pytest.raises(ValueError, match=r"^forgetting must be in \(0, 1\]"):
        rls(np.ones((50, 5)), y, forgetting=0.0)
    with pytest.raises(ValueError, match=r"^Phi contains NaN"):
        rls(np.full((50, 5), np.inf), y)
    with pytest.raises(ValueError, match=r"^y must have shape \(1, 50\)"):
        rls(np.ones((50, 5)), np.ones(40))
    with pytest.raises(ValueError, match=r"^tau_n must be"):
        ForgettingSchedule(tau_n=-1.0)
    with pytest.raises(ValueError, match=r"^Ts must be"):
        ForgettingSchedule(Ts=0.0)


def test_windup_guard_never_touches_the_paper_schedule_with_dither_on():
    # after a detection tau -> 20 s: trace(P) rises to ~2e5, far below the guard level
    cfg = LoopConfig(duration=3000.0).with_fault("R", 1.5, 840.0)
    rec = simulate(cfg, [10, 11])
    order = ARXOrder()
    Phi = regressor_matrix(rec.y, rec.r, order)
    res = rls(Phi, rec.y, start=order.start, detections=np.array([2525, 2530]), Ts=TS)
    assert not res.guarded.any()
    assert np.all(np.trace(res.P, axis1=1, axis2=2) < 1e-2 * 1e8)


def test_detections_mask_equals_int_form_and_allows_several():
    rec = simulate(LoopConfig(duration=300.0), [2])
    order = ARXOrder()
    Phi = regressor_matrix(rec.y, rec.r, order)
    K = Phi.shape[1]
    mask = np.zeros((1, K), dtype=bool)
    mask[0, 400] = True
    a = rls(Phi, rec.y, start=order.start, detections=np.array([400]), Ts=TS)
    b = rls(Phi, rec.y, start=order.start, detections=mask, Ts=TS)
    np.testing.assert_array_equal(a.theta, b.theta)
    mask[0, 700] = True
    c = rls(Phi, rec.y, start=order.start, detections=mask, Ts=TS)
    assert c.lam[0, 700] == pytest.approx(1 - 1 / 30) and a.lam[0, 700] > 1 - 1 / 59
    with pytest.raises(ValueError, match=r"^detections must be"):
        rls(Phi, rec.y, detections=np.zeros((1, 5), dtype=bool), Ts=TS)


# ---------------------------------------------------------------------- found by mutation testing
# (make mutate): boundaries of the schedule and of the wind-up guard, defaults, every message.


def test_tau_before_and_after_recover_and_at_its_boundaries():
    s = ForgettingSchedule(Ts=TS, recover=100.0)  # 300 samples at Ts = 1/3
    assert s.recover_steps == 300 and ForgettingSchedule(Ts=TS).recover_steps == -1
    kf = 1000
    for j in (0, 1, 36, 150, 299):  # still the post-fault law before recover
        eta = np.exp(-j / 3 / 12.0)
        assert s.tau(kf + j, kf) == pytest.approx((10 * eta + 20 * (1 - eta)) * 3, rel=1e-12)
    assert s.tau(kf + 300, kf) == 360.0  # back to tau_n exactly at recover
    assert s.tau(kf - 1, kf) == 360.0  # a detection in the future is not in force
    # a recover shorter than half a sample rounds to 0 steps: straight back to tau_n
    assert ForgettingSchedule(Ts=TS, recover=0.1).recover_steps == 0
    assert ForgettingSchedule(Ts=TS, recover=0.1).tau(kf, kf) == 360.0
    # k_f = 0 is a detection (only negative means none), during the start-up as well
    assert ForgettingSchedule(Ts=TS).tau(5, 0) == pytest.approx(
        (10 * np.exp(-5 / 36) + 20 * (1 - np.exp(-5 / 36))) * 3, rel=1e-12
    )
    assert ForgettingSchedule(Ts=TS).tau(5, -1) == 60.0


def test_tau_any_integer_dtype_and_shapes():
    s = ForgettingSchedule(Ts=TS)
    want = s.tau(1036, 1000)
    got = s.tau(np.array([1036], dtype=np.uint16), np.array([1000], dtype=np.uint16))
    assert got.dtype == float and got[0] == want
    k = np.arange(6).reshape(2, 3)
    assert s.tau(k).shape == (2, 3) and s.tau(k, np.full((2, 1), 4)).shape == (2, 3)
    np.testing.assert_array_equal(
        s.lam(np.array([0, 200]), np.array([-1, 200])), [1 - 1 / 60, 1 - 1 / 30]
    )
    with pytest.raises(ValueError, match=_msg("k must be non-negative integers")):
        s.tau(np.array([1.0]))
    with pytest.raises(ValueError, match=_msg("k must be non-negative integers")):
        s.tau(np.array([3, -1]))
    with pytest.raises(ValueError, match=_msg("k_f must be integers (negative = no detection)")):
        s.tau(3, 1.5)
    with pytest.raises(
        ValueError, match=_msg("k and k_f must broadcast, got shapes (3,) and (2,)")
    ):
        s.tau(np.arange(3), np.arange(2))


def test_schedule_fields_are_floats_and_checked_by_name():
    s = ForgettingSchedule(Ts=np.float32(0.5), tau_s=20, startup=np.int64(40), recover=np.int64(9))
    for name in ("Ts", "tau_s", "startup", "recover"):
        assert type(getattr(s, name)) is float, name
    assert ForgettingSchedule(Ts=TS, startup=0.0).tau(0) == 360.0  # no start-up region
    with pytest.raises(ValueError, match=_msg("startup must be finite and >= 0, got -1.0")):
        ForgettingSchedule(startup=-1.0)
    with pytest.raises(ValueError, match=_msg("recover must be finite and > 0, got 0.0")):
        ForgettingSchedule(recover=0.0)
    with pytest.raises(ValueError, match=_msg("tau_f must exceed one sample (Ts), got 0.25")):
        ForgettingSchedule(Ts=0.25, tau_f=0.25)  # exactly one sample
    assert ForgettingSchedule(Ts=0.25, tau_f=0.375).tau_f == 0.375  # 1.5 samples is enough
    assert ForgettingSchedule(Ts=2.0, tau_f=3.0, tau_s=30.0, tau_n=60.0).tau(0) == 15.0


def test_for_period_fills_in_or_checks_the_loop_period():
    s = ForgettingSchedule(tau_n=90.0).for_period(0.5)
    assert s.Ts == 0.5 and s.tau_n == 90.0 and s.period == 0.5
    assert s.for_period(0.5) is s
    with pytest.raises(
        ValueError, match=_msg("forgetting.Ts = 0.5 differs from the loop's Ts = 0.25")
    ):
        s.for_period(0.25)
    with pytest.raises(ValueError, match=_msg("Ts must be finite and > 0, got 0")):
        ForgettingSchedule().for_period(0)


def test_windup_guard_closed_form_with_a_zero_regressor():
    # phi = 0: theta stays, P -> P / lambda each step; trace before step k is p0 m lambda^-k.
    # With lambda = 1/2, p0 m = 2 and trace_max = 16 (all exact in binary): unguarded while the
    # trace is <= 16 (steps 0..3, the 4th exactly at the limit), guarded from step 4 on, where
    # lambda = 1 leaves P (trace 32) unchanged for ever.
    K, m = 8, 2
    Phi, y = np.zeros((K, m)), np.ones(K)
    res = rls(Phi, y, forgetting=0.5, p0=1.0, trace_max=16.0, theta0=[0.25, -0.5])
    np.testing.assert_array_equal(res.guarded[0], [False] * 4 + [True] * 4)
    np.testing.assert_array_equal(res.lam[0], [0.5] * 4 + [1.0] * 4)
    np.testing.assert_array_equal(res.P[0], 16.0 * np.eye(m))
    np.testing.assert_array_equal(res.theta[0], np.tile([0.25, -0.5], (K, 1)))
    assert res.guarded.dtype == bool
    np.testing.assert_array_equal(res.tau[0], np.full(K, 2.0))
    # the step-wise filter: the same flags, lambda and covariance
    est = RecursiveLeastSquares(m, forgetting=0.5, p0=1.0, trace_max=16.0)
    flags, lams = [], []
    for k in range(K):
        est.step(Phi[None, k], y[None, k])
        flags.append(bool(est.guarded[0]))
        lams.append(float(est.lam[0]))
        assert est.guarded.dtype == bool and est.tau[0] == 2.0
    assert flags == [False] * 4 + [True] * 4 and lams == [0.5] * 4 + [1.0] * 4
    np.testing.assert_array_equal(est.P[0], 16.0 * np.eye(m))


def test_constant_forgetting_horizon_and_stepwise_equals_whole_record():
    rec = simulate(LoopConfig(duration=60.0), [3])
    order = ARXOrder()
    Phi = regressor_matrix(rec.y, rec.r, order)
    res = rls(Phi, rec.y, forgetting=0.98, start=order.start)
    np.testing.assert_allclose(res.tau[0, order.start :], 50.0, rtol=1e-12)
    np.testing.assert_array_equal(res.lam[0, order.start :], 0.98)
    est = RecursiveLeastSquares(5, forgetting=0.98, k0=order.start)
    np.testing.assert_array_equal(est.current_lambda(), [0.98])
    for k in range(order.start, Phi.shape[1]):
        th = est.step(Phi[:, k], rec.y[:, k])
        np.testing.assert_array_equal(th, res.theta[:, k])
    np.testing.assert_allclose(est.tau, [50.0], rtol=1e-12)
    one = rls(Phi, rec.y, forgetting=1.0, start=order.start)
    assert np.all(np.isinf(one.tau[0])) and np.all(one.lam[0, order.start :] == 1.0)
    est1 = RecursiveLeastSquares(5, forgetting=1.0)
    est1.step(Phi[:, order.start], rec.y[:, order.start])
    assert np.isinf(est1.tau[0])


def test_before_start_rows_hold_theta0_lambda_one_and_the_schedule():
    rec = simulate(LoopConfig(duration=60.0), [5])
    order = ARXOrder()
    Phi = regressor_matrix(rec.y, rec.r, order)
    start = 130  # after the start-up region (120 samples)
    th0 = np.array([0.1, -0.2, 0.3, -0.4, 0.5])
    res = rls(Phi, rec.y, start=start, theta0=th0, Ts=TS)
    np.testing.assert_array_equal(res.theta[0, :start], np.tile(th0, (start, 1)))
    np.testing.assert_array_equal(res.lam[0, :start], 1.0)
    np.testing.assert_array_equal(res.tau[0, :120], 60.0)
    np.testing.assert_array_equal(res.tau[0, 120:start], 360.0)
    s = ForgettingSchedule(Ts=TS)
    np.testing.assert_array_equal(res.tau[0], s.tau(np.arange(Phi.shape[1])))
    # start defaults to 0: the first sample is processed
    assert rls(Phi[0, 8:], rec.y[0, 8:], Ts=TS).lam[0, 0] == 1 - 1 / 60


def test_detections_at_the_edges_of_the_record():
    rec = simulate(LoopConfig(duration=30.0), [6])
    order = ARXOrder()
    Phi = regressor_matrix(rec.y, rec.r, order)[:, 8:]
    y = rec.y[:, 8:]
    K = Phi.shape[1]
    at0 = rls(Phi, y, detections=np.array([0]), Ts=TS)
    assert at0.lam[0, 0] == 1 - 1 / 30  # k_f = 0 is a detection
    plain = rls(Phi, y, Ts=TS)
    late = rls(Phi, y, detections=np.array([K]), Ts=TS)  # at or after the end: ignored
    np.testing.assert_array_equal(late.theta, plain.theta)
    with pytest.raises(
        ValueError,
        match=_msg(
            f"detections must be ints of shape (1,) or a bool mask of shape (1, {K}), got bool (1,)"
        ),
    ):
        rls(Phi, y, detections=np.array([True]), Ts=TS)
    with pytest.raises(
        ValueError,
        match=_msg(
            f"detections must be ints of shape (1,) or a bool mask of shape (1, {K}), "
            f"got int64 (1, {K})"
        ),
    ):
        rls(Phi, y, detections=np.zeros((1, K), dtype=np.int64), Ts=TS)


def test_rls_arguments_are_checked_by_name():
    Phi, y = np.ones((10, 5)), np.ones(10)
    assert rls(Phi, y[None], Ts=TS).theta.shape == (1, 10, 5)  # y (1, K) with Phi (K, m)
    assert rls(np.ones((10, 1)), y, Ts=TS).theta.shape == (1, 10, 1)  # a single regressor
    assert rls(Phi, y, start=9, Ts=TS).theta.shape == (1, 10, 5)  # one sample processed
    assert rls(Phi, y, p0=100.0, trace_max=500.0, Ts=TS).P.shape == (1, 5, 5)  # p0 m == trace_max
    cases = [
        (dict(Phi=np.ones((1, 1, 10, 5))), "Phi must have ndim in (2, 3), got shape (1, 1, 10, 5)"),
        (dict(y=np.ones((1, 1, 10))), "y must have ndim in (1, 2), got shape (1, 1, 10)"),
        (dict(y=np.r_[y[:-1], np.inf]), "y contains NaN or inf"),
        (dict(Phi=np.ones((10, 0))), "Phi must have at least one regressor column"),
        (dict(start=-1), "start must be >= 0, got -1"),
        (dict(start=10), "y is too short: 10 samples with start = 10"),
        (dict(p0=0.0), "p0 must be finite and > 0, got 0.0"),
        (dict(trace_max=-1.0), "trace_max must be finite and > 0, got -1.0"),
        (dict(p0=100.0, trace_max=499.0), "p0 * n_params = 500.0 exceeds trace_max = 499.0"),
        (dict(p0=(1e8 + 0.5) / 5), "p0 * n_params = 100000000.5 exceeds trace_max = 100000000.0"),
        (dict(theta0=np.ones(4)), "theta0 must have shape (5,) or (1, 5), got (4,)"),
        (dict(theta0=np.ones((1, 1, 5))), "theta0 must have ndim in (1, 2), got shape (1, 1, 5)"),
        (dict(theta0=[np.nan] * 5), "theta0 contains NaN or inf"),
    ]
    for kw, text in cases:
        args = dict(Phi=Phi, y=y, Ts=TS) | kw
        with pytest.raises(ValueError, match=_msg(text)):
            rls(**args)
    res = rls(Phi, y, theta0=np.arange(5.0)[None], start=3, Ts=TS)
    np.testing.assert_array_equal(res.theta[0, 0], np.arange(5.0))


def test_recursive_least_squares_defaults_state_and_messages():
    est = RecursiveLeastSquares(3, Ts=TS)
    assert (est.n_runs, est.n_params, est.k, est.trace_max) == (1, 3, 0, 1e8)
    np.testing.assert_array_equal(est.lam, [1.0])
    np.testing.assert_array_equal(est.tau, [0.0])
    assert est.guarded.dtype == bool and not est.guarded.any()
    assert est.k_f.dtype == np.int64 and est.k_f.tolist() == [-1]
    np.testing.assert_array_equal(est.P, 1e3 * np.eye(3)[None])
    assert RecursiveLeastSquares(1, 1, trace_max=1e3, Ts=TS).trace_max == 1e3
    assert RecursiveLeastSquares(5, p0=100.0, trace_max=500.0, Ts=TS).trace_max == 500.0
    e2 = RecursiveLeastSquares(2, 3, theta0=[1.0, 2.0], Ts=TS)
    np.testing.assert_array_equal(e2.theta, [[1.0, 2.0]] * 3)
    e3 = RecursiveLeastSquares(2, 3, theta0=[[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]], Ts=TS)
    np.testing.assert_array_equal(e3.theta[2], [5.0, 6.0])
    cases = [
        (dict(n_params=0), "n_params must be >= 1, got 0"),
        (dict(n_runs=0), "n_runs must be >= 1, got 0"),
        (dict(p0=0), "p0 must be finite and > 0, got 0"),
        (dict(trace_max=-1), "trace_max must be finite and > 0, got -1"),
        (dict(p0=100.0, trace_max=199.0), "p0 * n_params = 200.0 exceeds trace_max = 199.0"),
        (dict(theta0=[1.0, 2.0, 3.0]), "theta0 must have shape (2,) or (3, 2), got (3,)"),
        (dict(theta0=np.ones((1, 3, 2))), "theta0 must have ndim in (1, 2), got shape (1, 3, 2)"),
        (dict(theta0=[np.inf, 0.0]), "theta0 contains NaN or inf"),
        (dict(k0=-1), "k0 must be >= 0, got -1"),
    ]
    for kw, text in cases:
        with pytest.raises(ValueError, match=_msg(text)):
            RecursiveLeastSquares(**(dict(n_params=2, n_runs=3, Ts=TS) | kw))
    e = RecursiveLeastSquares(2, 2, Ts=TS)
    with pytest.raises(ValueError, match=_msg("phi must have shape (2, 2), got (2,)")):
        e.step(np.ones(2), np.ones(2))
    with pytest.raises(ValueError, match=_msg("y must have shape (2,), got (1,)")):
        e.step(np.ones((2, 2)), np.ones(1))
    with pytest.raises(ValueError, match=_msg("phi contains NaN or inf")):
        e.step(np.full((2, 2), np.nan), np.ones(2))
    with pytest.raises(ValueError, match=_msg("y contains NaN or inf")):
        e.step(np.ones((2, 2)), [np.nan, 0.0])
    with pytest.raises(
        ValueError, match=_msg("mask must be a bool array of shape (2,), got int64 (2,)")
    ):
        e.fault_detected(np.array([1, 0]))
    with pytest.raises(
        ValueError, match=_msg("mask must be a bool array of shape (2,), got bool (3,)")
    ):
        e.fault_detected(np.array([True, False, True]))


def test_fault_detected_and_current_lambda_follow_the_schedule():
    s = ForgettingSchedule(Ts=TS)
    est = RecursiveLeastSquares(2, 3, k0=200, Ts=TS)
    np.testing.assert_array_equal(est.current_lambda(), np.full(3, 1 - 1 / 360))
    est.fault_detected(np.array([False, True, False]))
    assert est.k_f.tolist() == [-1, 200, -1]
    np.testing.assert_array_equal(est.current_lambda(), [1 - 1 / 360, 1 - 1 / 30, 1 - 1 / 360])
    est.step(np.ones((3, 2)), np.ones(3))
    np.testing.assert_array_equal(est.tau, [360.0, 30.0, 360.0])
    np.testing.assert_array_equal(est.lam, [1 - 1 / 360, 1 - 1 / 30, 1 - 1 / 360])
    est.fault_detected()  # all runs, at k = 201
    assert est.k_f.tolist() == [201, 201, 201]
    np.testing.assert_allclose(est.current_lambda(), s.lam(np.full(3, 201), np.full(3, 201)))


# ---------------------------------------------------------------------- bad input (issue 16)


def test_the_schedule_needs_its_sampling_period():
    """The schedule's times are in seconds: without a sampling period nothing converts them to
    samples (no silent 1/3 s); rls() and RecursiveLeastSquares take it as Ts."""
    Phi, y = np.ones((10, 5)), np.ones(10)
    need = (
        "Ts is required: the forgetting schedule's times are in seconds (give Ts, the "
        "sampling period [s], or ForgettingSchedule(Ts=...))"
    )
    with pytest.raises(ValueError, match=_msg(need)):
        rls(Phi, y)
    with pytest.raises(ValueError, match=_msg(need)):
        RecursiveLeastSquares(5)
    unset = (
        "Ts is unset: the schedule's times are in seconds, so its laws need the sampling "
        "period (ForgettingSchedule(Ts=...), .for_period(Ts), or the Ts of rls() and "
        "RecursiveLeastSquares)"
    )
    for call in (
        lambda: ForgettingSchedule().tau(0),
        lambda: ForgettingSchedule().lam(0),
        lambda: ForgettingSchedule().startup_steps,
        lambda: ForgettingSchedule(recover=9.0).recover_steps,
        lambda: ForgettingSchedule().period,
    ):
        with pytest.raises(ValueError, match=_msg(unset)):
            call()
    # the period given is the one used: 20 s of start-up memory is 40 samples at Ts = 0.5 s
    assert rls(Phi, y, Ts=0.5).tau[0, 0] == 40.0
    assert RecursiveLeastSquares(5, Ts=0.5).current_lambda()[0] == 1 - 1 / 40
    np.testing.assert_array_equal(
        rls(Phi, y, Ts=0.5).theta, rls(Phi, y, ForgettingSchedule(Ts=0.5)).theta
    )
    assert rls(Phi, y, ForgettingSchedule(Ts=0.5), Ts=0.5).tau[0, 0] == 40.0
    with pytest.raises(
        ValueError, match=_msg("forgetting.Ts = 0.5 differs from the loop's Ts = 0.25")
    ):
        rls(Phi, y, ForgettingSchedule(Ts=0.5), Ts=0.25)
    with pytest.raises(ValueError, match=_msg("Ts must be finite and > 0, got 0.0")):
        rls(Phi, y, Ts=0.0)
    with pytest.raises(ValueError, match=_msg("Ts must be finite and > 0, got -1")):
        RecursiveLeastSquares(5, forgetting=0.9, Ts=-1)  # checked even when not needed
    # a constant lambda has no times: no Ts needed
    assert rls(Phi, y, 0.9).tau[0, 0] == pytest.approx(10.0)
    # a schedule's one-sample check waits for its period, then applies
    with pytest.raises(ValueError, match=_msg("tau_f must exceed one sample (Ts), got 0.25")):
        ForgettingSchedule(tau_f=0.25).for_period(0.25)


def test_an_overflowing_recursion_is_refused_not_returned_as_nan():
    rng = np.random.default_rng(30)
    Phi, y = rng.standard_normal((2, 100, 3)), rng.standard_normal((2, 100))
    Phi[1] *= 1e160  # |phi|^2 p0 ~ 1e323: beyond the floating-point range
    y[1] *= 1e160
    text = (
        "Phi and y overflow the recursion in run(s) [1] (non-finite theta or P): "
        "rescale the regressors and outputs"
    )
    with pytest.raises(ValueError, match=_msg(text)):
        rls(Phi, y, 0.99)
    ok = rls(Phi[:1], y[:1], 0.99)  # the other run alone is fine
    assert np.isfinite(ok.theta).all() and np.isfinite(ok.P).all()
    # the step-wise filter refuses the step and keeps its state
    est = RecursiveLeastSquares(3, 2, forgetting=0.99)
    est.step(Phi[:, 0] * [[1.0], [1e-160]], y[:, 0] * [1.0, 1e-160])
    theta, P, k = est.theta.copy(), est.P.copy(), est.k
    with pytest.raises(ValueError, match=_msg(text)):
        est.step(Phi[:, 1], y[:, 1])
    np.testing.assert_array_equal(est.theta, theta)
    np.testing.assert_array_equal(est.P, P)
    assert est.k == k


def test_complex_data_are_refused_not_cast():
    Phi, y = np.ones((10, 5)), np.ones(10)
    with pytest.raises(
        ValueError,
        match=_msg("Phi must be real numeric array-like (got complex values (complex128))"),
    ):
        rls(Phi + 1j, y, 0.9)
    with pytest.raises(
        ValueError,
        match=_msg("y must be real numeric array-like (got complex values (complex128))"),
    ):
        rls(Phi, y + 0j, 0.9)  # even with a zero imaginary part: the type is the error
    with pytest.raises(
        ValueError,
        match=_msg("phi must be real numeric array-like (got complex values (complex128))"),
    ):
        RecursiveLeastSquares(5, forgetting=0.9).step(Phi[:1] * 1j, y[:1])


def test_rls_result_equality_is_identity():
    res = rls(np.ones((10, 2)), np.ones(10), 0.9)
    again = rls(np.ones((10, 2)), np.ones(10), 0.9)
    assert res == res and res != again  # no "truth value of an array is ambiguous"
    assert len({res, again}) == 2  # hashable, by identity
    np.testing.assert_array_equal(res.theta, again.theta)  # the values: compare the arrays
