"""Tests of the Monte Carlo evaluation (fdi_repro.studies.montecarlo and summary,
fdi_repro.figures.montecarlo, the paper's family of schemes fdi_repro.schemes.paper.scheme,
fdi_repro.schemes.signalpca, fdi_repro.loop.scenarios) on a tiny Monte Carlo (4 runs x 2
scenarios, full 1200 s)."""

import csv
import json
from dataclasses import replace

import numpy as np
import pytest
from scipy import stats

from fdi_repro import cli
from fdi_repro.clichecks import MC_BYTES_PER_ROW
from fdi_repro.detect.limits import q_limit_jackson_mudholkar
from fdi_repro.detect.window import window_centroids
from fdi_repro.figures.montecarlo import write_outputs
from fdi_repro.loop.scenarios import DEFAULT_SCENARIOS, parse_scenario, run_seed
from fdi_repro.loop.simulation import simulate
from fdi_repro.schemes import registry
from fdi_repro.schemes.paper.nominal import NominalModel
from fdi_repro.schemes.paper.online import online_arx
from fdi_repro.schemes.paper.scheme import PaperScheme
from fdi_repro.schemes.signalpca import lagged_signals
from fdi_repro.studies import metrics as M
from fdi_repro.studies import montecarlo as mc
from fdi_repro.studies.experiments import experiment_config, run_experiments, summarize
from fdi_repro.studies.summary import summarize_table

SEED = 3
N = 4


@pytest.fixture(scope="module")
def plan():
    return mc.build_plan(["nominal", "R*1.5"], mc.DEFAULT_VARIANTS)


@pytest.fixture(scope="module")
def result(plan):
    return mc.run_montecarlo(N, plan=plan, seed=SEED, chunk_size=8)


@pytest.fixture(scope="module")
def seeds():
    return [run_seed(SEED, i) for i in range(N)]


def _rows(result, variant):
    sel = result.rows(variant)
    return [{k: v[sel][j] for k, v in result.table.items()} for j in range(int(sel.sum()))]


def _same(a, b):
    """None <-> NaN/"" aware comparison of a RunSummary value and a table value."""
    if a is None:
        return b is None or b == "" or (isinstance(b, float) and np.isnan(b))
    if isinstance(a, float):
        return np.isclose(a, b, rtol=1e-12, atol=1e-12)
    return a == b


def _check_against_summaries(rows, dres):
    for j, row in enumerate(rows):
        s = summarize(dres, j)
        assert _same(s.detection_delay_s, row["detection_delay_s"])
        assert s.false_alarms_before_fault == row["false_alarms"]
        assert _same(s.isolated_parameter, row["isolated_parameter"])
        assert (s.isolated_sign or 0) == row["isolated_sign"]
        assert _same(s.isolation_delay_s, row["isolation_delay_s"])
        assert _same(s.isolation_after_detection_s, row["isolation_after_detection_s"])
        assert _same(s.fault_magnitude, row["magnitude"])
        assert _same(s.detected_fraction_after, row["detected_fraction_after"])
        assert _same(s.correct_fraction, row["correct_fraction"])
        for nm, ang in s.final_angles_deg.items():
            assert _same(ang, row[f"angle_{nm}"])


def test_scenarios_parse_and_default_set():
    assert parse_scenario("R×1.5") == parse_scenario("R*1.5")
    s = parse_scenario("sensor_gain*0.9")
    assert (s.single.parameter, s.single.factor, s.label) == ("sensor_gain", 0.9, "sensor_gain-")
    assert s.truth(("R", "Kp")) == "unknown"
    names = [s.name for s in DEFAULT_SCENARIOS]
    assert names[0] == "nominal" and "R*1.5" in names and "Kp*0.75" in names
    assert "J*1.5" in names and "sensor_gain*0.9" in names and len(names) == 15
    cfg = parse_scenario("R*1.5").config(fault_time=500.0)
    assert cfg.faults[0].time == 500.0 and cfg.faults[0].factor == 1.5


