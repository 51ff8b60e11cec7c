"""The readings search (fdi_repro.studies.readings): the axes, the claims' rules on constructed
runs, the runner against results.reproduce run by hand, the design and its resumption."""

import json
from dataclasses import replace

import numpy as np
import pytest

from fdi_repro.isolate.influence import INFLUENCE_READINGS
from fdi_repro.loop.simulation import LoopConfig
from fdi_repro.schemes.paper.config import DiagnosisConfig
from fdi_repro.studies import readingfiles as RF
from fdi_repro.studies import readingrunner as RR
from fdi_repro.studies import readings as RD
from fdi_repro.studies import readingsearch as RS
from fdi_repro.studies.experiments import RunSummary
from fdi_repro.studies.metrics import run_metrics
from fdi_repro.studies.results import STATUSES

OK, PARTLY, NOT = STATUSES


def summary(delay=2.0, fa=0, par="R", sign=1, first=0.3, mag=0.6, angle=0.0, correct=0.9):
    """A RunSummary with the numbers that the claims look at."""
    return RunSummary(
        detection_delay_s=delay,
        false_alarms_before_fault=fa,
        isolated_parameter=par,
        isolated_sign=sign,
        isolation_delay_s=None,
        isolation_after_detection_s=first,
        fault_magnitude=mag,
        final_angles_deg={"R": angle, "Kp": 180.0 - angle},
        detected_fraction_after=1.0,
        correct_fraction=correct,
    )


F1A_AS_PAPER = summary(delay=30.0, par="R", sign=1, first=0.7, mag=0.6, angle=3.0)
F1B_AS_PAPER = summary(delay=2.0, par="R", sign=-1, first=1.0, mag=-0.5, angle=178.0)


# ------------------------------------------------------------------ the claims' rules
def test_the_paper_s_own_runs_make_every_run_claim_hold():
    got = RD.run_claims(F1A_AS_PAPER, F1B_AS_PAPER, ("R+", "R-"))
    assert set(got) == set(RD.CLAIM_IDS) - {
        "eigenvalues",
        "variance_2pc",
        "two_components",
        "f_table",
        "nominal_samples",
        "relay_pi",
        "f1b_unstable",
    }
    assert all(got.values()), [c for c, v in got.items() if not v]


@pytest.mark.parametrize(
    "change, claim",
    [
        (dict(isolation_after_detection_s=1.01), "F1a.isolated_1s"),  # first R+ 1.01 s late
        (dict(isolation_after_detection_s=1.01), "F1a.isolation"),
        (dict(correct_fraction=0.49), "F1a.isolation"),  # correct on under half
        (dict(final_angles_deg={"R": 15.5, "Kp": 164.5}), "F1a.angle"),  # the limit is 15 deg
        (dict(fault_magnitude=0.44), "F1a.magnitude"),  # 0.15 from 0.6
        (dict(detection_delay_s=39.5), "F1a.detection_delay"),  # max(2 s, 30 %) = 9 s
        (dict(false_alarms_before_fault=1), "no_false_alarm"),
    ],
)
def test_each_f1a_claim_fails_just_past_its_boundary(change, claim):
    assert RD.run_claims(F1A_AS_PAPER, F1B_AS_PAPER, ("R+", "R-"))[claim]
    got = RD.run_claims(replace(F1A_AS_PAPER, **change), F1B_AS_PAPER, ("R+", "R-"))
    assert got[claim] is False


def test_sign_is_the_majority_label_and_faster_compares_the_same_seed():
    base = RD.run_claims(F1A_AS_PAPER, F1B_AS_PAPER, ("Kp-", "Kp+"))
    assert not base["F1a.sign"] and not base["F1b.sign"]
    # F1b detected, F1a not: F1b is faster; neither detected: not
    f1a_missed = replace(F1A_AS_PAPER, detection_delay_s=None)
    assert RD.run_claims(f1a_missed, F1B_AS_PAPER, ("R+", "R-"))["F1b.faster"]
    f1b_missed = replace(F1B_AS_PAPER, detection_delay_s=None)
    assert not RD.run_claims(f1a_missed, f1b_missed, ("R+", "R-"))["F1b.faster"]
    # F1b later than F1a: not faster
    slow = replace(F1B_AS_PAPER, detection_delay_s=31.0)
    assert not RD.run_claims(F1A_AS_PAPER, slow, ("R+", "R-"))["F1b.faster"]
    # the F1b magnitude (not claimed by the paper) is judged against the true -0.5
    assert not RD.run_claims(
        F1A_AS_PAPER, replace(F1B_AS_PAPER, fault_magnitude=-0.66), ("R+", "R-")
    )["F1b.magnitude"]


