"""The stored results of the ``works`` chapter are those of today's code (tools/works_study.py).

The chapter loads its Monte Carlo runs, their summary, the ablation and the noise table from
``book/data/`` instead of simulating them on every build.  These tests recompute a few runs of
every file with the package as it is and compare: a change of the code that moves the
chapter's numbers makes them fail until the script is rerun.  Decisions (labels, codes, alarm
samples, counts) must be identical, continuous values equal to the tolerance of
tests/_golden.py.
"""

from __future__ import annotations

import gzip
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from _golden import RTOL_ESTIMATE

from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.schemes import registry
from fdi_repro.studies import experiments as ex
from fdi_repro.studies import montecarlo as mc
from fdi_repro.studies.stored import load_runs

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("works_study", ROOT / "tools" / "works_study.py")
study = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(study)

#: The Monte Carlo slice recomputed: runs 0..N-1 of a few scenarios, by the three schemes.
N = 3
SCEN = ["nominal", "R*1.5", "Kp*0.5", "J*1.5"]
#: The ablation's scenarios and schemes recomputed (every scheme on two scenarios).
AB_SCEN = ["R*0.5", "J*1.5"]


def _close(a, b, name):
    a = np.asarray([np.nan if x is None else x for x in a], dtype=float)
    b = np.asarray([np.nan if x is None else x for x in b], dtype=float)
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=name)
    ok = ~np.isnan(a)
    np.testing.assert_allclose(a[ok], b[ok], rtol=RTOL_ESTIMATE, atol=1e-9, err_msg=name)


def _same_head(old, new, name):
    assert old["fi_end"] == new["fi_end"], name
    assert old["first_onset_after_fault"] == new["first_onset_after_fault"], name
    _close(old["magnitude_end"], new["magnitude_end"], name)


@pytest.fixture(scope="module")
def stored():
    return load_runs(study.RUNS_FILE, mc.build_plan(variants=list(study.VARIANTS), roc=False))


@pytest.fixture(scope="module")
def summary():
    with gzip.open(study.SUMMARY_FILE, "rt", encoding="utf-8") as fh:
        return json.load(fh)


def test_the_stored_runs_are_todays(stored):
    assert stored.n_runs == study.N_RUNS and stored.seed == ex.DEFAULT_SEED
    fresh = mc.run_montecarlo(N, plan=mc.build_plan(SCEN, list(study.VARIANTS), roc=False))
    for v in study.VARIANTS:
        for nm in SCEN:
            old = {c: stored.column(c, v, nm)[:N] for c in stored.table}
            new = {c: fresh.column(c, v, nm) for c in stored.table}
            np.testing.assert_array_equal(old["seed"], new["seed"])
            assert list(old["true_label"]) == list(new["true_label"]), (v, nm)
            for c in (*study.COLUMNS, "true_delta"):
                _close(old[c], new[c], f"{v} {nm} {c}")


def test_the_stored_summary_is_the_summary_of_the_stored_runs(stored, summary):
    cfg = summary["config"]
    assert cfg["runs_per_scenario"] == study.N_RUNS
    assert cfg["variants"] == list(study.VARIANTS)
    assert cfg["scenarios"] == [s.name for s in stored.plan.scenarios]
    n_checked = 0
    for v in study.VARIANTS:
        for s in stored.plan.scenarios:
            if not s.is_fault:
                continue
            d = summary["variants"][v]["scenarios"][s.name]
            delay = stored.column("detection_delay_s", v, s.name)
            assert d["detected_fraction_k"] == int(np.isfinite(delay).sum()), (v, s.name)
            assert d["detected_fraction_n"] == study.N_RUNS
            if "held_fraction" in d:
                held = stored.column("held_isolation_s", v, s.name)
                assert d["held_fraction"] == pytest.approx(np.mean(np.isfinite(held)))
                n_checked += 1
    assert n_checked >= 20


def _ablation_slice():
    loop = LoopConfig()
    train = simulate(loop, [ex.setup().diagnosis.training_seed])
    schemes = registry.resolve(list(study.AB_SCHEMES))
    models = mc.fit_models(schemes, train, loop)
    kf, arm = study.steps(loop, models["structured"].config.arm)
    return {nm: study.evaluate(schemes, models, loop, nm, study.HEAD, kf, arm) for nm in AB_SCEN}


def test_the_stored_ablation_is_todays():
    old = json.loads(study.ABLATION_FILE.read_text(encoding="utf-8"))
    assert old["runs"] == study.AB_RUNS and old["head_runs"] == study.HEAD
    assert list(old["schemes"]) == list(study.AB_SCHEMES)
    new = _ablation_slice()
    for nm in AB_SCEN:
        for v in study.AB_SCHEMES:
            o = old["results"][v][nm]
            assert o["n_runs"] == study.AB_RUNS
            _same_head(o["head"], new[nm][v]["head"], f"ablation {v} {nm}")
            # the stored fractions are the counts they print
            for key in ("detected_within", "unknown_declared", "named_template"):
                f = o[key]
                assert f["value"] == pytest.approx(f["k"] / f["n"]), (v, nm, key)


def test_the_stored_noise_table_is_todays():
    old = json.loads(study.NOISE_FILE.read_text(encoding="utf-8"))
    assert old["runs"] == study.NOISE_RUNS
    assert [lv["noise_factor"] for lv in old["levels"]] == list(study.NOISE_LEVELS)
    for i in (0, len(study.NOISE_LEVELS) - 1):  # the paper's noise and the largest
        lv = old["levels"][i]
        new = study.noise_level(lv["noise_factor"], ("R*0.9", "J*1.5"), n_runs=study.HEAD)
        for nm, e in new.items():
            _same_head(lv["scenarios"][nm]["head"], e["head"], f"noise x{lv['noise_factor']} {nm}")
