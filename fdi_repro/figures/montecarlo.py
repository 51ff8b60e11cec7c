"""Figures of a Monte Carlo evaluation, and the command's output directory.

Every plotted fraction carries its 95 % Wilson interval; medians their order-statistic
interval.
"""

from __future__ import annotations

import math
import os
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..loop.scenarios import FAULT_TIME
from ..studies.montecarlo import MonteCarloResult
from ..studies.summary import write_summary

if TYPE_CHECKING:  # matplotlib is imported when a figure is drawn, not with the module
    from matplotlib.figure import Figure

__all__ = [
    "plot_roc",
    "plot_delays",
    "plot_confusion",
    "plot_magnitudes",
    "plot_held_isolation",
    "plot_dither",
    "write_outputs",
]


def _figure(figsize: tuple[float, float]) -> Figure:
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout="constrained")


def plot_roc(summary: Mapping[str, Any]) -> Figure:
    """ROC curves (pooled over fault scenarios) of each statistic, with operating points."""
    fig = _figure((11.0, 5.0))
    roc = summary.get("roc", {})
    w = summary.get("setup", {}).get("roc_window_s", 120)
    f0 = summary.get("setup", {}).get("fault_time_s", FAULT_TIME)
    panels = (
        ("pfa", "auc_pooled", "pfa", "fault-free run: any crossing from 40 s to the end"),
        (
            "pfa_matched_window",
            "auc_pooled_matched_window",
            "pfa_matched_window",
            f"fault-free run: crossing in [{f0:g}, {f0 + w:g}) s",
        ),
    )
    for j, (xk, ak, ok, title) in enumerate(panels):
        ax = fig.add_subplot(1, 2, j + 1)
        for m, d in roc.items():
            if not isinstance(d, dict) or "curve" not in d:
                continue
            cv = d["curve"]
            (line,) = ax.plot(
                cv[xk], cv["pd"], drawstyle="steps-post", label=f"{m} (AUC {d[ak]:.3f})"
            )
            op = d.get("operating_point")
            if op:
                ax.plot(op[ok], op["pd"], "o", color=line.get_color())
        ax.plot([0, 1], [0, 1], color="0.6", lw=0.8, ls=":")
        ax.set(
            xlabel="false-alarm probability", xlim=(-0.01, 1.01), ylim=(-0.01, 1.01), title=title
        )
        if j == 0:
            ax.set_ylabel(f"detection probability (crossing within {w:g} s of the fault)")
        ax.legend(loc="lower right", fontsize=8)
    fig.suptitle("ROC from first crossings, pooled over fault scenarios (dots: the limits used)")
    return fig


def plot_delays(result: MonteCarloResult, variant: str = "paper") -> Figure:
    """Histograms of the detection delay per fault scenario (log-spaced bins)."""
    faults = [s for s in result.plan.scenarios if s.is_fault]
    ncol = 4
    nrow = max(1, math.ceil(len(faults) / ncol))
    fig = _figure((3.0 * ncol, 2.2 * nrow))
    Ts = result.plan.Ts
    bins = np.geomspace(Ts * 0.5, (result.plan.K - result.plan.fault_step) * Ts, 30)
    for j, s in enumerate(faults):
        ax = fig.add_subplot(nrow, ncol, j + 1)
        d = result.column("detection_delay_s", variant, s.name)
        ok = np.isfinite(d)
        # matplotlib types bins as int | Sequence[float] | str; hist takes an array just as well
        ax.hist(np.maximum(d[ok], Ts * 0.5), bins=bins, color="tab:blue")  # type: ignore[arg-type]
        ax.set_xscale("log")
        from ..studies.metrics import wilson_interval

        lo, hi = wilson_interval(int(np.sum(~ok)), ok.size)
        ax.set_title(f"{s.name}: missed {np.mean(~ok):.0%} [{lo:.0%}, {hi:.0%}]", fontsize=9)
        if j % ncol == 0:
            ax.set_ylabel("runs")
        if j >= len(faults) - ncol:
            ax.set_xlabel("detection delay [s]")
    fig.suptitle(
        f"Detection delay ({variant}; {result.n_runs} runs per scenario; [..] 95 % intervals)"
    )
    return fig