def _result(fracs: dict, n=10, **axes):
    claims = {c: RD.ClaimScore(round(fracs.get(c, 0.0) * n), n) for c in RD.CLAIM_IDS}
    return RD.ReadingResult(RD.Reading.of(axes), claims)


def test_holding_is_eighty_percent_of_the_seeds():
    assert RD.ClaimScore(40, 50).holds and not RD.ClaimScore(39, 50).holds
    assert not RD.ClaimScore(0, 0).holds
    lo, hi = RD.ClaimScore(40, 50).ci
    assert lo < 0.8 < hi


def test_score_counts_paper_claims_only_and_orders_by_sum_next():
    a = _result({"F1b.magnitude": 1.0, "F1a.angle": 0.5})  # F1b.magnitude: not a claim
    b = _result({"F1a.angle": 0.8})
    assert RD.score(a) == (0, 0.5) and RD.score(b) == (1, 0.8)
    assert max([a, b], key=RD.score) is b
    c = _result({"F1a.angle": 0.8, "F1b.angle": 0.7})
    assert max([b, c], key=RD.score) is c


def test_dominates_needs_more_claims_and_none_worse():
    ref = _result({"F1a.angle": 0.9, "eigenvalues": 0.5}, n=100)
    better = _result({"F1a.angle": 0.9, "eigenvalues": 0.46, "F1b.angle": 0.8}, n=100)
    assert RS.dominates(better, ref)  # a drop of 0.04 <= WORSE
    worse = _result({"F1a.angle": 0.9, "eigenvalues": 0.44, "F1b.angle": 0.8}, n=100)
    assert not RS.dominates(worse, ref)  # 0.06 > WORSE
    same = _result({"F1a.angle": 0.95, "eigenvalues": 0.5}, n=100)
    assert not RS.dominates(same, ref)  # no more claims hold
    # the default key prefers fewer changes at equal claims
    x = _result({"F1b.angle": 0.8}, isolate="latched")
    y = _result({"F1b.angle": 0.8}, isolate="latched", deviation="window")
    assert RS.default_key(x) > RS.default_key(y)


def test_marginal_effects_are_means_minus_the_reference():
    ref = _result({"F1a.angle": 0.5})
    rs = [
        _result({"F1a.angle": 0.6}, isolate="latched"),
        _result({"F1a.angle": 1.0}, isolate="latched", deviation="window"),
        _result({"F1a.angle": 0.2}, isolate="alarm"),
    ]
    eff = RS.marginal_effects(rs, {"isolate": ("alarm", "latched")}, ref)
    assert eff["isolate"]["latched"]["F1a.angle"] == pytest.approx(0.3)
    assert eff["isolate"]["alarm"]["F1a.angle"] == pytest.approx(-0.3)
    # without a reference: main effects, about the mean of all (0.6)
    main = RS.marginal_effects(rs, {"isolate": ("alarm", "latched")})
    assert main["isolate"]["latched"]["F1a.angle"] == pytest.approx(0.2)
    assert main["isolate"]["alarm"]["F1a.angle"] == pytest.approx(-0.4)


# ------------------------------------------------------------------ the axes
def test_the_default_reading_is_the_package_s_configuration():
    p = RD.default_reading().parts()
    assert p.loop == LoopConfig()
    assert p.diagnosis == DiagnosisConfig()
    assert p.influence == INFLUENCE_READINGS["central"]
    assert (p.theta_nom, p.ramp) == ("rls-mean", 0.0)


