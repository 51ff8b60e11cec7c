"""Summaries of a Monte Carlo evaluation, with their uncertainty, and its output files.

Every fraction comes with its 95 % Wilson interval (``<name>_ci``) and the number of runs it
rests on; every median with a distribution-free order-statistic interval; the false-alarm rate
per hour with a run-level bootstrap interval.  The structure of ``summary.json`` is
``variants -> {description, false_alarms, scenarios -> {metric...}, confusion}`` plus ``config``,
``setup``, ``checks`` and ``roc``; the metric names (``detected_fraction``, ``correct_120s``,
``false_alarms -> nominal_runs -> per_hour``, ``fraction_runs``...) are stable, so scripts built
on them keep working when intervals or new metrics are added beside them.

Every scenario of every variant also has ``truth`` (the correct label), ``labels`` (the count of
each label 120 s after the detection: the confusion row), ``detected_120s`` (detected within
120 s of the fault), ``censored`` (per measure, the runs whose horizon falls past the end of the
run), ``time_in_alarm`` (the fraction of the monitored time with the alarm on, per run) and
``alarm_off_at_end``.  A scenario with a drift has ``correct_after_drift`` (the label 120 s
after the drift's end) and ``labels_after_drift`` (its counts); one with an intermittent fault
``cleared_after_end`` (alarm off and label "none" within 120 s of its end, before the next
fault) and, when a fault follows it, ``second_detected``.  A fraction ``x`` comes with
``x_ci`` (Wilson), ``x_k`` and ``x_n``; a label read at a horizon past the end of the run is
*censored* (issue 16): such runs are left out of ``x_n`` (counted in ``censored``), neither
correct nor missed.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import ArrayLike

from . import metrics as M
from .montecarlo import MonteCarloResult
from .outputs import atomic_write, to_jsonable, write_json

__all__ = ["summarize_table", "write_csv", "write_summary", "headline", "LABEL_KEYS"]

#: Per-run isolation labels summarised as ``correct_<horizon>``.
LABEL_KEYS = ("label_1s", "label_30s", "label_120s", "label_end", "label_majority")

#: Common false-alarm probabilities at which the ROC's detection probability is read.
PFA_POINTS = (0.01, 0.05, 0.1)

#: Window after the fault of ``detected_120s`` [s].
DETECTION_WINDOW_S = 120.0


def _f(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _frac(d: dict[str, Any], key: str, flags: ArrayLike) -> None:
    """``d[key]`` the fraction of True among ``flags`` (NaN entries, the censored runs, left
    out), ``d[key + "_ci"]`` its Wilson interval, ``d[key + "_k"]`` and ``d[key + "_n"]`` its
    counts."""
    f = M.fraction_summary(flags)
    d[key] = f["value"]
    d[key + "_ci"] = f["ci"]
    d[key + "_k"] = f["k"]
    d[key + "_n"] = f["n"]


def _uncensored(labels: np.ndarray, hit: np.ndarray) -> np.ndarray:
    """``hit`` as 1/0 per run, NaN where the label is censored (not observed)."""
    return np.where(labels == M.CENSORED, np.nan, hit.astype(float))


def _after_events(
    d: dict[str, Any],
    s: Any,
    T: Mapping[str, np.ndarray],
    m: np.ndarray,
    fault_time: float,
    isolates: bool,
) -> None:
    """The measures of issue 18 after a drift's end and an intermittent fault's end
    (:func:`fdi_repro.studies.metrics.run_metrics`), for the scenarios that have them."""
    if s.drift_end(fault_time) is not None and isolates and "label_after_drift" in T:
        lab = T["label_after_drift"][m]
        truth = d["truth"]
        _frac(d, "correct_after_drift", _uncensored(lab, lab == truth))
        d["labels_after_drift"] = {x: int(np.sum(lab == x)) for x in dict.fromkeys(lab.tolist())}
        d["censored"]["label_after_drift"] = int(np.sum(lab == M.CENSORED))
    if s.intermittent_end(fault_time) is not None and "cleared_after_end" in T:
        clr = np.asarray(T["cleared_after_end"][m], dtype=float)
        _frac(d, "cleared_after_end", clr)
        d["censored"]["cleared_after_end"] = int(np.isnan(clr).sum())
        sd = np.asarray(T["second_detected"][m], dtype=float)
        if np.isfinite(sd).any():
            _frac(d, "second_detected", sd)


def _pd_at(pfa: np.ndarray, pd: np.ndarray, target: float) -> float:
    """Largest detection probability of a ROC curve at false-alarm probability <= target."""
    ok = pfa <= target + 1e-12
    return float(pd[ok].max()) if ok.any() else 0.0


def _roc_summary(result: MonteCarloResult) -> dict[str, Any]:
    plan = result.plan
    scen = result.roc_scenario
    nominal = scen == "nominal"
    if not nominal.any():
        return {"note": "no 'nominal' scenario: no false-alarm reference, ROC skipped"}
    ops = result.roc_limits
    # the ROC is the true model's (montecarlo._assemble): no scenario with a model condition
    fault_names = [s.name for s in plan.scenarios if s.is_fault and not s.conditions.model]
    out: dict[str, Any] = {}
    for m, sc in result.roc.items():
        neg = sc["nominal_region"][nominal]
        neg_w = sc["fault_window"][nominal]
        pos_all = sc["after_fault"][~nominal]
        d: dict[str, Any] = {
            "operating_threshold": ops.get(m),
            "per_scenario_auc": {},
            "per_scenario_auc_matched_window": {},
            "n_negative": int(neg.size),
            "n_positive": int(pos_all.size),
        }
        for nm in fault_names:
            pos = sc["after_fault"][scen == nm]
            d["per_scenario_auc"][nm] = M.auc_rank(pos, neg)
            d["per_scenario_auc_matched_window"][nm] = M.auc_rank(pos, neg_w)
        if pos_all.size:
            fin = np.concatenate([neg, pos_all])
            fin = fin[np.isfinite(fin)]
            grid = (
                np.unique(np.quantile(fin, np.linspace(0, 1, 201))) if fin.size else np.array([0.0])
            )
            h, pfa, pd = M.roc_curve(pos_all, neg, np.concatenate([[np.inf], grid, [-np.inf]]))
            _, pfa_w, _ = M.roc_curve(pos_all, neg_w, h)
            d.update(
                auc_pooled=M.auc_rank(pos_all, neg),
                auc_pooled_matched_window=M.auc_rank(pos_all, neg_w),
                curve={
                    "threshold": h.tolist(),
                    "pfa": pfa.tolist(),
                    "pd": pd.tolist(),
                    "pfa_matched_window": pfa_w.tolist(),
                },
            )
            # every statistic at the same false-alarm probability: the fair comparison
            d["pd_at_pfa"] = {f"{p:g}": _pd_at(pfa, pd, p) for p in PFA_POINTS}
            d["pd_at_pfa_matched_window"] = {f"{p:g}": _pd_at(pfa_w, pd, p) for p in PFA_POINTS}
            if ops.get(m) is not None:
                thr = ops[m]
                d["operating_point"] = {
                    "pfa": float(np.mean(neg > thr)),
                    "pd": float(np.mean(pos_all > thr)),
                    "pfa_matched_window": float(np.mean(neg_w > thr)),
                }
        out[m] = d
    return out


def summarize_table(result: MonteCarloResult) -> dict[str, Any]:
    """The JSON summary: per variant and scenario rates, delays, isolation, magnitudes; ROC.

    Returns
    -------
    dict
        ``config``, ``setup`` (:meth:`fdi_repro.studies.montecarlo.MonteCarloPlan.describe`),
        ``checks``, ``variants`` (``variant -> {"false_alarms", "scenarios", "confusion"}``)
        and ``roc``; JSON types only.
    """
    if not isinstance(result, MonteCarloResult):
        raise ValueError(f"result must be a MonteCarloResult, got {type(result).__name__}")
    plan = result.plan
    T = result.table
    names = plan.names
    rng = np.random.default_rng(result.seed)  # the bootstrap of the rates
    iso_cols = [f"{nm}{s}" for nm in names for s in "+-"] + [
        "unknown",
        "not yet",
        "none",
        "undetected",
        M.CENSORED,
    ]
    fault_labels = list(dict.fromkeys(T["true_label"][T["true_label"] != "none"]))
    config = {
        "runs_per_scenario": result.n_runs,
        "seed": result.seed,
        "scenarios": [s.name for s in plan.scenarios],
        "variants": list(plan.variant_names),
        "workers": result.workers,
        "chunk_size": result.chunk_size,
        "elapsed_s": result.elapsed_s,
        "total_runs": result.n_runs * len(plan.scenarios),
    }
    summary: dict[str, Any] = {
        "config": config,
        "setup": plan.describe(),
        "checks": {},
        "variants": {},
    }
    for var in plan.variants:
        v = var.name
        sel = T["variant"] == v
        isolates = getattr(var, "isolates", True)
        vs: dict[str, Any] = {"description": var.description, "scenarios": {}, "confusion": {}}
        nom = sel & (T["scenario"] == "nominal")
        for key, mask in (("nominal_runs", nom), ("all_runs_before_fault", sel)):
            if mask.any():
                fa = M.false_alarm_rate(
                    T["false_alarms"][mask], T["monitored_nominal_s"][mask], rng=rng
                )
                ff = T["first_false_alarm_s"][mask]
                fa["first_false_alarm_time_s"] = M.quantile_summary(ff)
                fa["fraction_of_first_alarms_before_60s"] = (
                    _f(np.mean(ff[np.isfinite(ff)] < 60.0)) if np.isfinite(ff).any() else None
                )
                vs.setdefault("false_alarms", {})[key] = fa
        for s in plan.scenarios:
            m = sel & (T["scenario"] == s.name)
            truth = str(T["true_label"][m][0]) if m.any() else s.label
            d: dict[str, Any] = {"n_runs": int(m.sum()), "label": truth, "truth": truth}
            if not m.any():  # a scheme that could not be fitted on the scenario's model
                d["note"] = "not fitted on this scenario's model: no runs"
                vs["scenarios"][s.name] = d
                continue
            fa = M.false_alarm_rate(T["false_alarms"][m], T["monitored_nominal_s"][m])
            d["false_alarms_per_hour"] = fa["per_hour"]
            d["fraction_runs_with_false_alarm"] = fa["fraction_runs"]
            d["fraction_runs_with_false_alarm_ci"] = fa["fraction_runs_ci"]
            at = T["label_120s"][m]
            d["labels"] = {
                lab: int(np.sum(at == lab)) for lab in dict.fromkeys([*iso_cols, *at.tolist()])
            }
            d["censored"] = {
                f"label_{h:g}s": int(np.sum(T[f"label_{h:g}s"][m] == M.CENSORED))
                for h in plan.horizons
            }
            d["time_in_alarm"] = M.quantile_summary(T["time_in_alarm"][m])
            _frac(d, "alarm_off_at_end", ~T["alarm_at_end"][m].astype(bool))
            if s.is_fault:
                delay = T["detection_delay_s"][m]
                _frac(d, "detected_fraction", np.isfinite(delay))
                _frac(d, "missed_fraction", M.missed_detections(delay))
                d["detection_delay_s"] = M.quantile_summary(delay)
                _frac(d, "detected_within_roc_window", delay <= plan.roc_window)
                # detected within 120 s of the fault; censored if not, and the run ends sooner
                within = delay <= DETECTION_WINDOW_S
                cens = ~within & (T["observed_after_fault_s"][m] < DETECTION_WINDOW_S)
                _frac(d, "detected_120s", np.where(cens, np.nan, within.astype(float)))
                d["censored"]["detected_120s"] = int(cens.sum())
                _after_events(d, s, T, m, plan.fault_time, isolates)
                if isolates:
                    for key in LABEL_KEYS:
                        _frac(d, f"correct_{key[6:]}", _uncensored(T[key][m], T[key][m] == truth))
                    det = np.isfinite(delay)
                    if det.any():
                        _frac(d, "correct_end_given_detected", T["label_end"][m][det] == truth)
                    else:
                        d["correct_end_given_detected"] = None
                    _frac(d, "named_template", T["named_template"][m])
                    _frac(d, "declared_unknown_120s", _uncensored(at, at == "unknown"))
                    if truth in iso_cols[: 2 * len(names)]:  # a fault of the templates
                        iso = T["isolation_delay_s"][m]
                        _frac(d, "ever_correct_fraction", np.isfinite(iso))
                        d["isolation_delay_s"] = M.quantile_summary(iso)
                        held = T["held_isolation_s"][m]
                        _frac(d, "held_fraction", np.isfinite(held))
                        d["held_isolation_s"] = M.quantile_summary(held)
                        # never-held runs count as infinitely late in this median
                        d["median_time_to_held_isolation_s"] = _f(
                            np.median(np.where(np.isfinite(held), held, np.inf))
                        )
                        d["isolation_after_detection_s"] = M.quantile_summary(
                            T["isolation_after_detection_s"][m]
                        )
                        d["magnitude"] = M.magnitude_errors(
                            T["magnitude"][m], float(T["true_delta"][m][0])
                        )
                    d["final_isolation"] = {
                        lab: int(np.sum(T["label_end"][m] == lab)) for lab in iso_cols
                    }
            vs["scenarios"][s.name] = d
        if isolates and fault_labels:
            fm = sel & (T["true_label"] != "none")
            for key in LABEL_KEYS:
                cm, rows, cols = M.confusion_matrix(
                    T["true_label"][fm], T[key][fm], fault_labels, iso_cols
                )
                vs["confusion"][key[6:]] = {"rows": rows, "cols": cols, "counts": cm.tolist()}
        summary["variants"][v] = vs
    summary["roc"] = _roc_summary(result)
    if "paper" in plan.variant_names and "T2" in result.roc and "note" not in summary["roc"]:
        nom = (T["variant"] == "paper") & (T["scenario"] == "nominal")
        summary["checks"]["roc_false_alarm_consistency"] = {
            "paper_fraction_nominal_runs_with_false_alarm": float(
                np.mean(T["false_alarms"][nom] > 0)
            ),
            "roc_pfa_at_paper_limit": summary["roc"]["T2"].get("operating_point", {}).get("pfa"),
        }
    return to_jsonable(summary)


def _csv_value(x: object) -> str:
    if isinstance(x, (bool, np.bool_)):
        return "1" if x else "0"
    if isinstance(x, (float, np.floating)):
        return "" if not math.isfinite(x) else repr(float(x))
    if isinstance(x, (np.integer,)):
        return str(int(x))
    return "" if x is None else str(x)


def _csv_column(a: np.ndarray) -> list[str]:
    """:func:`_csv_value` of every entry of a table column, dispatched once per column."""
    if a.dtype == np.bool_:
        return np.where(a, "1", "0").tolist()
    if a.dtype.kind == "f":
        return ["" if not math.isfinite(v) else repr(v) for v in a.tolist()]
    if a.dtype.kind in "iu":
        return [str(v) for v in a.tolist()]
    return [_csv_value(x) for x in a]


def write_csv(result: MonteCarloResult, path: str | os.PathLike[str]) -> Path:
    """Write the per-run table as a tidy CSV (one row per run x variant; empty = missing),
    atomically."""
    T = result.table
    keys = list(T)
    cols = [_csv_column(np.asarray(T[k])) for k in keys]

    def write(fh: IO[str]) -> None:
        w = csv.writer(fh)
        w.writerow(keys)
        w.writerows(zip(*cols))

    return atomic_write(path, write, newline="")


def write_summary(result: MonteCarloResult, out_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """Write ``runs.csv`` and ``summary.json`` into ``out_dir`` (atomically); return the paths
    (file name -> :class:`~pathlib.Path`) and, under ``"summary"``, the summary
    (:func:`summarize_table`)."""
    out = Path(out_dir)
    paths: dict[str, Any] = {"runs.csv": write_csv(result, out / "runs.csv")}
    summary = summarize_table(result)
    paths["summary.json"] = write_json(out / "summary.json", summary)
    paths["summary"] = summary
    return paths


def _pct_ci(d: Mapping[str, Any], key: str) -> str:
    v, ci = d.get(key), d.get(key + "_ci")
    if v is None:
        return "-"
    return f"{v:.0%} [{ci[0]:.0%}, {ci[1]:.0%}]" if ci else f"{v:.0%}"


def headline(summary: Mapping[str, Any]) -> str:
    """A few lines for the terminal: per scheme its false alarms (the ``nominal`` scenario's
    runs, or every run before its fault when the plan has no ``nominal``) and its row per
    fault scenario."""
    lines = []
    n = summary["config"]["runs_per_scenario"]
    for v, d in summary["variants"].items():
        alarms = d.get("false_alarms", {})
        fa = alarms.get("nominal_runs") or alarms.get("all_runs_before_fault")
        which = "fault-free runs" if "nominal_runs" in alarms else "runs, before their fault"
        fa_txt = (
            f"false alarms {fa['per_hour']:.3g}/h, {fa['fraction_runs']:.0%} "
            f"[{fa['fraction_runs_ci'][0]:.0%}, {fa['fraction_runs_ci'][1]:.0%}] of "
            f"{fa['n_runs']} {which}"
            if fa
            else ""
        )
        lines.append(f"{v}: {fa_txt}")
        rows = [(nm, s) for nm, s in d["scenarios"].items() if "detection_delay_s" in s]
        if not rows:
            continue
        lines.append(
            f"  {'scenario':<16} {'detected':>16} {'median delay':>12} "
            f"{'correct 120 s after detection':>30} {'magnitude':>10}"
        )
        for nm, s in rows:
            med = s["detection_delay_s"]["median"]
            mag = s.get("magnitude", {}).get("mean")
            lines.append(
                f"  {nm:<16} {_pct_ci(s, 'detected_fraction'):>16} "
                f"{'-' if med is None else f'{med:.1f} s':>12} "
                f"{_pct_ci(s, 'correct_120s'):>30} "
                f"{'-' if mag is None else f'{mag:+.2f}':>10}"
            )
    for m, d in summary.get("roc", {}).items():
        if isinstance(d, dict) and "auc_pooled" in d:
            lines.append(
                f"ROC AUC {m}: {d['auc_pooled']:.3f}; detection probability at 5 % "
                f"false alarms {d['pd_at_pfa']['0.05']:.0%}"
            )
    lines.append(f"({n} runs per scenario; [..] 95 % Wilson intervals)")
    return "\n".join(lines)
