"""The diagnosis signals versus time: paper Figs. 2 and 3.

=====================  =====================================================================
Function               Figure
=====================  =====================================================================
fig_signals            Figs. 2-3: r, y, u, cd, an, fm, fd, fi versus time (IV.A)
fig2, fig3             the same with the paper's captions (F1a, F1b)
=====================  =====================================================================

Drawn from a :class:`fdi_repro.schemes.paper.diagnosis.DiagnosisResult`, never re-running an
algorithm; re-exported by :mod:`fdi_repro.figures`.
"""

from __future__ import annotations

from collections.abc import Sequence
from os import PathLike

import numpy as np
from matplotlib.figure import Figure

from ..schemes.paper.diagnosis import DiagnosisResult
from .base import (
    FAULT_LINE,
    TRUE_STYLE,
    arm_step,
    check_result,
    check_run,
    first_detection,
    iv_color,
    maybe_save,
    set_data,
    true_fault,
)

__all__ = ["fig_signals", "fig2", "fig3"]


def _fi_ticks(names: Sequence[str]) -> tuple[list[int], list[str]]:
    p = len(names)
    ticks = list(range(-p, p + 1))
    labels = []
    for v in ticks:
        if v == 0:
            labels.append("0")
        else:
            labels.append(f"{v:+d} {names[abs(v) - 1]}{'↑' if v > 0 else '↓'}")
    return ticks, labels


