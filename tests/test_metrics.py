"""Tests of fdi_repro.studies.metrics on synthetic arrays with known answers."""

import numpy as np
import pytest

from fdi_repro.studies import metrics as M

TS = 0.5


def _onsets(K, *runs):
    """(N, K) onset array with True at the given sample lists."""
    on = np.zeros((len(runs), K), dtype=bool)
    for i, ks in enumerate(runs):
        on[i, list(ks)] = True
    return on


def test_detection_delays_ignore_pre_fault_alarms_and_flag_misses():
    on = _onsets(100, [10, 55], [60], [], [5])
    kf = np.array([50, 50, 50, 100])  # last run fault-free (fault_step = K)
    d = M.detection_delays(on, kf, TS)
    np.testing.assert_array_equal(d[:2], [2.5, 5.0])
    assert np.isnan(d[2]) and np.isnan(d[3])
    np.testing.assert_array_equal(M.missed_detections(d[:3]), [False, False, True])
    np.testing.assert_array_equal(M.first_onset_after(on, 50), [55, 60, -1, -1])
    # an onset exactly at the fault counts, with delay 0
    assert M.detection_delays(_onsets(10, [4]), 4, TS)[0] == 0.0


def test_false_alarm_counts_and_rate():
    on = _onsets(100, [1, 10, 20, 55], [60], [], [30, 90])
    kf = np.array([50, 50, 50, 100])
    c = M.false_alarm_counts(on, start_step=5, fault_step=kf)  # sample 1 is start-up
    np.testing.assert_array_equal(c, [2, 0, 0, 2])
    monitored = (kf - 5) * 36.0  # seconds: 45 samples of 36 s = 0.45 h, 95 -> 0.95 h
    r = M.false_alarm_rate(c, monitored)
    assert r["count"] == 4 and r["n_runs"] == 4
    assert r["hours"] == pytest.approx(3 * 0.45 + 0.95)
    assert r["per_hour"] == pytest.approx(4 / (3 * 0.45 + 0.95))
    assert r["fraction_runs"] == 0.5


def test_quantile_summary():
    v = np.concatenate([np.arange(101.0), [np.nan, np.nan]])
    q = M.quantile_summary(v)
    assert q["n"] == 101 and q["n_missing"] == 2
    assert q["median"] == 50 and q["q05"] == 5 and q["q95"] == 95 and q["mean"] == 50
    e = M.quantile_summary([np.nan])
    assert e["n"] == 0 and np.isnan(e["median"])


def test_isolation_delays_from_fault_and_from_detection():
    fi = np.zeros((4, 20), dtype=int)
    fi[0, 12:] = 1  # correct (R+) from 12
    fi[1, 11:14] = -2  # wrong first...
    fi[1, 14:] = 1  # ...correct from 14
    fi[2, 5:] = 1  # correct before the detection at 11 only counts from 11
    fi[3, 12:] = 1  # not detected
    det = np.array([11, 11, 11, -1])
    a, b = M.isolation_delays(fi, det, true_code=1, fault_step=10, Ts=TS)
    np.testing.assert_array_equal(a[:3], [1.0, 2.0, 0.5])
    np.testing.assert_array_equal(b[:3], [0.5, 1.5, 0.0])
    assert np.isnan(a[3]) and np.isnan(b[3])
    # no target (fault outside the influence matrix) -> NaN
    a, _ = M.isolation_delays(fi, det, true_code=0, fault_step=10, Ts=TS)
    assert np.all(np.isnan(a))


def test_values_at_offsets_and_labels():
    x = np.arange(20).reshape(2, 10)
    v = M.values_at_offsets(x, [2, -1], [0, 3, 8, -1], fill=-7)
    np.testing.assert_array_equal(v, [[2, 5, -7, 9], [-7, -7, -7, -7]])
    lab = M.code_labels([1, -1, 2, -2, 0], ("R", "Kp"))
    assert lab.tolist() == ["R+", "R-", "Kp+", "Kp-", "none"]
    with pytest.raises(ValueError, match=r"^codes must lie in"):
        M.code_labels([3], ("R", "Kp"))