def test_every_axis_value_is_a_configuration_and_quotes_the_paper():
    for ax in RD.AXES.values():
        assert ax.quote and ax.section and len(ax.values) >= 2, ax.name
        assert len(set(ax.keys)) == len(ax.keys)
        for v in ax.values:
            assert v.reading, (ax.name, v.key)
            p = RD.Reading.of({ax.name: v.key}).parts()  # builds without error
            assert isinstance(p.loop, LoopConfig)
    assert RD.default_reading().literal and not RD.default_reading().oracle
    r = RD.Reading.of(influence="secant-fault", fault="ramp-30")
    assert r.oracle and set(r.departures) == {"influence", "fault"}
    assert RD.Reading.of(sensor_noise="input").parts().loop.noise_var == pytest.approx(1.6e-6)
    assert RD.Reading.of(threshold="paper-unsquared").parts().diagnosis.threshold == pytest.approx(
        35.7573**2, rel=1e-4
    )


@pytest.mark.parametrize(
    "spec, needle",
    [
        (["bogus"], "unknown axis 'bogus'; valid: delay, "),
        ({"delay": ["7"]}, "delay has no value '7'; valid: 5, 4, 6"),
        ({"delay": []}, "delay needs at least one value"),
        ([], "must name at least one axis"),
    ],
)
def test_bad_axes_name_the_valid_ones(spec, needle):
    with pytest.raises(ValueError, match="^axes") as err:
        RD.check_axes(spec)
    assert needle in str(err.value)


def test_check_axes_takes_one_name_or_one_value_whole():
    """A bare string is one axis (or one value), never its letters."""
    assert RD.check_axes("delay") == {"delay": ("5", "4", "6")}
    assert RD.check_axes({"reference": "0.25"}) == {"reference": ("0.25",)}
    assert RD.check_axes(["delay"]) == RD.check_axes("delay")
    with pytest.raises(ValueError, match=r"^axes: unknown axis 'dlay'; valid: delay, "):
        RD.check_axes("dlay")


def test_design_helpers():
    fac = RS.factorial({"isolate": ("alarm", "latched"), "deviation": ("sample", "window")})
    assert len(fac) == 4 and len({r.key for r in fac}) == 4
    one = RS.one_axis_changes(RD.default_reading(), RD.check_axes(["isolate", "deviation"]))
    assert len(one) == 1 + 1 + 2 and one[0] == RD.default_reading()
    assert all(len(r.changes) <= 1 for r in one)


# ------------------------------------------------------------------ the runner
SEEDS = (0, 1, 2, 3, 4, 5, 6, 7)


def _by_hand(reading, seeds):
    """The reading's per-seed summaries and majority labels through results.reproduce."""
    sums_a, sums_b, maj = [], [], []
    for sd in seeds:
        for fault, out in (("F1a", sums_a), ("F1b", sums_b)):
            rep = reading.reproduce(sd, fault)
            res = rep.result
            run = 0 if fault == "F1a" else 1
            cfg = res.record.configs[run]
            f = cfg.faults[0]
            m = run_metrics(
                res.onset[run : run + 1],
                res.fd[run : run + 1],
                cfg.fault_step(f),
                res.config.arm_step(res.record.Ts),
                res.record.Ts,
                res.imx.names,
                np.sign(f.factor - 1),
                f.factor - 1,
                fi=res.fi[run : run + 1],
                fm_tail=res.fm[run : run + 1, -90:],
                an_tail=res.an[run : run + 1, -90:],
            )
            out.append(rep.summaries[fault])
            maj.append((fault, m["label_majority"][0]))
    return sums_a + sums_b, [lab for f, lab in maj if f == "F1a"] + [
        lab for f, lab in maj if f == "F1b"
    ]


