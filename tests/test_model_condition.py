"""The ``model=`` condition of the scenario grammar (fdi_repro.loop.conditions): schemes fitted on
a model whose parameters are off, the true loop unchanged; and its Monte Carlo plumbing
(fdi_repro.studies.montecarlo: one set of models per model condition, chunks that never mix
them, no rows for a scheme that cannot be built on a model, the ROC from the true model only)."""

import numpy as np
import pytest

from fdi_repro.loop.conditions import Conditions
from fdi_repro.loop.scenarios import parse_scenario
from fdi_repro.loop.simulation import LoopConfig
from fdi_repro.loop.suites import read_suite
from fdi_repro.studies import montecarlo as mc

WRONG = "Km*1.1:Kb*0.9:L*1.1:R*0.9:J*1.1:Kf*0.9"
#: a wrong model the structured scheme can be built on (its signatures need u_ss < 1)
LOW = "Km*1.1:R*0.9"


def test_the_model_condition_reads_back_and_leaves_the_true_loop_alone():
    s = parse_scenario(f"R*0.5@840,noise*3,model={WRONG}")
    assert s.conditions.model == (
        ("Km", 1.1),
        ("Kb", 0.9),
        ("L", 1.1),
        ("R", 0.9),
        ("J", 1.1),
        ("Kf", 0.9),
    )
    assert s.spec == f"R*0.5@840,noise*3,model={WRONG}"
    assert parse_scenario(s.spec) == s
    base = LoopConfig()
    # the records: the true loop (only the noise condition applies)
    assert s.config(base).motor == base.motor
    assert s.config(base).noise_var == 3 * base.noise_var
    # the model: each factor applied to the base's nominal value, exactly
    m = s.conditions.model_loop(base).motor
    assert (m.Km, m.Kb, m.R) == (base.motor.Km * 1.1, base.motor.Kb * 0.9, base.motor.R * 0.9)
    # a loop parameter as well; no model condition: the nominal base itself
    assert parse_scenario("nominal,model=Kp*1.2").conditions.model_loop(base).controller.Kp == (
        base.controller.Kp * 1.2
    )
    assert Conditions().model_loop(base) == base.nominal()
    assert parse_scenario("nominal,model=R*1.1").config(base) == base


@pytest.mark.parametrize(
    "spec, part",
    [
        ("R*1.5,model=Q*1.1", "unknown parameter 'Q'"),
        ("R*1.5,model=R*0", "model factor of R must be > 0"),
        ("R*1.5,model=R*-1", "model factor of R must be > 0"),
        ("R*1.5,model=R*1.1:R*1.2", "a parameter given twice"),
        ("R*1.5,model=R", "bad model term 'R'"),
        ("R*1.5,model=R*x", "bad model factor of R 'x'"),
        ("R*1.5,model=R*1.1,model=J*1.1", "given twice"),
    ],
)
def test_a_bad_model_condition_names_its_part(spec, part):
    with pytest.raises(ValueError, match="scenarios: ") as ex:
        parse_scenario(spec)
    assert part in str(ex.value)


def test_conditions_refuse_a_bad_model_tuple():
    with pytest.raises(ValueError, match="model must be a tuple"):
        Conditions(model="R*1.1")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="model: unknown parameter"):
        Conditions(model=(("Q", 1.1),))


def test_the_issue18_suites_read_with_their_seeds_and_model_conditions():
    seeds = {}
    for name in ("design", "validation", "test"):
        s = read_suite(f"suites/issue18-{name}.toml")
        seeds[name] = s.seed
        assert len({sc.name for sc in s.scenarios}) == len(s.scenarios)
        for sc in s.scenarios:
            sc.config(LoopConfig())  # every scenario can run
    assert len(set(seeds.values())) == 3  # disjoint seed streams
    test = read_suite("suites/issue18-test.toml").scenarios
    assert len(test) == 121
    assert sum(bool(sc.conditions.model) for sc in test) == 18


@pytest.fixture(scope="module")
def mismatch_result():
    scen = ["nominal", "R*1.5", f"R*1.5,model={LOW}", "nominal,model=R*0.9"]
    plan = mc.build_plan(scen, ["structured"])
    return plan, mc.run_montecarlo(2, seed=5, chunk_size=8, plan=plan)


def test_the_monte_carlo_fits_once_per_model_and_keeps_the_roc_true(mismatch_result):
    plan, res = mismatch_result
    assert set(plan.mismatched) == {
        (("Km", 1.1), ("R", 0.9)),
        (("R", 0.9),),
    }
    # the structured scheme's signatures come from the model: a wrong model, other signatures
    true_fam = plan.models["structured"].family
    wrong_fam = plan.models_for(plan.scenarios[2])["structured"].family
    assert not np.allclose(true_fam.delta, wrong_fam.delta)
    assert plan.models_for(plan.scenarios[1]) is plan.models
    # every scenario has its runs; the ROC only the true model's (chunks never mixed them)
    assert list(res.table["scenario"]) == [s.name for s in plan.scenarios for _ in range(2)]
    assert list(res.roc_scenario) == ["nominal"] * 2 + ["R*1.5"] * 2
    with pytest.raises(ValueError, match="share their model condition"):
        mc.run_chunk(plan, [1, 2], [0, 0], 5)


def test_a_scheme_that_cannot_be_built_on_a_model_has_no_rows():
    # the structured scheme's signatures on a model whose R is 10 % high: the R*1.5 loop of its
    # learning needs u_ss > 1 (outside the actuator range), so it cannot be built there
    plan = mc.build_plan(["nominal", "R*1.5,model=R*1.1"], ["structured"])
    assert plan.mismatched[(("R", 1.1),)] == {}
    res = mc.run_montecarlo(2, seed=5, plan=plan)
    assert list(res.table["scenario"]) == ["nominal", "nominal"]
