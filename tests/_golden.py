"""Comparison of computed results with stored references recorded on another machine.

What is equal where (the README's "Numbers on any machine"):

* **Identical on one machine**: a run's results do not depend on the batch it is simulated in,
  on the number of threads, on the chunking of a Monte Carlo, or on a rerun.  Those tests
  compare bit for bit (``np.testing.assert_array_equal``).
* **Equal to a tolerance on any x86-64 machine**: OpenBLAS picks its kernels for the CPU it
  runs on, so the plant's discretisation (scipy's ``expm``) differs in the last bits between
  machines and everything downstream with it.  Continuous signals are held to stored references
  relative to their own scale (:data:`RTOL`); decisions (alarms, onsets, isolation labels,
  counts) must be identical.

The tolerances are what the arithmetic justifies: moving every discretised matrix by one unit
in the last place (``tests/test_portability.py``) moves the loop signals by about 2e-14 of their
scale and the RLS estimates and everything computed from them by about 3e-10 (the start-up
estimator, ``P(0) = 1e3 I`` with a small dither, amplifies its input's rounding ~1e4 times).
The tolerances are about 50 and 30 times those, far below any change of the algorithm.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: Outputs of the pre-kernel (numpy) implementation, recorded on another machine
#: (tests/data/make_reference_numpy.py, commit a9a3407).
REFERENCE = Path(__file__).parent / "data" / "reference_numpy_engine.npz"

#: Loop signals (r, y, u, x): relative to max |reference|.
RTOL_SIGNAL = 1e-12
#: Estimates and what is computed from them (theta, tau, T², angles, magnitudes, scores).
RTOL_ESTIMATE = 1e-8

#: Tolerance per stored signal of the paper's experiments.
RTOL = {
    "r": RTOL_SIGNAL,
    "y": RTOL_SIGNAL,
    "u": RTOL_SIGNAL,
    "x": RTOL_SIGNAL,
    "theta": RTOL_ESTIMATE,
    "tau": RTOL_ESTIMATE,
    "cd": RTOL_ESTIMATE,
    "an": RTOL_ESTIMATE,
    "fm": RTOL_ESTIMATE,
    "scores": RTOL_ESTIMATE,
}
#: Decisions: compared exactly.
DECISIONS = ("fd", "onset", "fi")


def relative_deviation(actual, reference) -> float:
    """Largest ``|actual - reference|`` relative to the reference's scale ``max |reference|``,
    over the finite entries (where NaN or inf sit must agree: checked by the caller)."""
    a = np.asarray(actual, dtype=float)
    b = np.asarray(reference, dtype=float)
    if a.shape != b.shape:
        raise AssertionError(f"shape {a.shape} != reference shape {b.shape}")
    fin = np.isfinite(b)
    if not fin.any():
        return 0.0
    scale = max(float(np.max(np.abs(b[fin]))), 1e-300)
    return float(np.max(np.abs(a[fin] - b[fin])) / scale)


def assert_close_to_reference(actual, reference, rtol: float, name: str) -> None:
    """A continuous signal equals its stored reference within ``rtol`` of its scale, with NaN
    and inf in the same places."""
    a = np.asarray(actual, dtype=float)
    b = np.asarray(reference, dtype=float)
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=f"{name}: NaN pattern")
    np.testing.assert_array_equal(np.isinf(a), np.isinf(b), err_msg=f"{name}: inf pattern")
    dev = relative_deviation(a, b)
    assert dev <= rtol, f"{name}: deviates by {dev:.2e} of its scale (tolerance {rtol:.0e})"


def assert_decisions_equal(actual, reference, name: str) -> None:
    """Decisions (bools, ints, labels) are identical."""
    np.testing.assert_array_equal(np.asarray(actual), np.asarray(reference), err_msg=name)


def assert_experiments_match(res, ref) -> None:
    """The paper's experiments (a DiagnosisResult) against ``reference_numpy_engine.npz``:
    every stored signal within its :data:`RTOL`, every decision identical."""
    for key, rtol in RTOL.items():
        value = getattr(res.record, key) if key in ("r", "y", "u", "x") else getattr(res, key)
        assert_close_to_reference(value, ref[key], rtol, key)
    for key in DECISIONS:
        assert_decisions_equal(getattr(res, key), ref[key], key)
    assert res.onset.any() and (res.fi != 0).any()  # the comparison is not vacuous


#: Monte Carlo variants whose definition did not change since the numpy engine (t2+q and
#: signal-pca now use limits of their own statistic, limit-window is new).
MC_VARIANTS = (
    "paper",
    "projection",
    "secant",
    "limit-mean",
    "limit-chi2",
    "no-feedback",
    "constant-forgetting",
)


def assert_montecarlo_matches(ref, s) -> None:
    """20 Monte Carlo runs (seed 7) of :data:`MC_VARIANTS` on set-up ``s`` against the stored
    per-run table and ROC scores: numbers within :data:`RTOL_ESTIMATE` (they are all computed
    from the estimates), labels, counts and NaN patterns identical."""
    from fdi_repro.studies import montecarlo as mc

    r = mc.run_montecarlo(20, seed=7, plan=mc.build_plan(variants=MC_VARIANTS, s=s))
    keep = np.isin(ref["mc_variant"], MC_VARIANTS)
    assert keep.sum() == r.table["variant"].size
    compared = 0
    for key, v in r.table.items():
        if "mc_" + key not in ref:
            continue  # a column added since (correct_fraction)
        want = ref["mc_" + key][keep]
        if key.startswith("label_"):
            # issue 16: a detected run whose horizon falls past the end is "censored"; the
            # reference engine scored it "undetected" (the only deliberate change)
            was = (np.asarray(v) == "censored") & ref["mc_detected"][keep]
            v = np.where(was, "undetected", np.asarray(v, dtype=object))
        if key == "true_label":
            # issue 17: the truth of a parameter with no signature (J, the sensor gain) is
            # "unknown", the answer a right scheme gives; the reference named the parameter
            known = [f"{p}{sign}" for p in s.imx.names for sign in "+-"] + ["none"]
            want = np.where(np.isin(want, known), want, "unknown")
        if v.dtype == object or v.dtype.kind in "biu":
            assert_decisions_equal(np.asarray(v).astype(want.dtype), want, key)
        else:
            assert_close_to_reference(v, want, RTOL_ESTIMATE, key)
        compared += 1
    for m in ("T2", "constant-forgetting T2"):
        for part in ("nominal_region", "after_fault", "fault_window"):
            want = ref[f"mcroc_{m}_{part}"]
            assert_close_to_reference(r.roc[m][part], want, RTOL_ESTIMATE, f"{m} {part}")
    assert compared > 10  # the comparison is not vacuous