def plot_confusion(summary: Mapping[str, Any], variant: str = "paper") -> Figure:
    """Confusion matrices (true fault vs isolated parameter x sign) at the horizons."""
    conf = summary["variants"][variant]["confusion"]
    keys = list(conf)
    fig = _figure((3.6 * len(keys), 3.4))
    for j, key in enumerate(keys):
        d = conf[key]
        cm = np.asarray(d["counts"], dtype=float)
        frac = cm / np.maximum(cm.sum(axis=1, keepdims=True), 1)
        ax = fig.add_subplot(1, len(keys), j + 1)
        ax.imshow(frac, vmin=0, vmax=1, cmap="Blues")
        ax.set_xticks(range(len(d["cols"])), d["cols"], rotation=60, fontsize=8)
        ax.set_yticks(
            range(len(d["rows"])), d["rows"] if j == 0 else [""] * len(d["rows"]), fontsize=8
        )
        for r in range(cm.shape[0]):
            for c in range(cm.shape[1]):
                if cm[r, c]:
                    ax.text(
                        c,
                        r,
                        f"{frac[r, c]:.2f}",
                        ha="center",
                        va="center",
                        fontsize=6,
                        color="w" if frac[r, c] > 0.6 else "k",
                    )
        title = {"end": "end of run", "majority": "most frequent after detection"}
        ax.set_title(title.get(key, f"{key} after detection"), fontsize=9)
    fig.suptitle(f"Isolation ({variant}): rows true fault, columns isolated (fractions)")
    return fig


def plot_magnitudes(
    result: MonteCarloResult, variants: Sequence[str] = ("paper", "secant")
) -> Figure:
    """Eq. (12) magnitude (mean of the last 30 s) against the true ``Delta gamma``."""
    plan = result.plan
    names = plan.names
    fig = _figure((4.5 * len(names), 4.0))
    variants = [v for v in variants if v in plan.variant_names]
    for j, nm in enumerate(names):
        ax = fig.add_subplot(1, len(names), j + 1)
        sc = [(s.name, f) for s in plan.scenarios if (f := s.single) and f.parameter == nm]
        for k, v in enumerate(variants):
            x, med, lo, hi = [], [], [], []
            for name, _f in sc:
                e = result.column("magnitude", v, name)
                true = result.column("true_delta", v, name)  # the runs' truth
                e = e[np.isfinite(e)]
                if e.size:
                    x.append(float(true[0]) + (k - 0.5 * (len(variants) - 1)) * 0.01)
                    q = np.quantile(e, [0.05, 0.5, 0.95])
                    lo.append(q[1] - q[0])
                    med.append(q[1])
                    hi.append(q[2] - q[1])
            ax.errorbar(x, med, yerr=[lo, hi], fmt="o", capsize=3, label=v)
        lim = [-0.6, 0.6]
        ax.plot(lim, lim, color="0.5", lw=0.8, ls=":")
        ax.set(xlabel=f"true Δγ ({nm})", ylabel="estimated Δγ* (eq. 12)", title=nm)
        ax.legend(fontsize=8)
    fig.suptitle("Fault magnitude: median and 5–95 % of runs")
    return fig


def plot_held_isolation(
    result: MonteCarloResult,
    variants: Sequence[str] = ("paper", "structured"),
    scenarios: Collection[str] | None = None,
    horizon: float | None = None,
    min_hold: float = 120.0,
) -> Figure:
    """Time-to-isolation curves: the fraction of runs whose isolation is correct and held to
    the end of the run, against the time after the fault (empirical CDF of
    ``held_isolation_s``; runs never held stay out), per scenario and variant.

    "Held to the end" is censored by the end of the record: a run that turns correct a few
    seconds before the end counts as held although it may change later.  The curves therefore
    stop ``min_hold`` seconds before the end of the record, so that every run they count has
    been correct for at least ``min_hold`` seconds.

    Parameters
    ----------
    result : MonteCarloResult
    variants : sequence of str
        Variants drawn (those not in the plan are skipped).
    scenarios : collection of str, optional
        Names of the scenarios drawn; default those whose parameter has an influence vector.
    horizon : float, optional
        Time after the fault [s] up to which the curves are drawn; default, and at most, the
        record's time after the fault less ``min_hold``.
    min_hold : float
        Shortest held stretch [s] a counted run has (``0``: up to the end of the record).

    Raises
    ------
    ValueError
        If ``min_hold`` is negative or leaves no time after the fault, or ``horizon`` is not
        positive or exceeds the time after the fault less ``min_hold``.
    """
    plan = result.plan
    after = plan.K * plan.Ts - plan.fault_time
    if not isinstance(min_hold, (int, float)) or not 0.0 <= min_hold < after:
        raise ValueError(f"min_hold must lie in [0, {after:g}) s, got {min_hold!r}")
    longest = after - float(min_hold)
    if horizon is None:
        horizon = longest
    elif not isinstance(horizon, (int, float)) or not 0.0 < horizon <= longest + 1e-9:
        raise ValueError(
            f"horizon must lie in (0, {longest:g}] s (the record after the fault less "
            f"min_hold), got {horizon!r}"
        )
    names = plan.variant_names
    variants = [v for v in variants if v in names]
    scen = (
        [s for s in plan.scenarios if s.single is not None and s.single.parameter in plan.names]
        if scenarios is None
        else [s for s in plan.scenarios if s.name in scenarios]
    )
    ncol = 4
    nrow = max(1, math.ceil(len(scen) / ncol))
    fig = _figure((3.0 * ncol, 2.3 * nrow))
    t = np.linspace(0.0, horizon, 361)
    for j, s in enumerate(scen):
        ax = fig.add_subplot(nrow, ncol, j + 1)
        for v in variants:
            h = result.column("held_isolation_s", v, s.name)
            frac = np.mean(h[:, None] <= t[None, :], axis=0) if h.size else np.zeros_like(t)
            ax.step(t, frac, where="post", label=v, lw=1.0)
        ax.set_ylim(-0.02, 1.02)
        ax.set_title(s.name, fontsize=9)
        if j % ncol == 0:
            ax.set_ylabel("held, correct")
        if j >= len(scen) - ncol:
            ax.set_xlabel("time after the fault [s]")
        if j == 0:
            ax.legend(fontsize=7, loc="lower right")
    fig.suptitle(
        f"Time to a correct isolation held to the end of the record, for at least {min_hold:g} s "
        f"({result.n_runs} runs per scenario)"
    )
    return fig