def test_paper_variant_equals_run_experiments_and_summarize(result, seeds, plan):
    dres = run_experiments(["nominal"] * N + ["F1a"] * N, seeds * 2, plan.setup)
    rows = _rows(result, "paper")
    assert [r["scenario"] for r in rows] == ["nominal"] * N + ["R*1.5"] * N
    assert [r["seed"] for r in rows] == seeds * 2
    _check_against_summaries(rows, dres)
    sc = result.roc["T2"]
    f = result.roc_scenario != "nominal"
    np.testing.assert_array_equal(sc["after_fault"][f], sc["fault_window"][f])
    # projection isolates exactly as the angle method
    pr, pa = result.rows("projection"), result.rows("paper")
    for k in ("isolated_parameter", "label_1s", "label_end"):
        assert list(result.table[k][pr]) == list(result.table[k][pa])


def test_secant_and_chi2_variants_equal_direct_diagnosis(result, seeds, plan):
    s = plan.setup
    sec = replace(s, imx=plan.imx["secant"])
    _check_against_summaries(
        _rows(result, "secant"), run_experiments(["nominal"] * N + ["F1a"] * N, seeds * 2, sec)
    )
    nom = s.nominal
    chi = replace(
        s,
        diagnosis=replace(s.diagnosis, threshold="chi2"),
        nominal=NominalModel(
            nom.pca, nom.theta_nom, plan.limits["limit-chi2"], nom.samples, nom.Ts
        ),
    )
    _check_against_summaries(
        _rows(result, "limit-chi2"), run_experiments(["nominal"] * N + ["F1a"] * N, seeds * 2, chi)
    )


def test_no_feedback_rows_equal_a_loop_run_without_feedback(result, seeds, plan):
    """The runner derives the no-feedback alarms from the shared open-loop trajectory; a loop
    of its own with feedback disabled must give the same per-run numbers."""
    s = plan.setup
    rec = simulate([experiment_config(n) for n in ["nominal"] * N + ["F1a"] * N], seeds * 2)
    lim = plan.limits["no-feedback"]
    own = online_arx(rec, s.nominal.pca, s.diagnosis, [lim], feedback=[False])
    kf = np.array([rec.y.shape[1]] * N + [plan.fault_step] * N)
    codes = np.array([0] * N + [1] * N)
    want = M.run_metrics(
        own.onset, own.fd, kf, plan.arm, plan.Ts, plan.names, codes, np.array([0.0] * N + [0.5] * N)
    )
    sel = result.rows("no-feedback")
    for key in (
        "detection_delay_s",
        "false_alarms",
        "first_false_alarm_s",
        "detected_fraction_after",
    ):
        np.testing.assert_array_equal(result.table[key][sel], want[key], err_msg=key)
    # before the first onset the loop does not depend on the detector: same first alarm
    a = result.rows("paper")
    np.testing.assert_array_equal(
        result.table["first_false_alarm_s"][a], result.table["first_false_alarm_s"][sel]
    )


def test_online_q_is_the_spe_of_the_window_mean(plan, seeds):
    s = plan.setup
    rec = simulate([experiment_config("F1a")] * 2, seeds[:2])
    out = online_arx(rec, s.nominal.pca, s.diagnosis, [np.inf], q_groups=[True])
    k, L, arm = 2000, s.diagnosis.window, plan.arm
    xb = s.nominal.pca.standardize(out.theta[:, k - L + 1 : k + 1]).mean(axis=1)
    P = s.nominal.pca.loadings
    np.testing.assert_allclose(out.q[:, k], np.sum((xb - xb @ P @ P.T) ** 2, axis=1), rtol=1e-9)
    assert np.all(out.q[:, : arm + L - 1] == 0) and not out.onset.any()


def test_signal_pca_statistic_against_numpy(plan):
    det = plan.signal
    assert det.pca.n_features == 9 and det.limit > 0
    rec = simulate([experiment_config("nominal"), experiment_config("F1a")], [11, 12])
    cd, fd, onset = det.detect(rec)
    # oracle: lagged vectors, eq. (4)-(6) with numpy, window means by cumulative sums
    Z = lagged_signals(rec, det.lags)[:, det.arm :]
    sc = ((Z - det.pca.mean) / det.pca.scale) @ det.pca.loadings
    cent, valid = window_centroids(sc, det.window)
    want = np.where(valid, np.sum(cent**2 / det.pca.eigenvalues[: det.pca.n_components], -1), 0)
    np.testing.assert_allclose(cd[:, det.arm :], want, rtol=1e-9, atol=1e-12)
    assert np.all(cd[:, : det.arm + det.window - 1] == 0)
    assert onset[1, plan.fault_step :].any()  # R x1.5 shifts u: an operating-point change


