"""Tests for fdi_repro.ident.outputerror (OE model: Steiglitz-McBride, simulation, residual)."""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy.signal import lfilter

from fdi_repro.ident.arx import ARXOrder, fit_arx
from fdi_repro.ident.outputerror import (
    PLANT_ORDER,
    OEModel,
    fit_oe,
    oe_filter,
    oe_simulate,
    steiglitz_mcbride,
)
from fdi_repro.loop.plant import motor_tf
from fdi_repro.loop.simulation import LoopConfig, simulate

ORDER = ARXOrder(2, 2, 3)
THETA = np.array([-1.5, 0.6, 0.5, 0.3])  # F = 1 - 1.5 q^-1 + 0.6 q^-2 (poles 0.75 +- 0.19j)


def _records(n_runs=3, K=4000, noise=0.02, seed=0):
    rng = np.random.default_rng(seed)
    u = 1.0 + lfilter([1.0], [1.0, -0.5], rng.standard_normal((n_runs, K)), axis=-1)
    y0 = oe_simulate(THETA, u, ORDER)
    return y0 + noise * rng.standard_normal(u.shape), u, y0


def _direct(theta, u, order):
    """Plain difference-equation oracle of the OE output from steady state."""
    f, b = theta[: order.na], theta[order.na :]
    g = b.sum() / (1.0 + f.sum())
    K = u.shape[0]
    y = np.empty(K)
    for k in range(K):
        acc = 0.0
        for i in range(1, order.na + 1):
            acc -= f[i - 1] * (y[k - i] if k - i >= 0 else g * u[0])
        for j in range(order.nb):
            lag = k - order.nk - j
            acc += b[j] * (u[lag] if lag >= 0 else u[0])
        y[k] = acc
    return y


def test_simulation_matches_difference_equation():
    rng = np.random.default_rng(1)
    u = 0.5 + 0.1 * rng.standard_normal(200)
    np.testing.assert_allclose(
        oe_simulate(THETA, u[None], ORDER)[0], _direct(THETA, u, ORDER), rtol=0, atol=1e-12
    )


def test_filter_starts_at_steady_state():
    x = np.full((2, 50), 3.0)
    np.testing.assert_allclose(oe_filter([0.2], [1.0, -0.8], x), 3.0, rtol=0, atol=1e-12)


def test_steiglitz_mcbride_is_consistent_where_arx_is_biased():
    y, u, _ = _records(noise=0.5)
    theta, it = steiglitz_mcbride(y, u, ORDER)
    arx = fit_arx(y, u, ORDER).mean(axis=0)
    err_sm = np.max(np.abs(theta - THETA))
    err_arx = np.max(np.abs(arx - THETA))
    assert err_sm < 0.02
    assert err_arx > 5 * err_sm
    assert 1 <= it < 100


def test_noise_free_data_give_exact_model_and_zero_residual():
    _, u, y0 = _records(noise=0.0)
    m = fit_oe(y0, u, ORDER)
    np.testing.assert_allclose(m.theta, THETA, atol=1e-8)
    r, _ = m.residual(y0, u)
    assert np.max(np.abs(r)) < 1e-8


def test_residual_is_white_with_the_noise_level():
    y, u, _ = _records(noise=0.02)
    m = fit_oe(y, u, ORDER)
    r, _ = m.residual(y, u)
    r = r[:, 100:]
    assert m.sigma == pytest.approx(0.02, rel=0.05)
    rho1 = np.mean(r[:, 1:] * r[:, :-1]) / np.mean(r * r)
    assert abs(rho1) < 0.05


def test_loop_plant_model_has_the_motor_poles():
    """The OE fit of the simulated loop's u -> y has the poles of the ZOH motor (python-control)."""
    cfg = LoopConfig()
    rec = simulate(cfg, [20051])
    m = fit_oe(rec.y, rec.u)
    assert m.order == PLANT_ORDER
    exact = np.sort(np.abs(control.poles(control.c2d(motor_tf(cfg.motor), cfg.Ts, "zoh"))))
    est = np.sort(np.abs(np.roots(np.r_[1.0, m.theta[:2]])))
    np.testing.assert_allclose(est, exact, atol=0.03)
    assert m.sigma == pytest.approx(np.sqrt(cfg.noise_var), rel=0.05)
    # static gain u -> y: Ks * motor dc gain
    gain = m.theta[2:].sum() / (1 + m.theta[:2].sum())
    assert gain == pytest.approx(cfg.sensor_gain * cfg.motor.dc_gain, rel=2e-3)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(order="ARX"), "order"),
        (dict(y=np.zeros((2, 10)), u=np.zeros((2, 11))), "y and u must have the same shape"),
        (dict(y=np.zeros(10), u=np.zeros(10)), "y is too short"),
        (dict(max_iter=0), "max_iter"),
        (dict(tol=-1.0), "tol"),
        (dict(y=np.full(500, np.nan), u=np.zeros(500)), "y contains NaN"),
    ],
)
def test_steiglitz_mcbride_bad_input(kwargs, match):
    y, u, _ = _records(n_runs=1, K=500)
    args = dict(y=y, u=u, order=ORDER)
    args.update(kwargs)
    with pytest.raises(ValueError, match="^" + match):
        steiglitz_mcbride(**args)


def test_steiglitz_mcbride_reports_non_convergence():
    y, u, _ = _records(n_runs=1, K=500)
    with pytest.raises(ValueError, match=r"^max_iter"):
        steiglitz_mcbride(y, u, ORDER, max_iter=1, tol=1e-15)


def test_oe_model_bad_input():
    with pytest.raises(ValueError, match=r"^theta must have 4"):
        OEModel(ORDER, np.zeros(3), 1.0, 10, 1)
    with pytest.raises(ValueError, match=r"^sigma"):
        OEModel(ORDER, THETA, 0.0, 10, 1)
    with pytest.raises(ValueError, match=r"^theta must have 4"):
        oe_simulate(np.zeros(5), np.zeros((1, 10)), ORDER)
    m = OEModel(ORDER, THETA, 1.0, 10, 1)
    with pytest.raises(ValueError, match=r"^y and u must have the same shape"):
        m.residual(np.zeros((1, 9)), np.zeros((1, 10)))


def test_low_snr_falls_back_to_the_prediction_error_fit():
    """At a low signal-to-noise ratio the Steiglitz-McBride iteration may not settle; the
    simulation-error minimum is then used, and it is the least-squares optimum."""
    y, u, _ = _records(n_runs=1, K=3000, noise=3.0, seed=5)
    m = fit_oe(y, u, ORDER, max_iter=3)
    assert m.iterations == 3
    np.testing.assert_allclose(m.theta, THETA, atol=0.15)
    from scipy.optimize import approx_fprime

    k0 = y.shape[-1] - m.n_samples

    def cost(th):
        return np.mean((y - oe_simulate(th, u, ORDER, y[..., 0]))[..., k0:] ** 2)

    grad = approx_fprime(m.theta, cost, 1e-7)
    assert np.max(np.abs(grad)) < 1e-2 * cost(m.theta)
