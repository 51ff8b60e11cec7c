"""End-to-end tests of the structured scheme (fdi_repro.schemes.structured) and the scheme
interface."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fdi_repro.isolate.influence_matrix import UNKNOWN
from fdi_repro.isolate.signatures import learn_family
from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.schemes.base import SchemeResult
from fdi_repro.schemes.structured import (
    StructuredConfig,
    StructuredModel,
    fit_structured,
    run_structured,
)

LOOP = LoopConfig(duration=500.0)
T_FAULT = 300.0
CASES = {  # scenario -> expected isolation code after the fault
    ("R", 1.25): 1,
    ("R", 0.75): -1,
    ("Kp", 1.5): 2,
    ("Kp", 0.75): -2,
    ("J", 1.5): UNKNOWN,
    ("sensor_gain", 0.9): UNKNOWN,
}


@pytest.fixture(scope="module")
def model():
    fam = learn_family(
        LoopConfig(),
        "R",
        tuple(np.round(np.arange(0.6, 1.61, 0.1), 2)),
        duration=150.0,
        n_switch=8,
        horizon=40,
    )
    return fit_structured(simulate(LoopConfig(), [20051]), LoopConfig(), family=fam)


@pytest.fixture(scope="module")
def results(model):
    cfgs = [LOOP] + [LOOP.with_fault(p, f, T_FAULT) for p, f in CASES]
    seeds = [11, 12]
    rec = simulate([c for c in cfgs for _ in seeds], seeds * len(cfgs))
    return rec, run_structured(rec, model)


def test_fault_free_runs_raise_no_alarm(results):
    rec, res = results
    assert not res.onset[:2].any() and not res.fd[:2].any()
    assert np.all(res.fi[:2] == 0)


def test_every_fault_is_detected_and_isolated(results, model):
    rec, res = results
    kf = LOOP.fault_step(rec.configs[2].faults[0])
    nd = model.decision_delay
    for j, (key, code) in enumerate(CASES.items()):
        for i in (2 + 2 * j, 3 + 2 * j):
            on = np.flatnonzero(res.onset[i])
            assert on.size == 1 and kf <= on[0] <= kf + 30, key
            assert np.all(res.fi[i, on[0] : on[0] + nd] == 0), key  # "not yet" first
            assert res.fi[i, -1] == code, key
            assert np.all(res.fi[i, on[0] + 4 * nd :] == code), key  # held
            if code != UNKNOWN:
                assert res.magnitude[i, -1] == pytest.approx(key[1] - 1, abs=0.02), key


def test_nearest_mode_names_unknown_faults(model, results):
    rec, _ = results
    near = replace(model, config=replace(model.config, isolation="nearest"))
    res = run_structured(rec, near)
    j = list(CASES).index(("J", 1.5))
    assert res.fi[2 + 2 * j, -1] in (1, -1)


def test_without_the_controller_channel_kp_faults_are_missed(model, results):
    rec, _ = results
    res = run_structured(rec, replace(model, config=replace(model.config, channels=("plant",))))
    j = list(CASES).index(("Kp", 1.5))
    assert not res.onset[2 + 2 * j].any()


def test_decision_delay_is_one_plant_time_constant(model):
    """The default delay is one time constant of the plant's slow pole, in samples: that of the
    physical motor (its state matrix, 3.9 s), not only of the identified model."""
    loop = LoopConfig()
    A, _, _ = loop.plant.state_space()
    tau = -1.0 / np.max(np.linalg.eigvals(A).real)  # [s], the slow mode of eq. (15)
    assert 3.5 < tau < 4.5
    assert model.decision_delay == int(np.ceil(tau / loop.Ts))  # 12 samples
    assert replace(model, config=replace(model.config, decision_delay=5)).decision_delay == 5


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(rho=1.0), "rho must be > 1"),
        (dict(arl0=0.5), "arl0 must be > 1"),
        (dict(decision_delay=0), "decision_delay"),
        (dict(alpha=1.5), "alpha"),
        (dict(tolerance=-1.0), "tolerance"),
        (dict(channels=("plant", "sensor")), "channels: unknown channel"),
        (dict(isolation="angle"), "isolation must be one of"),
    ],
)
def test_config_bad_input(kwargs, match):
    with pytest.raises(ValueError, match="^" + match):
        StructuredConfig(**kwargs)


def test_run_bad_input(model, results):
    rec, _ = results
    with pytest.raises(ValueError, match=r"^record must be a SimRecord"):
        run_structured(rec.y, model)
    with pytest.raises(ValueError, match=r"^model must be a StructuredModel"):
        run_structured(rec, "model")
    with pytest.raises(ValueError, match=r"^training must be fault-free"):
        fit_structured(rec, LoopConfig(), family=model.family)
    with pytest.raises(ValueError, match=r"^oe must be an OEModel"):
        StructuredModel(
            oe=None, controller=model.controller, family=model.family, config=model.config
        )


def test_scheme_result_validation():
    z = np.zeros((1, 4), dtype=bool)
    ok = dict(
        fd=z,
        onset=z,
        fi=np.zeros((1, 4), dtype=np.int64),
        magnitude=np.zeros((1, 4)),
        names=("R",),
        Ts=1.0,
        cost_s=0.0,
        scheme="x",
    )
    SchemeResult(**ok)
    with pytest.raises(ValueError, match=r"^fi: codes must be"):
        SchemeResult(**{**ok, "fi": np.full((1, 4), 2)})
    SchemeResult(**{**ok, "fi": np.full((1, 4), UNKNOWN)})
    with pytest.raises(ValueError, match=r"^onset must have the shape"):
        SchemeResult(**{**ok, "onset": np.zeros((1, 3), dtype=bool)})
    with pytest.raises(ValueError, match=r"^fd must be a bool"):
        SchemeResult(**{**ok, "fd": np.zeros((1, 4))})
    with pytest.raises(ValueError, match=r"^fi must hold integer"):
        SchemeResult(**{**ok, "fi": np.zeros((1, 4))})


def test_signals_for_figures(model, results):
    from fdi_repro.schemes.structured import structured_signals

    rec, res = results
    sig = structured_signals(rec.run(0), model)
    assert abs(np.std(sig["r0"][0, 200:]) - 1.0) < 0.1  # white, unit after scaling
    assert np.all(sig["g_plant"] < sig["threshold"])
    j = list(CASES).index(("R", 1.25))
    sig = structured_signals(rec.run(2 + 2 * j), model)
    on = np.flatnonzero(res.onset[2 + 2 * j])[0]
    assert sig["g_plant"][0, on] >= sig["threshold"] > sig["g_plant"][0, on - 1]


def test_ablation_models_take_away_one_ingredient_each():
    from fdi_repro.loop.simulation import LoopConfig, simulate
    from fdi_repro.schemes.structured import ABLATIONS, ablation_models, fit_structured

    base = fit_structured(simulate(LoopConfig(), [20051]))
    ab = ablation_models(base)
    assert set(ab) == set(ABLATIONS)
    assert ab["structured-no-controller"].config.channels == ("plant",)
    assert ab["structured-no-plant"].config.channels == ("controller",)
    assert ab["structured-no-wait"].decision_delay == 1 and base.decision_delay > 1
    assert ab["structured-no-tolerance"].config.tolerance == 0.0
    # the tangent family is linear in gamma - 1 and agrees with the family near gamma = 1
    fam, tan = base.family, ab["structured-linear-template"].family
    d1, _ = fam.at([1.02])
    t1, _ = tan.at([1.02])
    np.testing.assert_allclose(t1, d1, rtol=0.05, atol=1e-9 * np.abs(d1).max())
    t2, _ = tan.at([1.5])
    t3, _ = tan.at([1.25])
    np.testing.assert_allclose(t2, 2 * t3, rtol=1e-9, atol=1e-12)
    with pytest.raises(ValueError, match=r"^base must be a StructuredModel"):
        ablation_models("model")