def plot_dither(study: Mapping[str, Any]) -> Figure:
    """Detection, isolation and false alarms against the dither level.

    Parameters
    ----------
    study : mapping
        The output of :func:`fdi_repro.studies.dither.dither_study`.

    Returns
    -------
    Figure
        Left: fault runs detected within 120 s of the fault, and fault-free runs with a false
        alarm; right: fault runs whose isolation names the true parameter and sign 120 s after
        the detection.  Every point with its 95 % Wilson interval; the levels evenly spaced
        (0 is no dither).
    """
    levels = study["levels"]
    x = np.arange(len(levels))
    fig = _figure((11.0, 4.2))
    faults = [nm for nm in study["scenarios"] if nm in levels[0]["scenarios"]]
    panels = (
        ("detected_120s", "detected within 120 s of the fault"),
        ("correct_120s", "true parameter and sign 120 s after the detection"),
    )
    for j, (key, title) in enumerate(panels):
        ax = fig.add_subplot(1, 2, j + 1)
        for i, nm in enumerate(faults):
            v = np.array(
                [
                    np.nan if L["scenarios"][nm][key] is None else L["scenarios"][nm][key]
                    for L in levels
                ],
                dtype=float,
            )
            ci = np.array(
                [L["scenarios"][nm][key + "_ci"] or (np.nan, np.nan) for L in levels], dtype=float
            )
            ax.errorbar(
                x + 0.06 * (i - 1),
                v,
                yerr=np.clip([v - ci[:, 0], ci[:, 1] - v], 0, None),
                marker="o",
                capsize=3,
                label=nm,
            )
        if j == 0 and all("false_alarms" in L for L in levels):
            v = np.array([L["false_alarms"]["fraction_runs"] for L in levels])
            ci = np.array([L["false_alarms"]["fraction_runs_ci"] for L in levels])
            ax.errorbar(
                x,
                v,
                yerr=np.clip([v - ci[:, 0], ci[:, 1] - v], 0, None),
                marker="s",
                ls="--",
                color="0.3",
                capsize=3,
                label="fault-free: a false alarm",
            )
        ax.set_xticks(x, [f"{L['scale']:g}" for L in levels])
        ax.set(xlabel="dither variance / the paper's (1e-4)", ylim=(-0.03, 1.03), title=title)
        if j == 0:
            ax.set_ylabel(f"fraction of runs ({study['n_runs']} per point)")
        ax.legend(fontsize=8, loc="best")
    fig.suptitle(
        f"The {study['variant']} scheme against the dither level "
        "(model trained at each level; bars: 95 % Wilson intervals)"
    )
    return fig


def write_outputs(
    result: MonteCarloResult, out_dir: str | os.PathLike[str], plots: bool = True
) -> dict[str, Any]:
    """Write ``runs.csv``, ``summary.json`` and (optionally) the PNG plots into ``out_dir``,
    each file atomically.

    Returns
    -------
    dict
        ``name -> path`` of the files written, and ``"summary"`` the summary dict.
    """
    out = Path(out_dir)
    paths = write_summary(result, out)
    summary = paths["summary"]
    if plots:
        figs: dict[str, Figure] = {}
        if any(isinstance(d, dict) and "curve" in d for d in summary["roc"].values()):
            figs["roc.png"] = plot_roc(summary)
        names = result.plan.variant_names
        v = "paper" if "paper" in names else names[0]
        if any(s.is_fault for s in result.plan.scenarios):
            figs["delays.png"] = plot_delays(result, v)
            if summary["variants"][v]["confusion"]:
                figs["confusion.png"] = plot_confusion(summary, v)
            if (
                any(
                    s.single is not None and s.single.parameter in result.plan.names
                    for s in result.plan.scenarios
                )
                and summary["variants"][v]["confusion"]
            ):
                figs["magnitudes.png"] = plot_magnitudes(result)
        for name, fig in figs.items():
            tmp = out / f".{name}.tmp.png"
            fig.savefig(tmp, dpi=110)
            tmp.replace(out / name)  # atomic, like the data files
            paths[name] = out / name
    return paths