def test_a_horizon_past_the_end_is_censored_not_undetected():
    """Issue 16: runs detected so late that the label's horizon falls past the end of the run
    are "censored" (with and without isolation); a run never detected stays "undetected"."""
    K, kf = 20, 5
    onset = np.zeros((3, K), bool)
    onset[0, 6] = True  # 1 s after the fault: every horizon inside
    onset[1, 16] = True  # the 5 s horizon falls at 21 > K - 1
    fd = onset.copy()
    fd[0, 6:] = fd[1, 16:] = True
    fi = np.zeros((3, K), np.int64)
    fi[0, 7:] = 1
    fi[1, 17:] = 1
    common = (onset, fd, kf, 0, 1.0, ("R", "Kp"), 1, 0.5)
    m = M.run_metrics(*common, fi=fi, horizons=(1.0, 5.0), magnitude_tail=np.ones((3, 1)))
    assert m["label_1s"].tolist() == ["R+", "R+", "undetected"]
    assert m["label_5s"].tolist() == ["R+", M.CENSORED, "undetected"]
    assert m["label_end"].tolist() == ["R+", "R+", "undetected"]
    d = M.run_metrics(*common, horizons=(1.0, 5.0))  # detection only
    assert d["label_5s"].tolist() == ["none", M.CENSORED, "undetected"]
    np.testing.assert_array_equal(m["observed_after_fault_s"], [15.0, 15.0, 15.0])
    np.testing.assert_allclose(m["time_in_alarm"], [14 / 20, 4 / 20, 0.0])
    assert m["alarm_at_end"].tolist() == [True, True, False]


def test_confusion_matrix_counts():
    t = ["R+", "R+", "R+", "Kp-", "Kp-", "J+"]
    p = ["R+", "R+", "Kp-", "Kp-", "none", "R+"]
    cm, rows, cols = M.confusion_matrix(t, p, ["R+", "Kp-", "J+"], ["R+", "Kp-", "none"])
    np.testing.assert_array_equal(cm, [[2, 1, 0], [0, 1, 1], [1, 0, 0]])
    cm, rows, cols = M.confusion_matrix(t, p)
    assert rows == ["J+", "Kp-", "R+"] and cm.sum() == 6
    with pytest.raises(ValueError, match=r"^true_labels and predicted must have the same length"):
        M.confusion_matrix(t, p[:-1])


def test_magnitude_bias_and_rmse():
    est = np.array([0.4, 0.6, 0.8, np.nan])
    r = M.magnitude_errors(est, 0.5)
    assert r["n"] == 3
    assert r["bias"] == pytest.approx(0.1)
    assert r["rmse"] == pytest.approx(np.sqrt((0.01 + 0.01 + 0.09) / 3))
    assert r["mean"] == pytest.approx(0.6)


def test_interval_max():
    x = np.array([[1.0, 5.0, 2.0, 7.0], [3.0, 1.0, 4.0, 0.0]])
    np.testing.assert_array_equal(M.interval_max(x, [1, 0], [3, 2]), [5.0, 3.0])
    assert M.interval_max(x, 4, 4)[0] == -np.inf