def fig_signals(
    result: DiagnosisResult,
    run: int = 0,
    title: str | None = None,
    *,
    cd_scale: str = "symlog",
    mask_isolation: bool = False,
    path: str | PathLike | None = None,
) -> Figure:
    """The eight diagnosis signals of paper Figs. 2 and 3 (Sec. IV.A), versus time [s].

    Top to bottom: the reference ``r(k)``; the sensor signal ``y(k)``; the actuator signal
    ``u(k)``; the centroid statistic ``cd(k)`` with the detection threshold (dashed); the direct
    angles ``an(k)`` between ``Delta theta`` and each influence vector (deg); the eq. (12)
    magnitudes ``fm(k)`` for each influence vector, with the true ``Delta gamma = factor - 1``
    dotted (when the faulty parameter has an influence vector); the detection signal ``fd(k)``
    with the true fault signal ``|fault|`` dotted; the isolation signal ``fi(k)`` with the true
    signed value dotted (``+-(j+1)``, ``j`` the faulty parameter's column in ``imx.names``, or
    ``+-1`` if it has none).  A thin vertical line marks the fault time in every panel; the
    start-up region of the RLS (no detection) is shaded.

    ``an(k)`` and ``fm(k)`` are computed at every sample, but before the first detection they
    describe no fault: ``Delta theta`` is then estimation noise about the nominal point and, in
    the first seconds, the RLS still converging from ``theta = 0``.  With
    ``mask_isolation=True`` the two panels are drawn only from the first detection onset of
    the run on (the instant the isolation first acts; a false alarm before the fault counts),
    and the masked part is marked "not drawn before the first detection".

    Parameters
    ----------
    result : DiagnosisResult
    run : int
        Run to draw, ``0 <= run < result.n_runs``.
    title : str, optional
        Figure title (default: the run's fault and seed).
    cd_scale : {"symlog", "linear", "log"}
        Y scale of the ``cd`` panel.  The default ``"symlog"`` is linear below the threshold
        and logarithmic above it, so the threshold stays readable when ``cd`` grows by orders
        of magnitude after a fault (F1b).
    mask_isolation : bool
        Draw ``an(k)`` and ``fm(k)`` only from the first detection onset on (default False:
        every sample).
    path : str or path-like, optional
        If given, also save the figure there.

    Returns
    -------
    matplotlib.figure.Figure
        Eight axes sharing the time axis.  ``fig.fdi_data``: ``run``, ``limit`` (the threshold
        drawn), ``fault`` (:func:`~fdi_repro.figures.base.true_fault`), ``detection_time`` (first
        detection onset at or after the fault [s], None if none), ``detection_delay`` [s],
        ``panels`` (the y-labels, top to bottom) and ``isolation_shown_from`` (time [s] from which
        ``an`` and ``fm`` are drawn: the first sample without masking, the first detection onset
        with it, None when masking leaves nothing to draw).
    """
    result = check_result(result)
    run = check_run(result, run)
    if cd_scale not in ("symlog", "linear", "log"):
        raise ValueError(f"cd_scale must be 'symlog', 'linear' or 'log', got {cd_scale!r}")
    if not isinstance(mask_isolation, (bool, np.bool_)):
        raise ValueError(f"mask_isolation must be a bool, got {mask_isolation!r}")
    rec = result.record
    t = result.t
    names = result.imx.names
    tf = true_fault(result, run)
    limit = float(result.nominal.limit)
    arm_t = float(t[min(arm_step(result), len(t) - 1)])

    fig = Figure(figsize=(9, 12), layout="constrained")
    axs = fig.subplots(
        8, 1, sharex=True, gridspec_kw=dict(height_ratios=[1, 1, 1, 1.25, 1.25, 1.25, 0.8, 1.1])
    )
    labels = ["r(k)", "y(k)", "u(k)", "cd(k)", "an(k) [deg]", "fm(k)", "fd(k)", "fi(k)"]

    axs[0].plot(t, rec.r[run], lw=0.5, color="tab:gray")
    axs[1].plot(t, rec.y[run], lw=0.6, color="tab:blue")
    axs[2].plot(t, rec.u[run], lw=0.6, color="tab:red")

    # cd with threshold
    ax = axs[3]
    k_cd = arm_step(result)
    ax.plot(t[k_cd:], result.cd[run, k_cd:], lw=0.8, color="tab:purple", label="cd(k)")
    ax.axhline(limit, color="k", ls="--", lw=1.0, label=f"threshold {limit:.3g}")
    if cd_scale == "symlog":
        ax.set_yscale("symlog", linthresh=limit, linscale=1.0)
        ax.set_ylim(0, max(limit * 2, float(result.cd[run].max()) * 1.5))
    elif cd_scale == "log":
        ax.set_yscale("log")
        pos = result.cd[run][result.cd[run] > 0]
        lo = float(pos.min()) if pos.size else limit / 10
        ax.set_ylim(lo / 2, max(limit * 2, float(result.cd[run].max()) * 2))
    else:
        ax.set_ylim(0, max(limit * 1.3, float(result.cd[run].max()) * 1.05))
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)

    # angles and magnitudes, one line per influence vector (from k_iso on)
    if mask_isolation:
        hit = np.flatnonzero(result.onset[run])
        k_iso = int(hit[0]) if hit.size else len(t)
    else:
        k_iso = 0
    for j, nm in enumerate(names):
        c = iv_color(j)
        axs[4].plot(
            t[k_iso:], result.an[run, k_iso:, j], lw=0.7, color=c, label=f"iv{j + 1} ({nm})"
        )
        axs[5].plot(
            t[k_iso:], result.fm[run, k_iso:, j], lw=0.7, color=c, label=f"iv{j + 1} ({nm})"
        )
    if k_iso > 0:
        note = (
            "not drawn before the first detection"
            if k_iso < len(t)
            else "no detection: nothing drawn"
        )
        for ax in axs[4:6]:
            ax.axvspan(
                t[0], t[min(k_iso, len(t) - 1)], fc="none", ec="0.8", lw=0.0, hatch="///", zorder=0
            )
            ax.text(
                0.01,
                0.5,
                note,
                transform=ax.transAxes,
                ha="left",
                va="center",
                fontsize=7.5,
                color="0.4",
                style="italic",
                bbox=dict(fc="white", ec="none", alpha=0.85, pad=1.5),
            )
    axs[4].set_ylim(0, 180)
    axs[4].set_yticks([0, 45, 90, 135, 180])
    axs[4].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    ax = axs[5]
    if tf["index"] is not None:
        true_fm = np.where(t >= tf["time"], tf["dgamma"], 0.0)
        ax.plot(
            t,
            true_fm,
            **{**TRUE_STYLE, "color": iv_color(tf["index"])},
            label=f"true Δγ ({tf['parameter']})",
        )
    # the RLS start-up transient dominates the autoscale: fit the limits to the armed part
    # (to the drawn part when masked)
    k0 = min(max(arm_step(result), k_iso), len(t) - 1)
    seg = result.fm[run, k0:] if k_iso < len(t) else np.zeros(1)
    lo, hi = float(min(seg.min(), 0.0)), float(max(seg.max(), 0.0))
    if tf["dgamma"] is not None and tf["index"] is not None:
        lo, hi = min(lo, tf["dgamma"]), max(hi, tf["dgamma"])
    padd = 0.08 * (hi - lo or 1.0)
    ax.set_ylim(lo - padd, hi + padd)
    ax.axhline(0, color="0.6", lw=0.6)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)

    # detection
    ax = axs[6]
    ax.step(t, result.fd[run].astype(float), where="post", lw=0.9, color="tab:red", label="fd(k)")
    ax.step(t, np.abs(rec.fault[run]).astype(float), where="post", **TRUE_STYLE, label="true fault")
    ax.set_ylim(-0.15, 1.25)
    ax.set_yticks([0, 1])
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)

    # isolation
    ax = axs[7]
    ax.step(t, result.fi[run], where="post", lw=0.9, color="tab:green", label="fi(k)")
    ax.step(
        t, np.where(rec.fault[run] != 0, tf["fi"], 0), where="post", **TRUE_STYLE, label="true fi"
    )
    ticks, tlabels = _fi_ticks(names)
    ax.set_yticks(ticks, tlabels, fontsize=8)
    ax.set_ylim(-len(names) - 0.4, len(names) + 0.4)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)

    for ax, lab in zip(axs, labels):
        ax.set_ylabel(lab)
        ax.axvspan(t[0], arm_t, color="0.92", zorder=0, lw=0)
        if tf["time"] is not None:
            ax.axvline(tf["time"], **FAULT_LINE)
        ax.tick_params(labelsize=8)
        ax.grid(True, lw=0.3, alpha=0.6)
    axs[-1].set_xlabel("time [s]")
    axs[-1].set_xlim(t[0], t[-1] + rec.Ts)
    # markers' captions above the top panel, clear of the data
    if tf["time"] is not None:
        axs[0].annotate(
            f"fault: {tf['parameter']} → {tf['factor']:g} {tf['parameter']} at {tf['time']:g} s",
            xy=(tf["time"], 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(0, 2),
            textcoords="offset points",
            ha="center",
            va="bottom",
            fontsize=8,
        )
    axs[0].annotate(
        "start-up",
        xy=(arm_t / 2, 1.0),
        xycoords=("data", "axes fraction"),
        xytext=(0, 2),
        textcoords="offset points",
        ha="center",
        va="bottom",
        fontsize=7,
        color="0.4",
    )
    det = first_detection(result, run, tf["step"])
    if title is None:
        what = (
            "nominal"
            if tf["time"] is None
            else f"{tf['parameter']} → {tf['factor']:g} {tf['parameter']} at {tf['time']:g} s"
        )
        title = f"Diagnosis signals, run {run} ({what}, seed {rec.seeds[run]})"
    fig.suptitle(title)
    set_data(
        fig,
        dict(
            run=run,
            limit=limit,
            fault=tf,
            detection_time=det,
            detection_delay=None if det is None or tf["time"] is None else det - tf["time"],
            panels=labels,
            isolation_shown_from=float(t[k_iso]) if k_iso < len(t) else None,
        ),
    )
    return maybe_save(fig, path)


def fig2(
    result: DiagnosisResult,
    run: int = 0,
    path: str | PathLike | None = None,
    *,
    mask_isolation: bool = True,
) -> Figure:
    """Paper Fig. 2, "Signals for fault F1a." (:func:`fig_signals` of run ``run``).

    ``an(k)`` and ``fm(k)`` are drawn from the first detection on (``mask_isolation``).
    """
    return fig_signals(
        result, run, "Signals for fault F1a.", mask_isolation=mask_isolation, path=path
    )


def fig3(
    result: DiagnosisResult,
    run: int = 1,
    path: str | PathLike | None = None,
    *,
    mask_isolation: bool = True,
) -> Figure:
    """Paper Fig. 3, "Signals for fault F1b." (:func:`fig_signals` of run ``run``).

    ``an(k)`` and ``fm(k)`` are drawn from the first detection on (``mask_isolation``).
    """
    return fig_signals(
        result, run, "Signals for fault F1b.", mask_isolation=mask_isolation, path=path
    )