def test_workers_and_chunking_do_not_change_results(result, plan):
    other = mc.run_montecarlo(N, plan=plan, seed=SEED, workers=2, chunk_size=3)
    assert other.table.keys() == result.table.keys()
    for k, v in result.table.items():
        w = other.table[k]
        if v.dtype == object:
            assert list(v) == list(w), k
        else:
            np.testing.assert_array_equal(v, w, err_msg=k)
    for m in result.roc:
        for part in ("nominal_region", "after_fault", "fault_window"):
            np.testing.assert_array_equal(result.roc[m][part], other.roc[m][part])


def test_summary_contents_and_intervals(result):
    s = summarize_table(result)
    json.dumps(s, allow_nan=False)
    c = s["checks"]["roc_false_alarm_consistency"]
    assert c["paper_fraction_nominal_runs_with_false_alarm"] == c["roc_pfa_at_paper_limit"]
    paper = s["variants"]["paper"]
    r15 = paper["scenarios"]["R*1.5"]
    T = result.table
    sel = result.rows("paper", "R*1.5")
    k = int(np.sum(np.isfinite(T["detection_delay_s"][sel])))
    assert r15["n_runs"] == N and r15["detected_fraction"] == k / N
    assert r15["detected_fraction_ci"] == list(M.wilson_interval(k, N))
    k120 = int(np.sum(T["label_120s"][sel] == "R+"))
    assert r15["correct_120s"] == k120 / N
    lo, hi = r15["correct_120s_ci"]
    assert lo <= r15["correct_120s"] <= hi and hi - lo > 0.2  # 4 runs: a wide interval
    d = r15["detection_delay_s"]
    assert d["median_ci"][0] is None or d["median_ci"][0] <= d["median"] <= d["median_ci"][1]
    fa = paper["false_alarms"]["nominal_runs"]
    assert len(fa["fraction_runs_ci"]) == 2 and len(fa["per_hour_ci"]) == 2
    assert r15["magnitude"]["n"] == N
    cm = paper["confusion"]["end"]
    assert cm["rows"] == ["R+"] and sum(cm["counts"][0]) == N
    assert set(s["roc"]) >= {"T2", "Q", "T2 or Q", "constant-forgetting T2", "signal-pca T2"}
    t2 = s["roc"]["T2"]
    assert set(t2["pd_at_pfa"]) == {"0.01", "0.05", "0.1"}
    # the pd at a pfa equals the share of fault runs above the highest threshold meeting it
    neg = result.roc["T2"]["nominal_region"][result.roc_scenario == "nominal"]
    pos = result.roc["T2"]["after_fault"][result.roc_scenario != "nominal"]
    h = np.sort(np.concatenate([neg, pos]))
    ok = [x for x in h if np.mean(neg > x) <= 0.1]
    assert t2["pd_at_pfa"]["0.1"] >= np.mean(pos > min(ok)) - 1e-12 if ok else True
    assert "constant-forgetting" in s["variants"]
    assert "correct_120s" not in s["variants"]["signal-pca"]["scenarios"]["R*1.5"]
    # the keys of issue 16 / 17: truth, the confusion row, censoring, alarm time
    for v, dv in s["variants"].items():
        for nm, d in dv["scenarios"].items():
            sel = result.rows(v, nm)
            assert d["truth"] == ("none" if nm == "nominal" else "R+")
            assert sum(d["labels"].values()) == N
            assert d["labels"]["censored"] == d["censored"]["label_120s"]
            off = ~T["alarm_at_end"][sel]
            assert (d["alarm_off_at_end_k"], d["alarm_off_at_end_n"]) == (off.sum(), N)
            assert d["alarm_off_at_end_ci"] == list(M.wilson_interval(int(off.sum()), N))
            assert d["time_in_alarm"]["mean"] == pytest.approx(T["time_in_alarm"][sel].mean())
    assert r15["detected_120s_k"] == int(np.sum(T["detection_delay_s"][sel] <= 120.0))
    assert r15["detected_120s_n"] == N and r15["censored"]["detected_120s"] == 0
    assert r15["labels"]["R+"] == k120 and r15["correct_120s_k"] == k120