@pytest.mark.parametrize(
    "axes, with_false_alarms",
    [
        (
            dict(
                isolation_space="scaled",
                deviation="since-onset",
                isolate="latched",
                theta_nom="batch-ls",
                influence="secant-fault",
                release="5",
            ),
            True,
        ),
        (
            dict(training="same-run", fault="ramp-30", deviation="window", influence="asymptotic"),
            False,
        ),
    ],
)
def test_a_reading_scored_by_the_runner_equals_it_run_by_hand(axes, with_false_alarms):
    reading = RD.Reading.of(axes)
    runner = RR.Runner(SEEDS)
    sums, maj = runner.run_summaries(reading)
    hand_sums, hand_maj = _by_hand(reading, SEEDS)
    assert sums == hand_sums
    assert maj == hand_maj
    # seeds with a false alarm before the fault are among them (the since-onset mean then
    # needs the whole record: the runner's shortcut must not change it)
    assert any(s.false_alarms_before_fault for s in sums) == with_false_alarms
    res = runner.evaluate(reading)
    n = len(SEEDS)
    for c in res.claims:
        if c in (
            "eigenvalues",
            "variance_2pc",
            "two_components",
            "f_table",
            "nominal_samples",
            "relay_pi",
            "f1b_unstable",
        ):
            continue
        want = sum(
            RD.run_claims(hand_sums[i], hand_sums[n + i], (hand_maj[i], hand_maj[n + i]))[c]
            for i in range(n)
        )
        assert res.claims[c] == RD.ClaimScore(want, n), c


def test_offline_claims_match_the_comparison_evidence():
    # the PCA claims over training runs use the rules and runs of results.seed_evidence
    from fdi_repro.studies.results import reproduce

    reading = RD.Reading.of(startup="20")
    p = reading.parts()
    rep = reproduce(loop=p.loop, diagnosis=p.diagnosis, seeds=SEEDS)
    res = RR.Runner(SEEDS).evaluate(reading)
    for c in (
        "eigenvalues",
        "variance_2pc",
        "f_table",
        "nominal_samples",
        "relay_pi",
        "f1b_unstable",
    ):
        st = rep.evidence.statuses[c]
        k = sum(x == OK for x in st) * (len(SEEDS) if len(st) == 1 else 1)
        assert res.claims[c].k == k, c


def test_runner_refuses_bad_seeds():
    with pytest.raises(ValueError, match="^seeds"):
        RR.Runner([1, 1])
    with pytest.raises(ValueError, match="^seeds"):
        RR.Runner([])


# ------------------------------------------------------------------ the search
AX = {
    "isolate": ("alarm", "latched"),
    "deviation": ("sample", "since-onset"),
    "isolation_space": ("theta", "scores"),
}


def test_search_runs_a_small_factorial_whole():
    sr = RS.search((0, 1, 2), AX, max_factorial=8, validation_seeds=(50, 51, 52), progress=False)
    assert set(sr.stages) >= {"factorial", "validation"}
    assert len({r.reading.key for r in sr.results}) == 8
    assert RD.default_reading().key in sr.validation
    assert sr.best("any").reading.key in sr.validation


def test_search_stages_and_resume(monkeypatch):
    states = []
    sr = RS.search(
        (0, 1),
        AX,
        max_factorial=4,
        validation_seeds=(50, 51),
        progress=False,
        checkpoint=states.append,
    )
    assert {"screening", "factorial", "coordinate", "claims", "validation"} <= set(sr.stages)
    assert sr.stages["screening"]["readings"] == 1 + 3
    assert len(sr.stages["factorial"]["axes"]) <= 2  # 2 x 2 <= 4 readings
    # resuming from the final checkpoint evaluates nothing again and finds the same
    calls = []
    orig = RR.Runner.evaluate

    def counting(self, reading, stage=""):
        calls.append(reading.key)
        return orig(self, reading, stage)

    monkeypatch.setattr(RR.Runner, "evaluate", counting)
    again = RS.search(
        (0, 1), AX, max_factorial=4, validation_seeds=(50, 51), progress=False, done=states[-1]
    )
    assert calls == []
    assert [r.to_json() for r in again.results] == [r.to_json() for r in sr.results]
    # from a partial checkpoint only the rest is run
    calls.clear()
    part = states[-1] | {"results": states[-1]["results"][:3], "validation": []}
    RS.search((0, 1), AX, max_factorial=4, validation_seeds=(50, 51), progress=False, done=part)
    assert len(calls) == len(sr.results) - 3 + len(sr.validation)
    # the final checkpoint is the whole search
    loaded = RS.load_state(states[-1])
    assert [r.to_json() for r in loaded.results] == [r.to_json() for r in sr.results]
    assert loaded.default_candidate().reading == sr.default_candidate().reading


