"""Tests for fdi_repro.studies.evaluation and the interval helpers of fdi_repro.studies.metrics."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from fdi_repro.isolate.influence_matrix import UNKNOWN
from fdi_repro.schemes.base import SchemeResult
from fdi_repro.studies.evaluation import evaluate_scenario, fraction
from fdi_repro.studies.metrics import poisson_rate_interval, wilson_interval

K, KF, ARM, TS = 100, 60, 10, 1.0


def _result(onsets, codes):
    n = len(onsets)
    onset = np.zeros((n, K), dtype=bool)
    fd = np.zeros((n, K), dtype=bool)
    fi = np.zeros((n, K), dtype=np.int64)
    for i, (ons, cs) in enumerate(zip(onsets, codes)):
        for k in ons:
            onset[i, k] = True
            fd[i, k : k + 5] = True
        for k0, c in cs:
            fi[i, k0:] = c
    return SchemeResult(
        fd=fd,
        onset=onset,
        fi=fi,
        magnitude=np.where(fi != 0, 0.25, np.nan),
        names=("R", "Kp"),
        Ts=TS,
        cost_s=0.0,
        scheme="t",
    )


def test_wilson_interval_matches_scipy():
    for k, n in [(0, 1000), (3, 10), (997, 1000), (50, 100)]:
        ref = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
        assert wilson_interval(k, n) == pytest.approx((ref.low, ref.high), abs=1e-12)


def test_poisson_interval_is_exact():
    lo, hi = poisson_rate_interval(3, 2.0)
    assert stats.poisson.sf(2, lo * 2.0) == pytest.approx(0.025, abs=1e-9)  # P(X >= 3)
    assert stats.poisson.cdf(3, hi * 2.0) == pytest.approx(0.025, abs=1e-9)
    lo0, hi0 = poisson_rate_interval(0, 10.0)
    assert lo0 == 0 and hi0 == pytest.approx(-np.log(0.025) / 10.0, rel=1e-9)


def test_interval_bad_input():
    with pytest.raises(ValueError, match=r"^successes must lie"):
        wilson_interval(5, 3)
    with pytest.raises(ValueError, match=r"^n must be"):
        wilson_interval(1, -1)
    with pytest.raises(ValueError, match=r"^successes must be an integer"):
        wilson_interval(0.5, 3)
    with pytest.raises(ValueError, match=r"^count must be"):
        poisson_rate_interval(-1, 1.0)
    with pytest.raises(ValueError, match=r"^exposure"):
        poisson_rate_interval(1, 0.0)
    assert np.isnan(wilson_interval(0, 0)[0])


def test_fault_scenario_measures():
    # run 0: false alarm at 20, detection at 62, R+ from 66 on (held; correct 30 s after)
    # run 1: detection at 70, first Kp- (wrong) then R+ from 80: held from 80
    # run 2: never detected
    # run 3: detection at 65, R+ at 67 but UNKNOWN from 90 on
    res = _result(
        [[20, 62], [70], [], [65]], [[(66, 1)], [(72, -2), (80, 1)], [], [(67, 1), (90, UNKNOWN)]]
    )
    e = evaluate_scenario(res, "R", 1.5, KF, ARM, horizon_s=30.0)
    assert e["false_alarms"]["count"] == 1
    assert e["false_alarms"]["fraction_runs"]["k"] == 1
    assert e["detected_within"]["k"] == 3
    assert e["detection_delay_s"]["median"] == pytest.approx(5.0)
    # label 30 s after detection: run 0 at 92 -> R+, run 1 at 100 -> beyond the record:
    # censored (not observed), left out of n; run 2 undetected; run 3 at 95 -> unknown
    assert e["labels_after_detection"] == {"R+": 1, "censored": 1, "undetected": 1, "unknown": 1}
    assert (e["correct_after_detection"]["k"], e["correct_after_detection"]["n"]) == (1, 3)
    assert (e["unknown_declared"]["k"], e["unknown_declared"]["n"]) == (1, 3)
    assert e["censored"] == {"detected_within": 0, "after_detection": 1}
    assert e["detected_within"]["n"] == 4
    assert e["held"]["k"] == 2
    # held from 66 (6 s after the fault) and 80 (20 s); the others never: median of
    # [6, 20, inf, inf] = inf
    assert e["time_to_held_isolation_s"]["median"] == pytest.approx(13.0)
    assert np.isinf(e["median_time_to_held_isolation_s"])
    assert e["named_template"]["k"] == 3
    assert e["unknown_ever"]["k"] == 1


def test_detection_window_past_the_end_is_censored():
    """A fault 20 s before the end and a 30 s window: a run detected in time counts, one not
    (yet) detected is censored, not missed; with a window that fits it is missed."""
    res = _result([[85], []], [[(86, 1)], []])
    e = evaluate_scenario(res, "R", 1.5, 80, ARM, horizon_s=30.0)
    assert (e["detected_within"]["k"], e["detected_within"]["n"]) == (1, 1)
    assert e["censored"] == {"detected_within": 1, "after_detection": 1}
    # run 1, never detected, is a miss (observed); run 0 is censored
    assert (e["correct_after_detection"]["k"], e["correct_after_detection"]["n"]) == (0, 1)
    e = evaluate_scenario(res, "R", 1.5, 80, ARM, horizon_s=10.0)
    assert (e["detected_within"]["k"], e["detected_within"]["n"]) == (1, 2)
    assert e["censored"] == {"detected_within": 0, "after_detection": 0}
    assert e["labels_after_detection"] == {"R+": 1, "undetected": 1}


def test_nominal_scenario_measures():
    res = _result([[20, 30], [], [70]], [[], [], []])
    e = evaluate_scenario(res, None, 1.0, KF, ARM)
    assert e["false_alarms"]["count"] == 3
    assert e["false_alarms"]["hours"] == pytest.approx(3 * 90 / 3600)
    assert e["false_alarms"]["fraction_runs"]["value"] == pytest.approx(2 / 3)
    assert "detected_within" not in e


def test_labels_read_at_the_horizon():
    """At a horizon after the detection: "not yet" (alarm on, no decision), a template, "none"
    (alarm off), "unknown"; and the held isolation and named-template columns."""
    from fdi_repro.studies.metrics import run_metrics

    K, kf, Ts = 12, 2, 1.0
    onset = np.zeros((5, K), bool)
    onset[:, 3] = True  # detected 1 s after the fault
    fd = np.zeros((5, K), bool)
    fd[:, 3:] = True
    fd[2, 5:] = False  # run 2: the alarm ended
    fi = np.zeros((5, K), np.int64)
    fi[1, 5:] = 1  # R+ from 5 on: held
    fi[3, 5:] = -2
    fi[4, 5:] = UNKNOWN
    fi[1, 8] = 0  # run 1 wavers once: held from 9
    m = run_metrics(
        onset,
        fd,
        kf,
        0,
        Ts,
        ("R", "Kp"),
        1,
        0.5,
        fi=fi,
        horizons=(2.0,),
        magnitude_tail=np.full((5, 1), np.nan),
    )
    assert m["label_2s"].tolist() == ["not yet", "R+", "none", "Kp-", "unknown"]
    np.testing.assert_array_equal(m["held_isolation_s"][[0, 2, 3, 4]], np.nan)
    assert m["held_isolation_s"][1] == pytest.approx(9 - kf)
    assert m["named_template"].tolist() == [False, True, False, True, False]
    assert m["unknown_ever"].tolist() == [False, False, False, False, True]
    f = fraction(3, 4)
    assert f["value"] == 0.75 and f["low"] < 0.75 < f["high"]


def test_evaluate_bad_input():
    res = _result([[]], [[]])
    with pytest.raises(ValueError, match=r"^result must be a SchemeResult"):
        evaluate_scenario("r", "R", 1.5, KF, ARM)
    with pytest.raises(ValueError, match=r"^arm_step and fault_step"):
        evaluate_scenario(res, "R", 1.5, 5, ARM)
    with pytest.raises(ValueError, match=r"^horizon_s"):
        evaluate_scenario(res, "R", 1.5, KF, ARM, horizon_s=0.0)


def test_code_labels_with_an_unknown_code():
    from fdi_repro.studies.metrics import code_labels

    out = code_labels(np.array([1, -2, 0, UNKNOWN]), ("R", "Kp"), unknown_code=UNKNOWN)
    assert out.tolist() == ["R+", "Kp-", "none", "unknown"]
    assert code_labels(np.array([2, -1]), ("R", "Kp")).tolist() == ["Kp+", "R-"]
    with pytest.raises(ValueError, match=r"^codes must lie"):
        code_labels(np.array([UNKNOWN]), ("R", "Kp"))
    with pytest.raises(ValueError, match=r"^unknown_code must lie outside"):
        code_labels(np.array([1]), ("R", "Kp"), unknown_code=2)