def test_summary_leaves_censored_runs_out_of_the_fractions(result):
    """Runs whose label 120 s after the detection is "censored" (the run ended sooner) are
    neither correct nor wrong: n excludes them and they are counted beside."""
    T = {k: v.copy() for k, v in result.table.items()}
    sel = np.where((T["variant"] == "paper") & (T["scenario"] == "R*1.5"))[0]
    T["label_120s"][sel[:2]] = "censored"
    T["label_120s"][sel[2:]] = "R+"
    censored = replace(result, table=T)
    d = summarize_table(censored)["variants"]["paper"]["scenarios"]["R*1.5"]
    assert d["censored"]["label_120s"] == 2 and d["labels"]["censored"] == 2
    assert (d["correct_120s_k"], d["correct_120s_n"]) == (N - 2, N - 2)
    assert d["correct_120s"] == 1.0 and d["correct_120s_ci"] == list(M.wilson_interval(2, 2))
    assert d["declared_unknown_120s_n"] == N - 2
    # without the censoring the same runs would count as wrong: a different fraction
    T["label_120s"][sel[:2]] = "undetected"
    d2 = summarize_table(replace(result, table=T))["variants"]["paper"]["scenarios"]["R*1.5"]
    assert (d2["correct_120s_k"], d2["correct_120s_n"]) == (N - 2, N)


def test_q_limit():
    lam = np.array([3.0, 1.0, 1.0, 1.0, 1.0])  # equal residual eigenvalues: Q ~ chi2(3)
    assert q_limit_jackson_mudholkar(lam, 2, 0.01) == pytest.approx(
        stats.chi2.ppf(0.99, 3), rel=0.02
    )
    assert q_limit_jackson_mudholkar(lam, 2, 0.01, gain=2.0) == pytest.approx(
        2 * q_limit_jackson_mudholkar(lam, 2, 0.01)
    )
    with pytest.raises(ValueError, match=r"^a must be < m = 5"):
        q_limit_jackson_mudholkar(lam, 5, 0.01)


def test_schemes_resolve_and_a_custom_variant_runs(plan):
    assert [v.name for v in registry.resolve(["t2+q", "paper"])] == ["paper", "t2+q"]
    with pytest.raises(ValueError, match=r"^variants: unknown scheme 'best'; choose from"):
        registry.resolve(["best"])
    with pytest.raises(ValueError, match=r"^threshold must be one of"):
        PaperScheme(threshold="bogus")
    with pytest.raises(ValueError, match=r"^influence must be one of"):
        PaperScheme(influence="bogus")
    assert registry.get("no-feedback").feedback is False
    # a new variant, unknown to the registry, runs through the same runner
    eq7 = PaperScheme(
        name="eq7-secant",
        description="eq. (7) limit, secant vectors",
        threshold="eq7",
        influence="secant",
    )
    p2 = mc.build_plan(["nominal", "R*1.5"], ["paper", eq7], s=plan.setup, roc=False)
    r2 = mc.run_montecarlo(2, plan=p2, seed=SEED)
    assert list(dict.fromkeys(r2.table["variant"])) == ["paper", "eq7-secant"]
    assert p2.limits["eq7-secant"] != p2.limits["paper"]


def test_a_family_runs_once_per_chunk_with_one_loop(plan, monkeypatch):
    """The paper's family shares its work: one run_many per chunk, one compiled loop for every
    fixed-arming detector (feedback or not) and the ROC's open row, a second for the settled
    arming; the isolation once per row, rule and matrix."""
    import fdi_repro.schemes.paper.scheme as ps

    calls = {"run_many": 0, "online_arx": 0, "isolation_signals": 0}

    def counted(name, f):
        def g(*a, **k):
            calls[name] += 1
            return f(*a, **k)

        return g

    monkeypatch.setattr(ps, "online_arx", counted("online_arx", ps.online_arx))
    monkeypatch.setattr(ps, "isolation_signals", counted("isolation_signals", ps.isolation_signals))
    monkeypatch.setattr(ps.PaperFamily, "run_many", counted("run_many", ps.PaperFamily.run_many))
    again = PaperScheme(name="paper-again", description="the paper's scheme under another name")
    names = ["paper", "projection", "secant", "limit-chi2", "no-feedback", "t2+q", again]
    p = mc.build_plan(["R*1.5"], names, s=plan.setup)
    r = mc.run_montecarlo(2, plan=p, seed=SEED, chunk_size=2)
    # one loop: the rows of paper (shared by projection, secant, paper-again), limit-chi2,
    # t2+q, and the open row (no-feedback, the ROC); six isolations (paper-again's is paper's)
    assert calls == {"run_many": 1, "online_arx": 1, "isolation_signals": 6}
    for k in ("label_120s", "magnitude", "angle_R"):
        assert list(r.column(k, "paper-again")) == list(r.column(k, "paper")), k
    calls.update(run_many=0, online_arx=0, isolation_signals=0)
    p = mc.build_plan(["R*1.5"], ["paper", "settled-arming"], s=plan.setup, roc=False)
    mc.run_montecarlo(2, plan=p, seed=SEED, chunk_size=2)
    assert calls == {"run_many": 1, "online_arx": 2, "isolation_signals": 2}


