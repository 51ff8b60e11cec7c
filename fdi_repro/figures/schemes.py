"""The paper's Figs. 2–3 redrawn for the structured scheme (:mod:`fdi_repro.schemes.structured`).

The same layout as the paper's figures where the signals exist — reference, output and
controller output on top, the detection and isolation signals at the bottom — with the
structured scheme's own statistics in between: its two residuals (plant output error and
controller parity, in units of their nominal standard deviations), the three CUSUMs against
their common threshold, and the estimated fault magnitude.  The detection signal (on or off)
and the isolation code each have their own axis.
"""

from __future__ import annotations

from collections.abc import Mapping
from os import PathLike
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from .._validate import check_int
from ..isolate.influence_matrix import UNKNOWN
from ..loop.simulation import SimRecord
from ..schemes.base import SchemeResult

__all__ = ["fig_structured"]


def fig_structured(
    record: SimRecord,
    result: SchemeResult,
    signals: Mapping[str, Any],
    run: int = 0,
    title: str | None = None,
    path: str | PathLike | None = None,
    window: tuple[float, float] | None = None,
) -> Figure:
    """Signals of one run diagnosed by the structured scheme.

    Parameters
    ----------
    record : SimRecord
        The simulated runs.
    result : SchemeResult
        From :func:`fdi_repro.schemes.structured.run_structured` on ``record``.
    signals : dict of str
        From :func:`fdi_repro.schemes.structured.structured_signals` on ``record``.
    run : int
        Which run to draw.
    title : str, optional
    path : path, optional
        Also save the figure there (PNG, 120 dpi).
    window : (t0, t1), optional
        Time window [s] to draw (default: the whole run).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not isinstance(record, SimRecord):
        raise ValueError(f"record must be a SimRecord, got {type(record).__name__}")
    if not isinstance(result, SchemeResult):
        raise ValueError(f"result must be a SchemeResult, got {type(result).__name__}")
    run = check_int(run, "run", minimum=0)
    if run >= record.n_runs or result.shape != record.y.shape:
        raise ValueError(f"run must be < {record.n_runs} and result must match the record")
    t = record.t
    sl = slice(None) if window is None else (t >= window[0]) & (t <= window[1])
    tt = t[sl]
    fig = Figure(figsize=(9.0, 11.0), layout="constrained")
    axes = fig.subplots(8, 1, sharex=True)
    ax = axes[0]
    ax.plot(tt, record.r[run, sl], lw=0.6, label="r(k)")
    ax.plot(tt, record.y[run, sl], lw=0.6, label="y(k)")
    ax.legend(loc="upper right", fontsize=7, ncol=2)
    ax.set_ylabel("r, y")
    axes[1].plot(tt, record.u[run, sl], lw=0.6, color="tab:green")
    axes[1].set_ylabel("u(k)")
    axes[2].plot(tt, signals["r0"][run, sl], lw=0.5, color="tab:purple")
    axes[2].set_ylabel("plant residual\n[σ]")
    axes[3].plot(tt, signals["eps_c"][run, sl], lw=0.5, color="tab:brown")
    axes[3].set_ylabel("controller\nresidual [σ]")
    ax = axes[4]
    for key, lab in (("g_plant", "plant"), ("g_kp_plus", "Kp+"), ("g_kp_minus", "Kp−")):
        ax.plot(tt, np.minimum(signals[key][run, sl], 5 * signals["threshold"]), lw=0.7, label=lab)
    ax.axhline(signals["threshold"], color="k", ls="--", lw=0.8, label="threshold")
    ax.set_ylabel("CUSUM")
    ax.legend(loc="upper left", fontsize=7, ncol=4)
    axes[5].plot(tt, result.magnitude[run, sl], lw=0.8, color="tab:red")
    axes[5].set_ylabel("Δγ*")
    ax = axes[6]
    ax.step(tt, result.fd[run, sl].astype(float), where="post", lw=0.8, color="k")
    ax.set_yticks([0, 1], ["off", "on"])
    ax.set_ylim(-0.2, 1.2)
    ax.set_ylabel("detection\nfd")
    ax = axes[7]
    fi = result.fi[run, sl]
    shown = np.where(fi == UNKNOWN, 3.0, fi)
    ax.step(tt, shown, where="post", lw=1.0, color="tab:red", label="fi (3 = unknown)")
    fault = record.fault[run, sl]
    ax.step(tt, fault, where="post", ls=":", lw=1.0, color="tab:blue", label="true fault sign")
    ax.set_yticks([-2, -1, 0, 1, 2, 3], ["Kp−", "R−", "0", "R+", "Kp+", "unk."])
    ax.set_ylabel("isolation\nfi")
    ax.set_xlabel("t [s]")
    ax.legend(loc="upper left", fontsize=7, ncol=3)
    if title:
        fig.suptitle(title)
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig
