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
``"none"`` for 0 with the alarm off, ``"undetected"`` when there is no detection (or the horizon
falls after the end of the run).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import check_positive
from ..schemes.base import SchemeResult
from . import metrics as M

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

    The per-run numbers are those of :func:`fdi_repro.studies.metrics.run_metrics` (the definitions
    of the Monte Carlo too); this function summarises them with intervals.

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
        ``labels_after_detection`` (counts), ``unknown_declared``, ``named_template`` and
        ``magnitude_median``.
    """
    if not isinstance(result, SchemeResult):
        raise ValueError(f"result must be a SchemeResult, got {type(result).__name__}")
    horizon_s = check_positive(horizon_s, "horizon_s")
    N, K = result.shape
    Ts = result.Ts
    kf = K if parameter is None else int(fault_step)
    if not 0 <= arm_step <= kf <= K:
        raise ValueError(f"arm_step and fault_step must satisfy 0 <= arm <= fault <= K = {K}")
    names = tuple(result.names)
    true = 0
    if parameter is not None and parameter in names:
        true = (names.index(parameter) + 1) * (1 if factor > 1 else -1)
    m = M.run_metrics(
        result.onset,
        result.fd,
        kf,
        arm_step,
        Ts,
        names,
        true,
        factor - 1.0,
        fi=result.fi,
        horizons=(horizon_s,),
        magnitude_tail=np.asarray(result.magnitude)[:, -1:],
    )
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
    out["detected_within"] = fraction(int(np.sum(delay <= horizon_s)), N)
    out["detected_ever"] = fraction(int(np.sum(np.isfinite(delay))), N)
    out["detection_delay_s"] = M.quantile_summary(delay)
    at = m[f"label_{horizon_s:g}s"]
    kinds, counts = np.unique(at.astype(str), return_counts=True)
    out["labels_after_detection"] = {str(a): int(b) for a, b in zip(kinds, counts)}
    out["named_template"] = fraction(int(np.sum(m["named_template"])), N)
    out["unknown_declared"] = fraction(int(np.sum(at == "unknown")), N)
    out["unknown_ever"] = fraction(int(np.sum(m["unknown_ever"])), N)
    if true:
        label = f"{parameter}{'+' if factor > 1 else '-'}"
        out["correct_after_detection"] = fraction(int(np.sum(at == label)), N)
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