def test_outputs_and_cli(result, tmp_path, capsys):
    write_outputs(result, tmp_path)
    for name in (
        "runs.csv",
        "summary.json",
        "roc.png",
        "delays.png",
        "confusion.png",
        "magnitudes.png",
    ):
        assert (tmp_path / name).stat().st_size > 0, name
    assert not list(tmp_path.glob(".*tmp*"))  # no temporary file left
    with open(tmp_path / "runs.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 * N * len(mc.DEFAULT_VARIANTS)
    for col in (
        "scenario",
        "seed",
        "variant",
        "detection_delay_s",
        "false_alarms",
        "isolated_parameter",
        "isolated_sign",
        "isolation_delay_s",
        "magnitude",
    ):
        assert col in rows[0]
    json.loads((tmp_path / "summary.json").read_text())
    code = cli.main(
        [
            "montecarlo",
            "--runs",
            "2",
            "--out",
            str(tmp_path / "cli"),
            "--scenarios",
            "nominal",
            "R*1.5",
            "--variants",
            "paper",
            "--no-plots",
            "--quiet",
            "--seed",
            "5",
        ]
    )
    assert code == 0
    with open(tmp_path / "cli" / "runs.csv") as fh:
        assert len(list(csv.DictReader(fh))) == 4
    assert "95 % Wilson intervals" in capsys.readouterr().out


def test_the_commands_memory_bound_covers_the_per_run_table(result):
    """``fdi-repro montecarlo`` refuses a run whose table would not fit with
    ``clichecks.MC_BYTES_PER_ROW`` bytes a row: measured here on a real table, at its peak (the
    chunks' columns, the per-variant parts and the joined table: three copies of the columns)
    with the string objects its object columns hold and the ROC scores."""
    import sys

    rows = len(result.table["variant"])
    columns = sum(v.nbytes for v in result.table.values())
    strings = {
        id(x): sys.getsizeof(x) for v in result.table.values() if v.dtype == object for x in v
    }
    roc = sum(a.nbytes for d in result.roc.values() for a in d.values())
    per_row = (3 * columns + sum(strings.values()) + roc) / rows
    assert 500 < per_row <= MC_BYTES_PER_ROW


def test_worker_processes_start_with_ctrl_c_left_to_the_parent():
    """Processes started in ``_sigint_ignored`` inherit SIGINT ignored (a terminal's Ctrl-C
    reaches every process of the group: only the parent handles it, no worker tracebacks);
    the parent's handler is back afterwards, and a thread other than the main one is left
    alone (signal handlers belong to the main thread)."""
    import signal
    import subprocess
    import sys
    import threading

    probe = [sys.executable, "-c", "import signal; print(signal.getsignal(signal.SIGINT))"]
    before = signal.getsignal(signal.SIGINT)
    with mc._sigint_ignored():
        child = subprocess.run(probe, capture_output=True, text=True, check=True).stdout
    assert child.strip() in ("Handlers.SIG_IGN", str(int(signal.SIG_IGN)))
    assert signal.getsignal(signal.SIGINT) is before
    assert "default_int_handler" in subprocess.run(probe, capture_output=True, text=True).stdout
    seen = []

    def in_thread():
        with mc._sigint_ignored():
            seen.append(signal.getsignal(signal.SIGINT))

    t = threading.Thread(target=in_thread)
    t.start()
    t.join()
    assert seen == [before]


def test_an_interrupted_write_leaves_no_file(result, tmp_path, monkeypatch):
    import fdi_repro.studies.summary as ms

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(ms, "summarize_table", boom)
    with pytest.raises(KeyboardInterrupt):
        write_outputs(result, tmp_path)
    assert (tmp_path / "runs.csv").exists()  # written before, complete
    assert not (tmp_path / "summary.json").exists()
    assert not list(tmp_path.glob(".*tmp*"))


@pytest.mark.parametrize(
    "argv, name",
    [
        (["--runs", "0"], "--runs"),
        (["--runs", "-3"], "--runs"),
        (["--workers", "0"], "--workers"),
        (["--chunk-size", "0"], "--chunk-size"),
        (["--scenarios", "bogus"], "scenarios"),
        (["--scenarios", "X*2"], "scenarios"),
        (["--scenarios", "R*1"], "scenarios"),
        (["--scenarios", "R*abc"], "scenarios"),
        (["--variants", "best"], "variants"),
        (["--seed", "-1"], "--seed"),
        (["--roc-window", "0"], "--roc-window"),
    ],
)
def test_bad_arguments_exit_2_naming_the_argument(argv, name, tmp_path, capsys):
    base = [
        "montecarlo",
        "--runs",
        "1",
        "--out",
        str(tmp_path),
        "--scenarios",
        "nominal",
        "--variants",
        "paper",
        "--no-plots",
        "--quiet",
    ]
    assert cli.main(base + argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("fdi-repro: error: ") and name in err and "\n" == err[-1]
    assert not (tmp_path / "runs.csv").exists()


def test_run_montecarlo_bad_arguments(plan):
    with pytest.raises(ValueError, match=r"^runs must be >= 1"):
        mc.run_montecarlo(0, plan=plan)
    with pytest.raises(ValueError, match=r"^plan must be a MonteCarloPlan"):
        mc.run_montecarlo(1, plan="plan")
    with pytest.raises(ValueError, match=r"^scenarios must be unique"):
        mc.build_plan(["nominal", "nominal"])
    with pytest.raises(ValueError, match=r"^fault_time must be inside the run"):
        mc.build_plan(["nominal"], ["paper"], s=plan.setup, fault_time=5000.0)
    # every scenario's loop is checked when the plan is built, before any run
    with pytest.raises(ValueError, match=r"^scenarios: 'Ti\*1e-06': .*anti-windup diverges"):
        mc.build_plan(["nominal", "Ti*1e-6"], ["paper"], s=plan.setup)
    with pytest.raises(ValueError, match=r"^scenarios: 'R\*1.5@5000': .*outside the 1200 s run"):
        mc.build_plan(["nominal", "R*1.5@5000"], ["paper"], s=plan.setup)
    with pytest.raises(ValueError, match=r"^scenarios: 'nominal,duration=600': a Monte Carlo"):
        mc.build_plan(["nominal,duration=600"], ["paper"], s=plan.setup)
    with pytest.raises(ValueError, match=r"^name must be a column"):
        mc.run_montecarlo(1, plan=plan).column("bogus")


def test_structured_and_settled_arming_variants_equal_their_direct_runs(seeds):
    """The Monte Carlo's structured and settled-arming rows are those of the schemes run
    directly on whole records (their ``run`` with the plan's models)."""
    plan = mc.build_plan(["nominal", "R*1.5", "J*1.5"], ["structured", "settled-arming"], roc=False)
    r = mc.run_montecarlo(N, plan=plan, seed=SEED)
    rec = simulate([sc.config(plan.loop) for sc in plan.scenarios for _ in range(N)], seeds * 3)
    direct = {v.name: v.run(rec, plan.models[v.name]) for v in plan.variants}
    assert direct["settled-arming"].fi_from == 0
    K = rec.y.shape[1]
    kf = np.array([K] * N + [plan.fault_step] * 2 * N)
    for v, res in direct.items():
        sel = r.rows(v)
        det = M.first_onset_after(res.onset, kf)
        np.testing.assert_array_equal(
            r.table["detection_delay_s"][sel], np.where(det >= 0, (det - kf) * plan.Ts, np.nan)
        )
        np.testing.assert_array_equal(
            r.table["false_alarms"][sel], M.false_alarm_counts(res.onset, plan.arm, kf)
        )
        last = res.fi[:, -1]
        assert list(r.table["isolated_parameter"][sel]) == [
            "unknown" if c == 99 else ("R", "Kp")[abs(c) - 1] if c else "" for c in last
        ]
    # the structured scheme names J*1.5 unknown (its target), the paper R or Kp
    s = summarize_table(r)["variants"]["structured"]["scenarios"]["J*1.5"]
    assert s["declared_unknown_120s"] >= 0.75 and "declared_unknown_120s_ci" in s


def test_a_dying_worker_raises_instead_of_hanging(tmp_path):
    """A script without the main guard kills its spawned workers: the run must fail, not hang."""
    import subprocess
    import sys

    script = tmp_path / "unguarded.py"
    script.write_text(
        "from fdi_repro.studies import montecarlo as mc\n"
        "mc.run_montecarlo(2, scenarios=['nominal'], variants=['paper'], workers=2, chunk_size=1,\n"
        "                  progress=False)\n"
    )
    proc = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    assert proc.returncode != 0
    assert "a Monte Carlo worker process died" in proc.stderr


def test_summary_of_the_measures_after_a_drift_and_an_intermittent_fault(result):
    """Issue 18: ``correct_after_drift`` (+ its label counts) for a scenario with a drift,
    ``cleared_after_end`` and ``second_detected`` for one with an intermittent fault, each with
    ``_k``, ``_n`` (censored runs left out) and its Wilson interval; none for a step."""
    from fdi_repro.loop.scenarios import FaultProfile, Scenario

    T = result.table
    sel = np.where((T["variant"] == "paper") & (T["scenario"] == "R*1.5"))[0]
    # the Monte Carlo's per-run table has the columns: empty / NaN for a step
    assert set(T["label_after_drift"][sel].tolist()) == {""}
    assert np.isnan(T["cleared_after_end"][sel]).all() and np.isnan(T["second_detected"][sel]).all()
    plain = summarize_table(result)["variants"]["paper"]["scenarios"]["R*1.5"]
    assert not {"correct_after_drift", "cleared_after_end", "second_detected"} & set(plain)
    T = {k: v.copy() for k, v in T.items()}
    T["label_after_drift"][sel] = ["R+", "Kp-", M.CENSORED, "not yet"]
    T["cleared_after_end"][sel] = [1.0, 0.0, np.nan, 1.0]
    T["second_detected"][sel] = [1.0, 1.0, 1.0, 0.0]
    nominal = result.plan.scenarios[0]
    for sc, keys in (
        (Scenario("R*1.5", (FaultProfile("R", 1.5, 600.0, 30.0),)), "drift"),
        (
            Scenario(
                "R*1.5", (FaultProfile("R", 1.5, 300.0, 0.0, 310.0), FaultProfile("Kp", 0.6, 510.0))
            ),
            "intermittent",
        ),
    ):
        plan = replace(result.plan, scenarios=(nominal, sc))
        d = summarize_table(replace(result, plan=plan, table=T))["variants"]["paper"]["scenarios"]
        d = d["R*1.5"]
        if keys == "drift":
            assert (d["correct_after_drift_k"], d["correct_after_drift_n"]) == (1, 3)
            assert d["correct_after_drift_ci"] == list(M.wilson_interval(1, 3))
            assert d["labels_after_drift"] == {"R+": 1, "Kp-": 1, M.CENSORED: 1, "not yet": 1}
            assert d["censored"]["label_after_drift"] == 1
            assert "cleared_after_end" not in d
        else:
            assert (d["cleared_after_end_k"], d["cleared_after_end_n"]) == (2, 3)
            assert d["censored"]["cleared_after_end"] == 1
            assert (d["second_detected_k"], d["second_detected_n"]) == (3, 4)
            assert d["second_detected_ci"] == list(M.wilson_interval(3, 4))
            assert "correct_after_drift" not in d
    # an intermittent fault without a next one: no second fault to detect
    alone = Scenario("R*1.5", (FaultProfile("R", 1.5, 300.0, 0.0, 310.0),))
    T["second_detected"][sel] = np.nan
    plan = replace(result.plan, scenarios=(nominal, alone))
    d = summarize_table(replace(result, plan=plan, table=T))["variants"]["paper"]["scenarios"]
    assert "cleared_after_end" in d["R*1.5"] and "second_detected" not in d["R*1.5"]
