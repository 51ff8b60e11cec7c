"""The stored results of the ``beyond`` chapter are those of today's code (tools/beyond_study.py).

The chapter loads its Monte Carlo runs, their summary, the dither study and the exercises'
sweeps from ``book/data/`` instead of simulating them on every build.  These tests recompute a
few runs of every file with the package as it is and compare: a change of the code that moves
the chapter's numbers makes them fail until the script is rerun.  Decisions (labels, counts)
must be identical, continuous values equal to the tolerance of tests/_golden.py.
"""

from __future__ import annotations

import gzip
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from _golden import RTOL_ESTIMATE

from fdi_repro.studies import experiments as ex
from fdi_repro.studies import montecarlo as mc
from fdi_repro.studies.dither import HEAD_RUNS, dither_study
from fdi_repro.studies.stored import load_runs

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("beyond_study", ROOT / "tools" / "beyond_study.py")
study = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(study)

#: The slice recomputed: runs 0..N-1 of a few scenarios, by the schemes of three families.
N = 4
SCEN = ["nominal", "R*1.5", "Kp*0.5", "J*1.5"]
VAR = ["paper", "secant", "no-feedback", "constant-forgetting-20", "signal-pca"]


@pytest.fixture(scope="module")
def stored():
    plan = mc.build_plan(mc.DEFAULT_SCENARIOS, study.VARIANTS)
    return load_runs(study.RUNS_FILE, plan)


@pytest.fixture(scope="module")
def summary():
    with gzip.open(study.SUMMARY_FILE, "rt", encoding="utf-8") as fh:
        return json.load(fh)


@pytest.fixture(scope="module")
def fresh():
    return mc.run_montecarlo(N, plan=mc.build_plan(SCEN, VAR))


def _close(a, b, name):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=name)
    ok = ~np.isnan(a)
    np.testing.assert_allclose(a[ok], b[ok], rtol=RTOL_ESTIMATE, atol=1e-9, err_msg=name)


def test_the_stored_runs_are_todays(stored, fresh):
    assert stored.n_runs == study.N_RUNS and stored.seed == ex.DEFAULT_SEED
    for v in VAR:
        for nm in SCEN:
            old = {c: stored.column(c, v, nm)[:N] for c in stored.table}
            new = {c: fresh.column(c, v, nm) for c in stored.table}
            np.testing.assert_array_equal(old["seed"], new["seed"])
            for c in ("true_label", *(k for k in study.COLUMNS if k.startswith("label_"))):
                assert list(old[c]) == list(new[c]), (v, nm, c)
            for c in ("detection_delay_s", "magnitude", "true_delta"):
                _close(old[c], new[c], f"{v} {nm} {c}")
    for m in study.ROC:
        for nm in SCEN:
            a = stored.roc[m]["fault_window"][stored.roc_scenario == nm][:N]
            b = fresh.roc[m]["fault_window"][fresh.roc_scenario == nm]
            _close(a, b, f"ROC {m} {nm}")


def test_the_stored_summary_is_the_summary_of_the_stored_runs(stored, summary):
    cfg = summary["config"]
    assert cfg["runs_per_scenario"] == study.N_RUNS
    assert cfg["variants"] == list(stored.plan.variant_names)
    assert set(cfg["variants"]) == set(study.VARIANTS)
    assert cfg["scenarios"] == [s.name for s in stored.plan.scenarios]
    n_checked = 0
    for v in study.VARIANTS:
        for s in stored.plan.scenarios:
            if not s.is_fault:
                continue
            d = summary["variants"][v]["scenarios"][s.name]
            delay = stored.column("detection_delay_s", v, s.name)
            assert d["detected_fraction_k"] == int(np.isfinite(delay).sum())
            assert d["detected_fraction_n"] == study.N_RUNS
            if "correct_end_k" in d:
                end = stored.column("label_end", v, s.name)
                truth = stored.column("true_label", v, s.name)
                assert d["correct_end_k"] == int(np.sum(end == truth))
                n_checked += 1
    assert n_checked >= 100
    # the ROC's matched-window false-alarm probability of T2, from the stored scores
    free = stored.roc_scenario == "nominal"
    op = summary["roc"]["T2"]["operating_point"]
    lim = summary["setup"]["t2_limits"]["paper"]
    assert op["pfa_matched_window"] == pytest.approx(
        np.mean(stored.roc["T2"]["fault_window"][free] > lim)
    )


def test_the_stored_dither_study_is_todays():
    old = json.loads(study.DITHER_FILE.read_text(encoding="utf-8"))
    assert old["n_runs"] == study.DITHER_RUNS
    pick = [0, 2]  # no dither, and 0.3 of the paper's
    new = dither_study([old["levels"][i]["scale"] for i in pick], n_runs=HEAD_RUNS)
    for i, lv in zip(pick, new["levels"]):
        o = old["levels"][i]
        assert (o["scale"], o["n_components"]) == (lv["scale"], lv["n_components"])
        assert o["limit"] == pytest.approx(lv["limit"], rel=1e-9)
        for nm, h in lv["head"].items():
            assert o["head"][nm]["false_alarms"] == h["false_alarms"], (o["scale"], nm)
            assert o["head"][nm]["label_120s"] == h["label_120s"], (o["scale"], nm)
            _close(
                [np.nan if x is None else x for x in o["head"][nm]["detection_delay_s"]],
                [np.nan if x is None else x for x in h["detection_delay_s"]],
                f"dither {o['scale']} {nm}",
            )


def test_the_stored_false_alarms_and_sweeps_are_todays():
    old = json.loads(study.EXTRA_FILE.read_text(encoding="utf-8"))
    fa = old["false_alarms"]
    r = mc.run_montecarlo(len(fa["head"]), plan=mc.build_plan(["nominal"], ["paper"], roc=False))
    assert r.column("false_alarms", "paper", "nominal").tolist() == fa["head"]
    s = fa["slices"]
    # the slices are consistent with each other: 0-999 is the union of its two halves
    assert s["0-999"]["k_runs"] == s["0-499"]["k_runs"] + s["500-999"]["k_runs"]
    assert s["0-999"]["count"] == s["0-499"]["count"] + s["500-999"]["count"]
    base = ex.setup()
    for row in old["gain_sweep"]["rows"][:2]:  # the limit of each gain, from today's set-up
        from dataclasses import replace

        sg = ex.setup(diagnosis=replace(base.diagnosis, gain=row["gain"]))
        assert row["limit"] == pytest.approx(sg.nominal.limit, rel=1e-9)