def test_roc_auc_perfect_reversed_and_random():
    pos = np.array([5.0, 6.0, 7.0])
    neg = np.array([1.0, 2.0, 3.0, 4.0])
    assert M.auc_rank(pos, neg) == 1.0
    assert M.auc_rank(neg, pos) == 0.0
    h, pfa, pd = M.roc_curve(pos, neg)
    assert pfa[0] == pd[0] == 0.0 and pfa[-1] == pd[-1] == 1.0
    assert np.all(np.diff(pfa) >= 0) and np.all(np.diff(pd) >= 0)
    assert M.auc_trapezoid(pfa, pd) == 1.0
    # a threshold between the classes: no false alarm, full detection
    _, pfa, pd = M.roc_curve(pos, neg, [4.5])
    assert pfa[0] == 0.0 and pd[0] == 1.0
    # a classifier that cannot separate: identical scores -> exactly 0.5 (ties count one half)
    assert M.auc_rank(neg, neg) == 0.5
    rng = np.random.default_rng(1)
    a, b = rng.standard_normal(4000), rng.standard_normal(4000)
    assert M.auc_rank(a, b) == pytest.approx(0.5, abs=0.02)
    # the trapezoid of the full empirical curve equals the rank statistic
    a, b = rng.standard_normal(300) + 1.0, rng.standard_normal(200)
    _, pfa, pd = M.roc_curve(a, b)
    assert M.auc_trapezoid(pfa, pd) == pytest.approx(M.auc_rank(a, b), abs=1e-12)
    # -inf scores (empty interval) count as never crossing
    assert M.auc_rank([np.inf], [-np.inf]) == 1.0


def test_bad_arguments_name_the_argument():
    with pytest.raises(ValueError, match=r"^onset must have shape"):
        M.first_onset_after(np.zeros(5, dtype=bool), 0)
    with pytest.raises(ValueError, match=r"^fault_step must be a scalar"):
        M.detection_delays(np.zeros((2, 5), dtype=bool), [1, 2, 3], TS)
    with pytest.raises(ValueError, match=r"^fault_step must lie in"):
        M.detection_delays(np.zeros((2, 5), dtype=bool), 6, TS)
    with pytest.raises(ValueError, match=r"^Ts must be"):
        M.detection_delays(np.zeros((2, 5), dtype=bool), 1, 0.0)
    with pytest.raises(ValueError, match=r"^counts must be"):
        M.false_alarm_rate([], [])
    with pytest.raises(ValueError, match=r"^positive and negative must be non-empty"):
        M.roc_curve([], [1.0])
    with pytest.raises(ValueError, match=r"^quantiles must lie in"):
        M.quantile_summary([1.0], [1.5])


def test_auc_rank_equals_mann_whitney_u_of_scipy():
    """Oracle: AUC = U / (P Q) with U the Mann-Whitney statistic of the positive sample."""
    from scipy import stats

    rng = np.random.default_rng(3)
    for P, Q, shift in [(50, 70, 0.7), (200, 30, -0.2), (15, 15, 0.0)]:
        # rounded scores produce many ties, where the one-half rule matters
        pos = np.round(rng.standard_normal(P) + shift, 1)
        neg = np.round(rng.standard_normal(Q), 1)
        U = stats.mannwhitneyu(pos, neg, alternative="two-sided").statistic
        assert M.auc_rank(pos, neg) == pytest.approx(U / (P * Q), abs=1e-12)
        # the full empirical ROC integrates to the same number, ties included
        _, pfa, pd = M.roc_curve(pos, neg)
        assert M.auc_trapezoid(pfa, pd) == pytest.approx(U / (P * Q), abs=1e-12)


def test_false_alarm_bootstrap_in_blocks_draws_the_one_shot_resamples():
    """The run-level bootstrap draws its resamples in blocks (memory); the interval is the one
    of all resamples drawn at once from the same generator."""
    from fdi_repro.studies.metrics import false_alarm_rate

    gen = np.random.default_rng(1)
    c = gen.poisson(0.3, 15000)
    t = np.full(15000, 800.0)
    t[::7] = 760.0
    rng = np.random.default_rng(3)
    idx = rng.integers(0, c.size, size=(300, c.size))  # the oracle: one n_boot x N draw
    rate = c[idx].sum(axis=1) / t[idx].sum(axis=1) * 3600.0
    want = np.quantile(rate, [0.025, 0.975])
    got = false_alarm_rate(c, t, rng=np.random.default_rng(3), n_boot=300)["per_hour_ci"]
    assert got == [float(v) for v in want]


