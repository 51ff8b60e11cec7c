"""The held-out targets (fdi_repro.studies.heldout): scenarios grouped by what they are, the
worst scenario of each group against its bound."""

from __future__ import annotations

import pytest

from fdi_repro.loop.scenarios import parse_scenario
from fdi_repro.loop.suites import read_suite
from fdi_repro.studies.heldout import TARGETS, evaluate_targets, scenario_group


@pytest.mark.parametrize(
    "spec, group",
    [
        ("nominal", "fault-free"),
        ("nominal,noise*3", "fault-free"),
        ("nominal,load=0.005@600", None),  # a load torque alone is not a fault
        ("R*1.5", "single"),
        ("Kp*0.6@300", "single"),
        ("R*1.6", "single"),  # 60 % up: inside, to round-off
        ("R*0.75@840~300", "single"),
        ("R*0.75@600~600", None),  # a drift longer than 300 s
        ("R*1.1", None),  # below 25 %
        ("R*2", None),  # beyond 60 %
        ("R*1.5,dither*3", None),  # another condition: not in the target
        ("R*1.5,noise*3", "noise3"),
        ("R*1.25,noise*3", None),  # the noise target is for +-50 %
        ("Kp*0.5,model=R*1.1:J*0.9", "model"),
        ("J*1.5", "other"),
        ("R*1.25+Kp*0.75", "other"),
        ("R*1.4,load=0.005@840", "other"),
        ("R*1.5@300..310+Kp*0.6@510", "intermittent"),
        ("R*1.5@300..310", None),  # no second fault
    ],
)
def test_scenarios_are_grouped_by_their_schedule_and_conditions(spec, group):
    assert scenario_group(parse_scenario(spec)) == group


SUITE = """
name = "tiny"
fault_time = 840
scenarios = ["nominal", "nominal,noise*3", "R*1.5", "Kp*0.5", "J*1.5", "R*2"]
"""


def _entry(k_det=1000, k_ok=1000, fa=0.0, labels=None, n=1000):
    return {
        "n_runs": n,
        "truth": "R+",
        "fraction_runs_with_false_alarm": fa,
        "detected_fraction_k": k_det,
        "detected_fraction_n": n,
        "correct_120s_k": k_ok,
        "correct_120s_n": n,
        "labels": labels or {"R+": k_ok, "unknown": n - k_ok},
        "final_isolation": labels or {"unknown": n},
    }


@pytest.fixture
def suite(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(SUITE)
    return read_suite(p)


def test_the_worst_scenario_of_each_group_decides(suite):
    # the suite's fault time is written into the scenarios' names (R*1.5 -> R*1.5@840)
    entries = {
        "nominal": _entry(fa=0.01),
        "nominal,noise*3": _entry(fa=0.07),  # the worst fault-free scenario: misses <= 5 %
        "R*1.5@840": _entry(k_ok=990),
        "Kp*0.5@840": _entry(k_ok=940, labels={"Kp-": 940, "R+": 20, "unknown": 40}),
        "J*1.5@840": _entry(labels={"R+": 15, "unknown": 985}),
        "R*2@840": _entry(k_ok=0),  # in no group: never the worst
    }
    entries["Kp*0.5@840"]["truth"] = "Kp-"
    entries["J*1.5@840"]["truth"] = "unknown"
    summary = {"variants": {"s": {"scenarios": entries}}}
    res = {r.target.text: r for r in evaluate_targets(summary, suite, "s")}
    ff = res[TARGETS[0].text]
    assert (ff.scenario, ff.k, ff.n, ff.scenarios, ff.met) == (
        "nominal,noise*3",
        70,
        1000,
        2,
        False,
    )
    ok = res[TARGETS[2].text]
    assert (ok.scenario, ok.k, ok.met) == ("Kp*0.5@840", 940, False)
    assert ok.ci[0] < 0.94 < ok.ci[1]
    wrong = res[TARGETS[3].text]
    assert (wrong.scenario, wrong.k, wrong.met) == ("Kp*0.5@840", 20, False)  # R+ for Kp-: 2 %
    other = res[TARGETS[4].text]
    assert (other.scenario, other.k, other.met) == ("J*1.5@840", 15, True)  # 1.5 % <= 2 %
    assert res[TARGETS[1].text].met
    assert TARGETS[5].text not in res  # no intermittent scenario in the suite: not judged


def test_bad_summaries_are_refused_by_name(suite):
    with pytest.raises(ValueError, match="no scheme 'glr'"):
        evaluate_targets({"variants": {}}, suite, "glr")
    with pytest.raises(ValueError, match="lacks scenarios of the suite"):
        evaluate_targets({"variants": {"s": {"scenarios": {}}}}, suite, "s")
    with pytest.raises(ValueError, match="suite must be a Suite"):
        evaluate_targets({}, ["nominal"], "s")


SUITE18 = """
name = "after-events"
fault_time = 840
scenarios = ["R*1.5@600~300", "Kp*0.6", "R*1.5@300..310+Kp*0.6@510"]
"""


def test_drifts_and_intermittent_faults_read_the_measures_after_their_end(tmp_path):
    """Issue 18: a drift is judged 120 s after it ends (``correct_after_drift``, its wrong
    labels from ``labels_after_drift``), not at the end of the run; an intermittent fault by
    ``cleared_after_end`` and ``second_detected``."""
    p = tmp_path / "s.toml"
    p.write_text(SUITE18)
    suite = read_suite(p)
    drift = _entry(k_ok=1000)
    drift.update(
        correct_end_k=1000,  # right at the end of the run ...
        correct_end_n=1000,
        correct_after_drift_k=900,  # ... but not 120 s after the drift's end
        correct_after_drift_n=990,
        labels_after_drift={"R+": 900, "Kp-": 30, "not yet": 60, "censored": 10},
        final_isolation={"R+": 1000},
    )
    inter = _entry()
    inter.update(
        truth="Kp-",
        correct_end_k=1000,
        correct_end_n=1000,
        cleared_after_end_k=930,
        cleared_after_end_n=1000,
        second_detected_k=995,
        second_detected_n=1000,
    )
    step = _entry(k_ok=1000, labels={"Kp-": 1000})
    step["truth"] = "Kp-"
    entries = {"R*1.5@600~300": drift, "Kp*0.6@840": step, "R*1.5@300..310+Kp*0.6@510": inter}
    res = {
        r.target.text: r
        for r in evaluate_targets({"variants": {"s": {"scenarios": entries}}}, suite, "s")
    }
    ok = res[TARGETS[2].text]
    assert (ok.scenario, ok.k, ok.n, ok.met) == ("R*1.5@600~300", 900, 990, False)
    wrong = res[TARGETS[3].text]
    assert (wrong.scenario, wrong.k, wrong.n, wrong.met) == ("R*1.5@600~300", 30, 990, False)
    cleared, second = res[TARGETS[5].text], res[TARGETS[6].text]
    assert "cleared" in TARGETS[5].text and "second fault" in TARGETS[6].text
    assert (cleared.k, cleared.n, cleared.met) == (930, 1000, False)
    assert (second.k, second.n, second.met) == (995, 1000, True)
    assert cleared.ci[0] < 0.93 < cleared.ci[1]
