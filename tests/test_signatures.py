"""Tests for fdi_repro.isolate.signatures (switched fault signatures learned by simulation)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fdi_repro.ident.arx import regressor_matrix
from fdi_repro.ident.outputerror import PLANT_ORDER, oe_simulate
from fdi_repro.isolate.signatures import FaultFamily, fit_switched, learn_family, switched_response
from fdi_repro.loop.simulation import LoopConfig, simulate

LOOP = LoopConfig()
FACTORS = tuple(np.round(np.arange(0.6, 1.61, 0.1), 2))


@pytest.fixture(scope="module")
def family():
    return learn_family(LOOP, "R", FACTORS, duration=150.0, n_switch=8, horizon=40)


def _switch_record(factor, t=100.0, seed=77, noise=False):
    cfg = replace(LOOP, duration=200.0, noise_var=LOOP.noise_var if noise else 0.0)
    cfg = cfg.with_fault("R", factor, t)
    return cfg, simulate(cfg, [seed])


def test_family_reproduces_its_learning_switches(family):
    assert family.validation < 1e-3
    np.testing.assert_allclose(family.at(list(family.factors))[0], family.delta, atol=1e-12)
    d1, w1 = family.at([1.0])
    assert np.max(np.abs(d1)) < 1e-12 and np.max(np.abs(w1)) < 1e-8


@pytest.mark.parametrize("factor", [0.73, 1.23, 1.47])
def test_switched_response_predicts_an_unseen_switch(family, factor):
    """Off-grid size, other seed and time: the interpolated template predicts the noise-free
    output difference after the fault."""
    cfg, rec = _switch_record(factor)
    yhat = oe_simulate(family.theta_ref, rec.u, y0=rec.y[:, 0])
    r0 = (rec.y - yhat)[0]
    phi = regressor_matrix(yhat, rec.u, PLANT_ORDER)[0]
    k0 = cfg.fault_step(cfg.faults[0])
    resp = switched_response(phi, k0, k0 + 60, family, family.theta_ref, [factor])[0]
    target = r0[k0 : k0 + 61]
    assert abs(r0[k0]) < 1e-12  # the switch sample's output is unaffected
    assert np.max(np.abs(resp - target)) < 2e-3 * np.max(np.abs(target))


def test_learned_first_step_is_needed(family):
    """An ARX-style start (first step = phi . delta) misses the switch transient."""
    cfg, rec = _switch_record(1.3)
    yhat = oe_simulate(family.theta_ref, rec.u, y0=rec.y[:, 0])
    r0 = (rec.y - yhat)[0]
    phi = regressor_matrix(yhat, rec.u, PLANT_ORDER)[0]
    k0 = cfg.fault_step(cfg.faults[0])
    naive = replace(family, first=family.delta[:, None, :].copy())
    good = switched_response(phi, k0, k0 + 30, family, family.theta_ref, [1.3])[0]
    bad = switched_response(phi, k0, k0 + 30, naive, family.theta_ref, [1.3])[0]
    target = r0[k0 : k0 + 31]
    assert np.max(np.abs(bad - target)) > 20 * np.max(np.abs(good - target))


def test_fit_recovers_size_and_switch_in_noise(family):
    cfg, rec = _switch_record(1.23, noise=True, seed=78)
    yhat = oe_simulate(family.theta_ref, rec.u, y0=rec.y[:, 0])
    r0 = (rec.y - yhat)[0]
    phi = regressor_matrix(yhat, rec.u, PLANT_ORDER)[0]
    k0 = cfg.fault_step(cfg.faults[0])
    grid = np.arange(0.6, 1.6001, 0.01)
    fit = fit_switched(
        r0, phi, (k0 - 3, k0 + 60), np.arange(k0 - 3, k0 + 3), family, family.theta_ref, grid
    )
    assert fit.t0 == k0
    assert fit.gamma == pytest.approx(1.23, abs=2e-3)
    s2 = LOOP.noise_var
    assert fit.rss / s2 == pytest.approx(fit.n, rel=0.5)
    assert fit.rss_nominal / s2 > 1e4 * fit.n


def test_bad_input(family):
    phi = np.zeros((50, 4))
    r0 = np.zeros(50)
    grid = np.linspace(0.7, 1.3, 7)
    with pytest.raises(ValueError, match=r"^gamma must lie in"):
        family.at([0.1])
    with pytest.raises(ValueError, match=r"^theta0 must have 4"):
        family.hypotheses(np.zeros(3), [1.0])
    with pytest.raises(ValueError, match=r"^phi must have shape"):
        fit_switched(r0, np.zeros((50, 3)), (0, 10), [2], family, family.theta_ref, grid)
    with pytest.raises(ValueError, match=r"^span must satisfy"):
        fit_switched(r0, phi, (10, 5), [7], family, family.theta_ref, grid)
    with pytest.raises(ValueError, match=r"^t0_candidates must lie"):
        fit_switched(r0, phi, (10, 20), [5], family, family.theta_ref, grid)
    with pytest.raises(ValueError, match=r"^t0_candidates must be"):
        fit_switched(r0, phi, (10, 20), [11.5], family, family.theta_ref, grid)
    with pytest.raises(ValueError, match=r"^grid must hold"):
        fit_switched(r0, phi, (10, 20), [12], family, family.theta_ref, grid[::-1])
    with pytest.raises(ValueError, match=r"^family must be"):
        fit_switched(r0, phi, (10, 20), [12], "R", family.theta_ref, grid)
    with pytest.raises(ValueError, match=r"^k_end must be <"):
        switched_response(phi, 10, 50, family, family.theta_ref, [1.0])
    with pytest.raises(ValueError, match=r"^parameter must be one of"):
        learn_family(LOOP, "X")
    with pytest.raises(ValueError, match=r"^factors must be >= 4"):
        FaultFamily(
            "R",
            np.array([0.9, 1.0, 1.1]),
            PLANT_ORDER,
            np.zeros((3, 4)),
            np.zeros((3, 1, 4)),
            np.zeros(4),
        )
    with pytest.raises(ValueError, match=r"^delta and first must have"):
        FaultFamily(
            "R",
            np.array([0.8, 0.9, 1.0, 1.1]),
            PLANT_ORDER,
            np.zeros((3, 4)),
            np.zeros((4, 1, 4)),
            np.zeros(4),
        )


def test_fast_single_size_evaluation_is_the_spline(family):
    for g in (0.6, 0.6437, 1.0, 1.2345, 1.6):
        F1, D1, W1 = family._hypothesis(family.theta_ref, g)
        F2, D2, W2 = family.hypotheses(family.theta_ref, [g])
        np.testing.assert_allclose(D1, D2, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(W1, W2, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(F1, F2, rtol=1e-12, atol=1e-15)
