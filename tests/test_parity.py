"""Tests for fdi_repro.ident.parity (controller parity residual)."""

from __future__ import annotations

import numpy as np
import pytest

from fdi_repro.ident.parity import (
    DEFAULT_SIGMA_FLOOR,
    ControllerModel,
    controller_residual,
    fit_controller,
)
from fdi_repro.loop.simulation import Fault, LoopConfig, simulate

CFG = LoopConfig(duration=300.0)
FAULT_T = 150.0


@pytest.fixture(scope="module")
def model():
    rec = simulate(CFG, [3])
    return fit_controller(rec.r, rec.y, rec.u)


def test_fit_recovers_the_pi_gains(model):
    c = CFG.controller
    assert model.Kp == pytest.approx(c.Kp, rel=1e-10)
    assert model.ki == pytest.approx(c.Kp * CFG.Ts / c.Ti, rel=1e-10)
    assert model.sigma == DEFAULT_SIGMA_FLOOR  # the exact residual is below the floor


@pytest.mark.parametrize(
    "param, factor", [("R", 1.5), ("J", 1.5), ("sensor_gain", 0.9), ("R", 0.5)]
)
def test_plant_and_sensor_faults_leave_the_residual_at_zero(model, param, factor):
    rec = simulate(CFG.with_fault(param, factor, FAULT_T), [4])
    eps, psi, valid = controller_residual(rec.r, rec.y, rec.u, model)
    assert valid[0, 1:].mean() > 0.8
    assert np.max(np.abs(eps[valid])) < 1e-12


@pytest.mark.parametrize("factor", [1.1, 0.75, 0.5])
def test_kp_fault_gives_its_signature_exactly(model, factor):
    rec = simulate(CFG.with_fault("Kp", factor, FAULT_T), [5])
    eps, psi, valid = controller_residual(rec.r, rec.y, rec.u, model)
    kf = CFG.fault_step(Fault("Kp", factor, FAULT_T))
    assert np.max(np.abs(eps[0, :kf][valid[0, :kf]])) < 1e-12
    v = valid[0, kf + 1 :]
    np.testing.assert_allclose(
        eps[0, kf + 1 :][v], (factor - 1) * psi[0, kf + 1 :][v], rtol=0, atol=1e-12
    )
    # the switch sample: the integral term still carries the old gain
    e = rec.r - rec.y
    assert eps[0, kf] == pytest.approx((factor - 1) * model.Kp * e[0, kf], abs=1e-12)


def test_saturated_samples_are_excluded(model):
    rec = simulate(CFG.with_fault("R", 0.5, FAULT_T), [6])  # the loop oscillates into u = 0
    eps, psi, valid = controller_residual(rec.r, rec.y, rec.u, model)
    sat = (rec.u <= 0) | (rec.u >= 1)
    assert sat.any()
    bad = sat.copy()
    bad[:, 1:] |= sat[:, :-1]
    assert not np.any(valid & bad)
    assert np.all(eps[~valid] == 0) and np.all(psi[~valid] == 0)


def test_bad_input(model):
    z = np.zeros((1, 10))
    with pytest.raises(ValueError, match=r"^r, y and u must have the same shape"):
        controller_residual(z, z, np.zeros((1, 9)), model)
    with pytest.raises(ValueError, match=r"^r is too short"):
        controller_residual(z[:, :2], z[:, :2], z[:, :2], model)
    with pytest.raises(ValueError, match=r"^model must be a ControllerModel"):
        controller_residual(z, z, z, "pi")
    with pytest.raises(ValueError, match=r"^u: fewer than 10 unsaturated"):
        fit_controller(z, z, z)  # u = 0: at the limit everywhere
    with pytest.raises(ValueError, match=r"^sigma_floor"):
        fit_controller(z, z, z + 0.5, sigma_floor=0.0)
    with pytest.raises(ValueError, match=r"^u_min must be < u_max"):
        ControllerModel(1.0, 0.1, 1.0, 0.0, 1e-6)
    with pytest.raises(ValueError, match=r"^Kp"):
        ControllerModel(-1.0, 0.1, 0.0, 1.0, 1e-6)
