"""How Omega is obtained (fdi_repro.isolate.influence): the named readings, the exact asymptotic LS
projection of the linear loop against long simulated records, and the RLS steady states."""

from dataclasses import replace

import numpy as np
import pytest

from fdi_repro.ident.arx import ARXOrder, fit_arx
from fdi_repro.isolate.influence import (
    INFLUENCE_READINGS,
    InfluenceSpec,
    asymptotic_influence,
    asymptotic_theta,
    influence_for,
    influence_spec,
    influence_study,
    rls_steady_influence,
)
from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.studies.experiments import setup

# a low operating point keeps the actuator far from its limits: the simulated loop is linear
LINEAR = LoopConfig(reference=0.25)


def _angle(a, b):
    c = np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.degrees(np.arccos(np.clip(c, -1, 1))))


@pytest.mark.parametrize("order", [ARXOrder(), ARXOrder(2, 2, 6), ARXOrder(4, 3, 5)])
def test_asymptotic_theta_is_the_limit_of_batch_least_squares(order):
    long = replace(LINEAR, duration=30000.0)
    seeds = list(range(100, 116))
    rec = simulate(long, seeds)
    k0 = 300  # the initial transient of a steady start is nil
    fits = np.array([fit_arx(rec.y[i, k0:], rec.r[i, k0:], order) for i in range(len(seeds))])
    sem = fits.std(axis=0, ddof=1) / np.sqrt(len(seeds))
    got = asymptotic_theta(LINEAR, order)
    assert got.shape == (order.n_params,)
    # within 4 standard errors of the mean of 16 independent fits (each 90 000 samples)
    np.testing.assert_array_less(np.abs(fits.mean(axis=0) - got), 4 * sem)
    # the static-gain constraint of a loop with integral action, A(1) = B(1), nearly holds
    # (the intercept-free fit must reproduce the DC level r0 as well as the fluctuations)
    assert 1 + got[: order.na].sum() == pytest.approx(got[order.na :].sum(), rel=1e-3)


def test_asymptotic_influence_is_the_derivative_the_simulation_estimates():
    exact = asymptotic_influence(LoopConfig(), ("R", "Kp"))
    sim = influence_study(LoopConfig(), ("R", "Kp"), factors=()).central
    for j in range(2):
        assert _angle(exact.Omega[:, j], sim.Omega[:, j]) < 2.0
        assert np.linalg.norm(exact.Omega[:, j]) == pytest.approx(
            np.linalg.norm(sim.Omega[:, j]), rel=0.03
        )
    # the step does not matter for an exact map
    fine = asymptotic_influence(LoopConfig(), ("R",), step=1e-5).Omega[:, 0]
    np.testing.assert_allclose(fine, exact.Omega[:, 0], rtol=1e-4, atol=1e-8)


def test_asymptotic_theta_refuses_an_unstable_loop():
    with pytest.raises(ValueError, match="^config: the linear closed loop is unstable"):
        asymptotic_theta(LoopConfig().scaled("R", 0.5))


def test_rls_steady_chord_is_near_the_secant_of_the_same_size():
    rls = rls_steady_influence(LoopConfig(), ("R", "Kp"), 1.5)
    sec = influence_study(LoopConfig(), ("R", "Kp"), factors=(1.5,)).secant["1.5"]
    for j in range(2):
        assert _angle(rls.Omega[:, j], sec.Omega[:, j]) < 5.0
        assert np.linalg.norm(rls.Omega[:, j]) / np.linalg.norm(sec.Omega[:, j]) == pytest.approx(
            1.0, abs=0.1
        )


def test_named_readings_and_specs():
    assert set(INFLUENCE_READINGS) >= {"central", "secant-1.5", "secant-0.5"}
    for name, spec in INFLUENCE_READINGS.items():
        assert spec.label == name
        assert influence_spec(name) is spec
    own = influence_spec("secant-fault")
    assert own.depends_on_fault and own.for_fault(0.5) == INFLUENCE_READINGS["secant-0.5"]
    assert InfluenceSpec("central", step=0.2).label == "central h=0.2"
    with pytest.raises(ValueError, match="^influence must be an InfluenceSpec or one of"):
        influence_spec("secant-2")
    with pytest.raises(ValueError, match="^factor is required"):
        InfluenceSpec("secant")
    with pytest.raises(ValueError, match="^step must be in"):
        InfluenceSpec("central", step=1.5)
    with pytest.raises(ValueError, match="^method must be one of"):
        InfluenceSpec("spline")
    with pytest.raises(ValueError, match="^influence 'secant-fault' depends on the fault"):
        influence_for("secant-fault")


def test_setup_takes_a_spec_or_a_name_and_refuses_an_oracle():
    s = setup(influence=InfluenceSpec("asymptotic"))
    np.testing.assert_allclose(s.imx.Omega, asymptotic_influence().Omega)
    np.testing.assert_array_equal(s.imx.theta_nom, s.nominal.theta_nom)
    old = setup(influence="secant-0.5")
    np.testing.assert_array_equal(old.imx.Omega, old.influence.secant["0.5"].Omega)
    with pytest.raises(ValueError, match="^influence 'secant-fault' depends on the fault's size"):
        setup(influence="secant-fault")
    # theta_nom read as the batch-LS fit: the isolation's reference, not the detector's
    b = setup(theta_nom="batch-ls")
    np.testing.assert_array_equal(b.nominal.theta_nom, b.influence.theta_nom)
    np.testing.assert_array_equal(b.nominal.pca.mean, old.nominal.pca.mean)
    with pytest.raises(ValueError, match="^theta_nom must be one of"):
        setup(theta_nom="median")