def _alarm(K, *spans):
    """(fd, onset) of runs with the alarm on over the given [a, b) spans."""
    fd = np.zeros((len(spans), K), bool)
    for i, sp in enumerate(spans):
        for a, b in sp:
            fd[i, a:b] = True
    onset = fd & ~np.concatenate([np.zeros((fd.shape[0], 1), bool), fd[:, :-1]], axis=1)
    return fd, onset


def test_the_label_after_a_drift_is_read_after_its_end_not_after_the_detection():
    """Issue 18: a drift is judged ``after_s`` after the drift's end; without a drift the column
    is empty, past the end of the run censored, not detected by then "undetected"."""
    K, kf, W = 100, 20, 10
    fd, onset = _alarm(K, [(25, K)], [(25, K)], [(25, K)], [], [(25, K)], [(75, K)], [(25, K)])
    fi = np.zeros((7, K), np.int64)
    fi[:, 40:] = -2  # "Kp-" from 40 on ...
    fi[:, 65:] = 1  # ... then "R+" from 65: the label 20 s after the detection is Kp-
    fi[4, :] = 0  # still deciding
    fi[6, 65:] = 99  # unknown
    drift_end = np.array([55, 95, -1, 55, 55, 55, 55])
    m = M.run_metrics(
        onset, fd, kf, 0, 1.0, ("R", "Kp"), 1, 0.5, fi=fi, horizons=(20.0,),
        magnitude_tail=np.ones((7, 1)), drift_end_step=drift_end, after_s=W,
    )  # fmt: skip
    assert m["label_after_drift"].tolist() == [
        "R+",  # at 65
        M.CENSORED,  # 105 > K - 1
        "",  # no drift
        "undetected",  # never detected
        "not yet",  # alarm on, no label
        "undetected",  # detected at 75, after the horizon 65
        "unknown",
    ]
    assert m["label_20s"][0] == "Kp-"  # 20 s after the detection: the step rule, unchanged
    d = M.run_metrics(onset, fd, kf, 0, 1.0, ("R", "Kp"), 1, 0.5, drift_end_step=drift_end,
                      after_s=W)  # fmt: skip
    assert d["label_after_drift"].tolist()[:4] == ["none", M.CENSORED, "", "undetected"]
    # without the drift ends given: no run has a drift
    n = M.run_metrics(onset, fd, kf, 0, 1.0, ("R", "Kp"), 1, 0.5, fi=fi,
                      magnitude_tail=np.ones((7, 1)))  # fmt: skip
    assert set(n["label_after_drift"].tolist()) == {""}
    assert np.isnan(n["cleared_after_end"]).all() and np.isnan(n["second_detected"]).all()


