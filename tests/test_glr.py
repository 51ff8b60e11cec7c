"""Tests of the GLR scheme (fdi_repro.schemes.glr): its decisions on a few scenarios at small run
counts (the issue-18 targets in miniature), its configuration and the input it refuses, and
the registry entry.  Seeds: the issue-18 design stream (no held-out seed)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdi_repro.isolate.influence_matrix import UNKNOWN
from fdi_repro.loop.scenarios import parse_scenario, run_seed
from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.schemes import registry
from fdi_repro.schemes.base import SchemeResult
from fdi_repro.schemes.glr.calibration import oe_coeffs
from fdi_repro.schemes.glr.config import GLRConfig
from fdi_repro.schemes.glr.decision import chi2_quantile, decide, label_code
from fdi_repro.schemes.glr.model import GLRModel, fit_glr
from fdi_repro.schemes.glr.schedule import GLRExtras, run_glr
from fdi_repro.schemes.glr.scheme import GLRScheme

SEEDS = [run_seed(180_001, i) for i in range(3)]
LOOP = LoopConfig()
R, KP = 1, 2  # codes of R and Kp (config.parameters = ("R", "Kp"))


@pytest.fixture(scope="module")
def model() -> GLRModel:
    return fit_glr(simulate(LOOP, [20051]), LOOP)


def _run(spec: str, model: GLRModel):
    cfg = parse_scenario(spec).config(LOOP)
    out = run_glr(simulate(cfg, SEEDS), model, extras=True)
    assert isinstance(out, tuple)
    return out


def _k(t: float) -> int:
    return int(round(t / LOOP.Ts))


def test_nominal_runs_never_alarm(model):
    res, ext = _run("nominal", model)
    assert not res.fd.any() and not res.onset.any() and (res.fi == 0).all()
    assert not ext.saturated.any()
    assert np.isnan(res.magnitude).all()


@pytest.mark.parametrize(
    "spec, code, magnitude",
    [
        ("R*1.5", R, 0.5),
        ("Kp*0.75", -KP, -0.25),
        ("R*1.5@840~2", R, 0.5),  # a short ramp (a ramp hypothesis)
        ("R*0.6@840~30", -R, -0.4),  # a drift (sliding windows)
    ],
)
def test_single_faults_get_their_label_and_size(model, spec, code, magnitude):
    res, _ = _run(spec, model)
    kf = _k(840.0)
    assert not res.fd[:, :kf].any()  # no alarm before the fault
    on = np.argmax(res.onset, axis=1)
    assert res.onset.any(axis=1).all() and (on - kf < _k(10.0)).all()  # detected within 10 s
    after = on + _k(120.0)  # the correct label 120 s after the detection, and at the end
    assert all(res.fi[i, after[i]] == code for i in range(len(SEEDS)))
    assert (res.fi[:, -1] == code).all()
    np.testing.assert_allclose(res.magnitude[:, -1], magnitude, atol=0.03)
    # never a wrong confident label
    assert not np.isin(res.fi, [c for c in (R, -R, KP, -KP) if c != code]).any()


def test_a_parameter_without_a_signature_is_unknown(model):
    res, _ = _run("J*1.5", model)
    assert res.onset.any(axis=1).all()
    assert (res.fi[:, -1] == UNKNOWN).all()
    assert not np.isin(res.fi, [R, -R, KP, -KP]).any()


def test_an_intermittent_fault_is_cleared_and_the_second_one_named(model):
    res, ext = _run("R*1.5@300..360+Kp*0.6@560", model)
    # the alarm and the label cleared within 120 s of the end (360 s), before the second fault
    k_clear = _k(480.0)
    assert not res.fd[:, k_clear : _k(560.0)].any()
    assert (res.fi[:, k_clear : _k(560.0)] == 0).all()
    assert (res.onset.sum(axis=1) == 2).all()  # re-armed: two episodes
    assert (res.fi[:, -1] == -KP).all()  # the second fault, Kp down
    assert ext.g_plant.max() <= 2 * model.config.h + 1e-9  # bounded CUSUM


def test_joint_plant_and_controller_faults_are_a_multiple_fault(model):
    res, ext = _run("R*1.3@600+Kp*0.7@800", model)
    assert (res.fi[:, -1] == UNKNOWN).all()
    np.testing.assert_array_equal(ext.multi[:, -1], np.tile([R, -KP], (len(SEEDS), 1)))


def test_the_decision_tests_against_scipy():
    from scipy import stats

    cfg = GLRConfig()
    assert chi2_quantile(5, 1e-3) == pytest.approx(stats.chi2.isf(1e-3, 5))
    s2, n = 2.0, 200
    gen = s2 * (n - 6)  # a generic fit at its expected level
    ok = decide(gen + 2 * s2 * 40, gen, gen + s2 * 1.0, n, 6, 1, s2, cfg, cfg.h)
    assert ok == (True, True, True)
    bad_p = decide(gen + 2 * s2 * 40, gen, gen + s2 * 30.0, n, 6, 1, s2, cfg, cfg.h)
    assert bad_p == (True, False, True)  # the parameter leaves 30 variances (> chi2_5(1e-3) 20.5)
    weak = decide(gen + 2 * s2 * 10, gen, gen, n, 6, 1, s2, cfg, cfg.h)
    assert weak[2] is False  # evidence 10 < h = ln(1e8)
    # a sliding window is tested at the larger level alpha_b (chi2_5: 15.1 instead of 20.5):
    # 18 variances left pass on a switch window, not on a sliding one; short windows likewise
    assert decide(gen + 1e3, gen, gen + 18 * s2, n, 6, 1, s2, cfg, cfg.h, "S")[1]
    assert not decide(gen + 1e3, gen, gen + 18 * s2, n, 6, 1, s2, cfg, cfg.h, "B")[1]
    assert not decide(gen + 1e3, gen, gen + 18 * s2, 50, 6, 1, s2, cfg, cfg.h, "S")[1]
    assert (label_code(0, 1.5), label_code(1, 0.5)) == (1, -2)


def test_oe_coefficients_of_a_state_space_model_against_its_transfer_function():
    from scipy.signal import ss2tf

    Ad = np.array([[0.9, 0.05], [-0.1, 0.7]])
    Bd = np.array([0.05, 0.1])
    C = np.array([1.0, 0.5])
    num, den = ss2tf(Ad, Bd[:, None], C[None], np.zeros((1, 1)))
    f1, f2, b0, b1 = oe_coeffs(Ad, Bd, C)
    np.testing.assert_allclose([1.0, f1, f2], den, rtol=1e-12)
    np.testing.assert_allclose([b0, b1], num[0, 1:], rtol=1e-12)


def test_the_registry_entry_and_a_signature_free_configuration(model):
    s = registry.get("glr")
    assert isinstance(s, GLRScheme) and s.isolates and s.statistic is None
    rec = simulate(parse_scenario("R*1.5").config(LOOP), SEEDS[:1])
    res = s.run(rec, model)
    assert isinstance(res, SchemeResult) and res.scheme == "glr" and res.names == ("R", "Kp")
    assert not isinstance(run_glr(rec, model), tuple)
    assert isinstance(run_glr(rec, model, extras=True)[1], GLRExtras)
    assert math.isclose(model.config.h, math.log(1e8))
    assert model.config.plant_parameters == ("R",) and model.ctrl_params == ("Kp",)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"alpha": 2.0}, "alpha"),
        ({"alpha_gen": 0.0}, "alpha_gen"),
        ({"rho_p": 0.5}, "rho_p"),
        ({"arl0": -1.0}, "arl0"),
        ({"n_iter": 0}, "n_iter"),
        ({"parameters": ()}, "parameters"),
        ({"parameters": ("R", "R")}, "parameters"),
        ({"parameters": "R"}, "parameters"),
        ({"windows_b_s": ()}, "windows_b_s"),
        ({"ramps": (0,)}, "ramps"),
        ({"detect_model_var": 1}, "detect_model_var"),
        ({"off_level": 1.5}, "off_level"),
        ({"tol": float("nan")}, "tol"),
    ],
)
def test_a_bad_configuration_names_its_field(kwargs, name):
    with pytest.raises(ValueError, match=name):
        GLRConfig(**kwargs)


def test_bad_input_names_the_argument(model):
    training = simulate(LOOP, [20051])
    with pytest.raises(ValueError, match="config.parameters"):
        fit_glr(training, LOOP, GLRConfig(parameters=("Q", "Kp")))
    with pytest.raises(ValueError, match="training must be fault-free"):
        fit_glr(simulate(parse_scenario("R*1.5").config(LOOP), [1]), LOOP)
    with pytest.raises(ValueError, match="training must be a SimRecord"):
        fit_glr(np.zeros(3), LOOP)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="loop must be a LoopConfig"):
        fit_glr(training, "loop")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="config must be a GLRConfig"):
        fit_glr(training, LOOP, {"alpha": 1e-3})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="loop.Ts"):
        fit_glr(training, LoopConfig(Ts=0.5))
    with pytest.raises(ValueError, match="model must be a GLRModel"):
        run_glr(training, "model")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="records must be a SimRecord"):
        run_glr(training.y, model)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="records.Ts"):
        run_glr(simulate(LoopConfig(Ts=0.5, duration=100.0), [1]), model)
    with pytest.raises(ValueError, match="records must be longer than the arming time"):
        run_glr(simulate(LoopConfig(duration=30.0), [1]), model)
    with pytest.raises(ValueError, match="config must be a GLRConfig"):
        GLRScheme(config="fast")  # type: ignore[arg-type]