def test_a_small_factorial_is_saved_after_each_stage():
    """Without the periodic saves (every 1e9 s) the state is saved after the reference
    reading, after the factorial stage (it saved nothing before issue 16) and at the end."""
    states = []
    RS.search(
        (0, 1),
        {"isolate": ("latched", "alarm")},
        validation_seeds=(),
        progress=False,
        checkpoint=states.append,
        checkpoint_every=1e9,
    )
    assert [len(st["results"]) for st in states] == [1, 2, 2]
    assert "factorial" not in states[0]["design"] and "factorial" in states[1]["design"]
    assert "total_s" in states[2]["design"]


def test_an_interrupted_search_saves_what_it_completed(monkeypatch):
    states = []
    orig = RR.Runner.evaluate
    calls = []

    def interrupted(self, reading, stage=""):
        calls.append(reading.key)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return orig(self, reading, stage)

    monkeypatch.setattr(RR.Runner, "evaluate", interrupted)
    with pytest.raises(KeyboardInterrupt):
        RS.search(
            (0, 1),
            AX,
            max_factorial=8,
            validation_seeds=(),
            progress=False,
            checkpoint=states.append,
            checkpoint_every=1e9,
        )
    last = states[-1]
    assert len(last["results"]) == 2 and "factorial" not in last["design"]
    # resuming runs only the rest
    monkeypatch.setattr(RR.Runner, "evaluate", orig)
    sr = RS.search((0, 1), AX, max_factorial=8, validation_seeds=(), progress=False, done=last)
    assert len(sr.results) == 8


@pytest.mark.parametrize(
    "state",
    [
        {"claim_ids": list(RD.CLAIM_IDS), "results": []},  # no base
        {"claim_ids": list(RD.CLAIM_IDS), "base": {}, "results": [{"bogus": 1}]},
        {"claim_ids": list(RD.CLAIM_IDS), "base": {}, "results": "xyz"},
        {"claim_ids": ["other"]},
    ],
)
def test_check_state_refuses_an_incomplete_checkpoint(state):
    with pytest.raises(ValueError, match=r"^done: "):
        RS.check_state(state)


def test_search_refuses_overlapping_validation_seeds():
    with pytest.raises(ValueError, match="^validation_seeds"):
        RS.search((0, 1), ["isolate"], validation_seeds=(1, 2), progress=False)


def test_search_json_and_csv_shapes():
    sr = RS.search((0, 1), {"isolate": ("alarm", "latched")}, validation_seeds=(), progress=False)
    d = RF.search_json(sr)
    assert d["axes"] == {"isolate": ["alarm", "latched"]}
    assert len(d["readings"]) == 2
    for r in d["readings"]:
        assert set(r["axes"]) == set(RD.AXIS_NAMES)
        assert set(r["claims"]) == set(RD.CLAIM_IDS)
        assert all(0.0 <= v <= 1.0 for v in r["claims"].values())
    assert set(d["best"]["per_claim"]) == set(RD.CLAIM_IDS)
    rows = list(RF.search_csv_rows(sr))
    assert rows[0][:5] == list(RF.CSV_HEAD) and rows[0][-6:] == list(RF.CSV_TAIL)
    assert len(rows) == 1 + 2 * len(RD.CLAIM_IDS)


# ------------------------------------------------------------------ the command
def _cli(argv):
    from fdi_repro.cli import main

    return main(argv)