def test_an_intermittent_fault_must_clear_within_the_window_and_the_second_be_detected():
    """``cleared_after_end``: alarm off and code 0 at a sample of [end, end + W], before the
    next fault; ``second_detected``: an alarm starting at or after the next fault."""
    K, kf, end, nxt, W = 100, 20, 40, 70, 10
    fd, onset = _alarm(
        K,
        [(22, 45), (72, K)],  # cleared 5 s after the end; the second fault detected
        [(22, 45), (72, K)],  # alarm off, but a stale label: not cleared
        [(22, 50), (72, K)],  # off at 50 = end + W: inside (the bound is inclusive)
        [(22, 51), (72, K)],  # off at 51: too late
        [(22, K)],  # never cleared, one alarm from before: the second fault not detected
        [],  # the first fault never detected: nothing to clear; the second missed
        [(22, 45), (72, K)],  # "unknown" is not cleared
    )
    fi = np.zeros((7, K), np.int64)
    fi[:, 30:45] = 1
    fi[1, 45:] = 1  # the stale label
    fi[2, 30:50] = fi[3, 30:51] = 1
    fi[4, 30:] = 1
    fi[5] = 0  # no alarm, no label
    fi[6, 45:60] = 99
    m = M.run_metrics(
        onset, fd, kf, 0, 1.0, ("R", "Kp"), -2, -0.4, fi=fi, magnitude_tail=np.ones((7, 1)),
        end_step=end, next_step=nxt, after_s=W,
    )  # fmt: skip
    np.testing.assert_array_equal(m["cleared_after_end"], [1, 0, 1, 0, 0, 1, 0])
    np.testing.assert_array_equal(m["second_detected"], [1, 1, 1, 1, 0, 0, 1])
    # the window stops at the next fault's start
    short = M.run_metrics(
        onset, fd, kf, 0, 1.0, ("R", "Kp"), -2, -0.4, fi=fi, magnitude_tail=np.ones((7, 1)),
        end_step=end, next_step=45, after_s=W,
    )  # fmt: skip
    assert short["cleared_after_end"][0] == 0 and short["cleared_after_end"][5] == 1
    # an end near the end of the run: uncleared runs are censored, cleared ones count
    late = M.run_metrics(
        onset, fd, kf, 0, 1.0, ("R", "Kp"), -2, -0.4, fi=fi, magnitude_tail=np.ones((7, 1)),
        end_step=np.array([90, 95, 95, 95, 89, 95, -1]), after_s=W,
    )  # fmt: skip
    c = late["cleared_after_end"]
    assert np.isnan(c[[0, 6]]).all() and c[5] == 1  # run 0: alarm on to the end, at 90..100
    assert c[4] == 0  # from 89, the window 89..99 ends with the run: observed, not cleared
    assert np.isnan(late["second_detected"]).all()  # no next fault
    # a detection-only scheme: the alarm alone
    d = M.run_metrics(onset, fd, kf, 0, 1.0, ("R", "Kp"), -2, -0.4, end_step=end,
                      next_step=nxt, after_s=W)  # fmt: skip
    np.testing.assert_array_equal(d["cleared_after_end"], [1, 1, 1, 0, 0, 1, 1])


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"drift_end_step": 1.5}, "drift_end_step must hold integer"),
        ({"end_step": np.array([1, 2])}, "end_step must be a scalar or have shape"),
        ({"next_step": -2}, "next_step must be -1"),
        ({"next_step": 101}, r"next_step must be -1 \(none\) or lie in \[0, 100\]"),
        ({"after_s": 0.0}, "after_s"),
    ],
)
def test_bad_event_steps_name_the_argument(kw, match):
    fd, onset = _alarm(100, [(22, 45)])
    with pytest.raises(ValueError, match=match):
        M.run_metrics(onset, fd, 20, 0, 1.0, ("R",), 1, 0.5, **kw)


def test_truths_carry_the_drift_end_the_intermittent_end_and_the_next_fault():
    from fdi_repro.loop.scenarios import parse_scenario
    from fdi_repro.loop.simulation import LoopConfig
    from fdi_repro.studies.pipeline import Truths, run_truth

    base = LoopConfig()
    K, Ts = base.n_samples, base.Ts
    t = {
        s: run_truth(parse_scenario(s).config(base), K)
        for s in ("R*1.5", "R*1.5@600~300", "R*1.5@300..310+Kp*0.6@510", "nominal")
    }
    two = run_truth(parse_scenario("R*1.5@300..310+Kp*0.6@510..600").config(base), K)
    assert (two.end_step, two.next_step) == (round(310 / Ts), round(510 / Ts))  # the first end
    assert (t["R*1.5"].drift_end_step, t["R*1.5"].end_step, t["R*1.5"].next_step) == (None,) * 3
    assert t["R*1.5@600~300"].drift_end_step == round(900 / Ts)
    i = t["R*1.5@300..310+Kp*0.6@510"]
    assert (i.drift_end_step, i.end_step, i.next_step) == (None, round(310 / Ts), round(510 / Ts))
    assert i.label(("R", "Kp")) == "Kp-"
    tr = Truths(tuple(t.values()))
    np.testing.assert_array_equal(tr.drift_end_step, [-1, 2700, -1, -1])
    np.testing.assert_array_equal(tr.end_step, [-1, -1, 930, -1])
    np.testing.assert_array_equal(tr.next_step, [-1, -1, 1530, -1])
