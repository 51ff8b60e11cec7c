"""The target measures of issue 10 computed from a :class:`~fdi_repro.schemes.base.SchemeResult`.

One function, :func:`evaluate_scenario`, turns the per-sample output of any scheme on the
``N`` runs of one scenario into the numbers of the targets table, each fraction with its 95 %
Wilson interval (:func:`fdi_repro.studies.metrics.wilson_interval`) and its number of runs:

* fault-free runs: false alarms per hour (exact Poisson interval) and the fraction of runs with
  at least one (alarm onsets from the arming time to the end);
* fault runs: detected within ``horizon`` (120 s) of the fault; parameter and sign correct
  ``horizon`` after the detection (the label then, as ``correct_120s`` of the Monte Carlo);
  time from the fault to a *correct, held* isolation — the first sample from which the
  isolation names the true parameter and sign at every remaining sample of the run (a run
  that never holds it counts as infinitely late in the median); for faults outside the
  templates, "declared unknown" ``horizon`` after the detection and "named R or Kp" at any
  sample after the fault.

Labels: ``"R+"``, ``"Kp-"``... for codes ``+-(j + 1)``, ``"unknown"`` for
:data:`~fdi_repro.isolate.influence_matrix.UNKNOWN`, ``"not yet"`` for 0 while the alarm is on,
``"none"`` for 0 with the alarm off, ``"undetected"`` when there is no detection, ``"censored"``
when the horizon after the detection falls past the end of the run (not observed: left out of
the fraction, issue 16).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import check_positive
from ..schemes.base import SchemeResult
from . import metrics as M
from .pipeline import Truth, Truths, scheme_metrics

__all__ = ["TARGETS", "evaluate_scenario", "fraction"]

#: The targets of issue 10 (value and direction).
TARGETS = {
    "false_alarms_per_hour": ("<=", 0.5),
    "fraction_runs_with_false_alarm": ("<=", 0.02),
    "detected_within_120s": (">=", 0.99),
    "correct_120s_after_detection": (">=", 0.95),
    "median_time_to_held_isolation_s": ("<=", 30.0),
    "unknown_declared": (">=", 0.80),
    "cost_ratio": ("<=", 3.0),
}


def fraction(k: int, n: int) -> dict[str, Any]:
    """``{"value", "k", "n", "low", "high"}`` of a fraction with its 95 % Wilson interval."""
    lo, hi = M.wilson_interval(int(k), int(n))
    return {
        "value": (k / n) if n else float("nan"),
        "k": int(k),
        "n": int(n),
        "low": lo,
        "high": hi,
    }


def evaluate_scenario(
    result: SchemeResult,
    parameter: str | None,
    factor: float,
    fault_step: int,
    arm_step: int,
    horizon_s: float = 120.0,
) -> dict[str, Any]:
    """Target measures of one scenario (all runs of ``result`` share the scenario).

    The per-run numbers are those of :func:`fdi_repro.studies.pipeline.scheme_metrics` (the
    definitions of the Monte Carlo too); this function summarises them with intervals.  A run
    whose horizon falls past its end is *censored*: left out of the fraction's ``n`` and
    counted in ``censored``.

    Parameters
    ----------
    result : SchemeResult
    parameter : str or None
        Faulty parameter (None: fault-free).
    factor : float
        Fault factor (``gamma -> factor gamma``).
    fault_step : int
        First faulty sample (ignored without a fault).
    arm_step : int
        First monitored sample (false alarms count from here to the fault or the end).
    horizon_s : float
        Detection window and isolation horizon [s] (120 s).

    Returns
    -------
    dict
        ``n_runs``, ``false_alarms`` (``count``, ``hours``, ``per_hour``, ``per_hour_ci``,
        ``fraction_runs``) and, for a fault, ``detected_within`` , ``correct_after_detection``,
        ``correct_end``, ``held``, ``median_time_to_held_isolation_s``, ``detection_delay_s``,
        ``labels_after_detection`` (counts), ``unknown_declared``, ``named_template``,
        ``magnitude_median`` and ``censored`` (``detected_within``: undetected runs that end
        before the horizon; ``after_detection``: detected runs whose horizon after the
        detection falls past their end).
    """
    if not isinstance(result, SchemeResult):
        raise ValueError(f"result must be a SchemeResult, got {type(result).__name__}")
    horizon_s = check_positive(horizon_s, "horizon_s")
    N, K = result.shape
    Ts = result.Ts
    kf = K if parameter is None else int(fault_step)
    if not 0 <= arm_step <= kf <= K:
        raise ValueError(f"arm_step and fault_step must satisfy 0 <= arm <= fault <= K = {K}")
    truth = Truth.of_fault(parameter, factor, kf, K)
    truths = Truths((truth,) * N)
    names = tuple(result.names)
    m = scheme_metrics(result, truths, arm_step, horizons=(horizon_s,), tail_s=Ts)
    out = {"scheme": result.scheme, "n_runs": N, "parameter": parameter, "factor": factor}
    hours = float(np.sum(m["monitored_nominal_s"])) / 3600.0
    if hours > 0:
        count = int(np.sum(m["false_alarms"]))
        out["false_alarms"] = {
            "count": count,
            "hours": hours,
            "per_hour": count / hours,
            "per_hour_ci": M.poisson_rate_interval(count, hours),
            "fraction_runs": fraction(int(np.sum(m["false_alarms"] > 0)), N),
        }
    if parameter is None:
        return out
    delay = m["detection_delay_s"]
    within = delay <= horizon_s
    # not detected within the horizon, and the run ends sooner: not observed
    cens_det = ~within & (m["observed_after_fault_s"] < horizon_s)
    out["detected_within"] = fraction(int(np.sum(within)), N - int(cens_det.sum()))
    out["detected_ever"] = fraction(int(np.sum(np.isfinite(delay))), N)
    out["detection_delay_s"] = M.quantile_summary(delay)
    at = m[f"label_{horizon_s:g}s"]
    cens = at == M.CENSORED
    n_obs = N - int(cens.sum())
    out["censored"] = {"detected_within": int(cens_det.sum()), "after_detection": int(cens.sum())}
    kinds, counts = np.unique(at.astype(str), return_counts=True)
    out["labels_after_detection"] = {str(a): int(b) for a, b in zip(kinds, counts)}
    out["named_template"] = fraction(int(np.sum(m["named_template"])), N)
    out["unknown_declared"] = fraction(int(np.sum(at == "unknown")), n_obs)
    out["unknown_ever"] = fraction(int(np.sum(m["unknown_ever"])), N)
    true = truth.code(names)
    if true:
        label = truth.label(names)
        out["correct_after_detection"] = fraction(int(np.sum(at == label)), n_obs)
        out["correct_end"] = fraction(int(np.sum(np.asarray(result.fi)[:, -1] == true)), N)
        held = m["held_isolation_s"]
        out["held"] = fraction(int(np.sum(np.isfinite(held))), N)
        out["median_time_to_held_isolation_s"] = float(
            np.median(np.where(np.isfinite(held), held, np.inf))
        )
        out["time_to_held_isolation_s"] = M.quantile_summary(held)
        mag = np.asarray(result.magnitude)[:, -1]
        out["magnitude_median"] = float(np.nanmedian(mag)) if np.isfinite(mag).any() else None
    return out