def test_cli_readings_writes_its_outputs_and_resumes(tmp_path, capsys):
    import csv
    import json

    out = tmp_path / "r"
    argv = [
        "readings",
        "--seeds",
        "3",
        "--out",
        str(out),
        "--axes",
        "isolate",
        "deviation=sample,window",
        "--validation-seeds",
        "2",
        "--quiet",
    ]
    assert _cli(argv) == 0
    data = json.loads((out / "readings.json").read_text())
    assert data["axes"] == {"deviation": ["sample", "window"], "isolate": ["latched", "alarm"]}
    assert len(data["readings"]) == 4 and data["seeds"] == [0, 1, 2]
    assert {"per_claim", "overall", "default", "current_default"} <= set(data["best"])
    for r in data["readings"]:
        assert set(r["claims"]) == set(RD.CLAIM_IDS)
    with open(out / "readings.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert len(rows) == 1 + 4 * len(RD.CLAIM_IDS)
    for name in ("heatmap.png", "marginals.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()
    assert _cli(argv + ["--resume"]) == 0
    assert "resuming: 4 readings" in capsys.readouterr().out
    assert json.loads((out / "readings.json").read_text())["readings"] == data["readings"]
    # a checkpoint of another search is refused
    assert (
        _cli(
            [
                "readings",
                "--seeds",
                "4",
                "--out",
                str(out),
                "--axes",
                "isolate",
                "deviation=sample,window",
                "--validation-seeds",
                "2",
                "--quiet",
                "--resume",
            ]
        )
        == 2
    )
    assert "--resume:" in capsys.readouterr().err


@pytest.mark.parametrize(
    "content, needle",
    [
        ('{"meta": {"seeds": [0', "is truncated or corrupt (Expecting "),
        ("\x00\xff\xfe", "is truncated or corrupt"),
        ("[1, 2]", "is not a checkpoint of fdi-repro readings"),
        (None, "is truncated or corrupt (done: not a complete checkpoint"),
    ],
)
def test_cli_readings_names_a_corrupt_checkpoint_and_how_to_restart(
    tmp_path, capsys, monkeypatch, content, needle
):
    out = tmp_path / "r"
    out.mkdir()
    ck = out / "readings-checkpoint.json"
    meta = {"seeds": [0], "validation_seeds": [], "axes": {"isolate": ["latched"]}}
    if content is None:  # the right search, its readings unreadable
        body = {"meta": meta | {"max_factorial": 8000}, "claim_ids": list(RD.CLAIM_IDS)}
        content = json.dumps(body | {"base": {}, "results": [{"x": 1}]})
    ck.write_bytes(content.encode("latin-1"))
    monkeypatch.setattr(RS, "search", None)  # never reached
    argv = ["readings", "--seeds", "1", "--out", str(out), "--axes", "isolate=latched"]
    assert _cli(argv + ["--validation-seeds", "0", "--quiet", "--resume"]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"fdi-repro: error: --resume: {ck} ") and needle in err
    assert "delete it to start the search afresh" in err and len(err.splitlines()) == 1


def test_cli_readings_interrupted_keeps_its_checkpoint(tmp_path, capsys, monkeypatch):
    orig = RR.Runner.evaluate
    calls = []

    def interrupted(self, reading, stage=""):
        calls.append(reading.key)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return orig(self, reading, stage)

    monkeypatch.setattr(RR.Runner, "evaluate", interrupted)
    out = tmp_path / "r"
    argv = ["readings", "--seeds", "2", "--out", str(out), "--axes", "isolate"]
    argv += ["--validation-seeds", "0", "--quiet"]
    assert _cli(argv) == 130
    err = capsys.readouterr().err.splitlines()
    assert err[-1] == "fdi-repro: interrupted" and "--resume goes on from them" in err[-2]
    saved = json.loads((out / "readings-checkpoint.json").read_text())
    assert len(saved["results"]) == 1
    monkeypatch.setattr(RR.Runner, "evaluate", orig)
    assert _cli(argv + ["--resume", "--no-plots"]) == 0
    assert "resuming: 1 readings" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--axes", "bogus"], "--axes: unknown axis 'bogus'; valid: delay, sensor_noise"),
        (["--axes", "delay=9"], "--axes: delay has no value '9'; valid: 5, 4, 6"),
        (["--axes", "delay="], "--axes: delay= needs at least one value"),
        (["--seeds", "0"], "--seeds"),
        (["--max-factorial", "0"], "--max-factorial"),
    ],
)
def test_cli_readings_errors(tmp_path, capsys, argv, needle):
    assert _cli(["readings", "--out", str(tmp_path / "x"), "--quiet"] + argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("fdi-repro: error: ") and needle in err


def test_every_fault_axis_value_has_its_ramp():
    assert set(RD.FAULT_RAMPS_S) == set(RD.AXES["fault"].keys)
    assert RD.Reading.of(fault="ramp-30").parts().ramp == 30.0
    assert RD.Reading.of(fault="abrupt").parts().ramp == 0.0
