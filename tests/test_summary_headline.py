"""The terminal's summary lines of a Monte Carlo (summary.headline)."""

from fdi_repro.studies.summary import headline


def _summary(with_nominal: bool):
    fa = {"per_hour": 1.5, "fraction_runs": 0.25, "fraction_runs_ci": [0.1, 0.5], "n_runs": 20}
    alarms = {"all_runs_before_fault": dict(fa, n_runs=40)}
    if with_nominal:
        alarms["nominal_runs"] = fa
    row = {
        "detection_delay_s": {"median": 2.0},
        "detected_fraction": 1.0,
        "detected_fraction_ci": [0.8, 1.0],
        "correct_120s": 0.5,
        "correct_120s_ci": [0.3, 0.7],
        "magnitude": {"mean": 0.4},
    }
    variants = {
        v: {"false_alarms": alarms, "scenarios": {"R*1.5": row, "nominal": {}}}
        for v in ("paper", "structured")
    }
    return {"config": {"runs_per_scenario": 20}, "variants": variants}


def test_every_scheme_gets_its_rows_and_its_false_alarms():
    text = headline(_summary(with_nominal=True))
    assert text.count("  R*1.5 ") == 2  # one row per scheme, not the paper's alone
    assert "structured: false alarms 1.5/h, 25% [10%, 50%] of 20 fault-free runs" in text


def test_without_a_nominal_scenario_the_runs_before_their_fault_are_counted():
    text = headline(_summary(with_nominal=False))
    assert "paper: false alarms 1.5/h, 25% [10%, 50%] of 40 runs, before their fault" in text
