"""What every figure of the book shares: input checks, the true fault of a run, colours, saving.

The figure modules (:mod:`fdi_repro.figures.signals`, :mod:`fdi_repro.figures.spaces`,
:mod:`fdi_repro.figures.loop`; all re-exported by :mod:`fdi_repro.figures`) build
:class:`matplotlib.figure.Figure` objects with the object-oriented API, never through pyplot's
state, and attach the key numbers they draw as ``fig.fdi_data``.  This module holds the pieces
they have in common, so that each is written once.
"""

from __future__ import annotations

import numbers
from os import PathLike
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ..schemes.paper.diagnosis import DiagnosisResult

__all__ = [
    "IV_COLORS",
    "FAULT_LINE",
    "TRUE_STYLE",
    "check_result",
    "check_run",
    "iv_color",
    "true_fault",
    "first_detection",
    "arm_step",
    "save",
    "maybe_save",
    "set_data",
]

#: Colours of the influence vectors (imx order) in every figure.
IV_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")
#: Style of the fault-time marker line.
FAULT_LINE = dict(color="0.35", lw=0.8, ls="-", zorder=0.5)
#: Style of the "true" (known) signals.
TRUE_STYLE = dict(color="k", lw=1.2, ls=":")


def check_result(result: Any) -> DiagnosisResult:
    """``result`` if it is a :class:`~fdi_repro.schemes.paper.diagnosis.DiagnosisResult`, else
    ValueError."""
    if not isinstance(result, DiagnosisResult):
        raise ValueError(f"result must be a DiagnosisResult, got {type(result).__name__}")
    return result


def check_run(result: DiagnosisResult, run: Any) -> int:
    """``run`` as an int if it indexes a run of ``result`` (``0 <= run < N``), else ValueError."""
    n = result.n_runs
    if isinstance(run, bool) or not isinstance(run, numbers.Integral) or not 0 <= int(run) < n:
        raise ValueError(
            f"run must be an int with 0 <= run < {n} (runs in the result), got {run!r}"
        )
    return int(run)


def iv_color(j: int) -> str:
    """Colour of influence vector ``j`` (cycling through :data:`IV_COLORS`)."""
    return IV_COLORS[j % len(IV_COLORS)]


def true_fault(result: DiagnosisResult, run: int = 0) -> dict[str, Any]:
    """The true (simulated) fault of run ``run``, as used for the dotted reference lines.

    Parameters
    ----------
    result : DiagnosisResult
    run : int
        Run index, ``0 <= run < N``.

    Returns
    -------
    dict
        ``time`` : float or None, the fault time [s] (the first sample at which it acts);
        ``step`` : int or None, its sample index;
        ``parameter`` : str or None; ``factor`` : float or None;
        ``dgamma`` : float or None, the true relative deviation ``factor - 1`` (paper: +0.5 for
        F1a, -0.5 for F1b);
        ``index`` : int or None, the parameter's column in ``result.imx.names`` (None if the
        faulty parameter has no influence vector);
        ``fi`` : int, the true isolation value ``sign * (index + 1)``, or ``sign`` (+-1) when the
        parameter is not in the influence matrix, 0 for a fault-free run.
    """
    result = check_result(result)
    run = check_run(result, run)
    cfg = result.record.configs[run]
    if not cfg.faults:
        return dict(
            time=None, step=None, parameter=None, factor=None, dgamma=None, index=None, fi=0
        )
    f = min(cfg.faults, key=cfg.fault_step)
    k = cfg.fault_step(f)
    names = result.imx.names
    idx = names.index(f.parameter) if f.parameter in names else None
    fi = f.sign * (idx + 1) if idx is not None else f.sign
    return dict(
        time=float(k * cfg.Ts),
        step=int(k),
        parameter=f.parameter,
        factor=float(f.factor),
        dgamma=float(f.factor - 1.0),
        index=idx,
        fi=int(fi),
    )


def first_detection(result: DiagnosisResult, run: int, k0: int | None) -> float | None:
    """Time [s] of the first detection onset at or after sample ``k0`` (None if none)."""
    k0 = 0 if k0 is None else k0
    hit = np.flatnonzero(result.onset[run, k0:])
    return float(result.t[k0 + hit[0]]) if hit.size else None


def arm_step(result: DiagnosisResult) -> int:
    """First sample at which the detector of ``result`` runs (end of the RLS start-up)."""
    return result.config.arm_step(result.record.Ts)


def save(fig: Figure, path: str | PathLike) -> None:
    """Save ``fig`` (PNG, or the format of ``path``'s suffix) at 120 dpi, tight, and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or path-like
        Output file; its directory must exist.

    Notes
    -----
    "Close" releases the figure from pyplot's figure manager if it is registered there (a
    figure made with ``plt.subplots``); the figures of this package are not, so nothing else
    is affected.
    """
    if not isinstance(fig, Figure):
        raise ValueError(f"fig must be a matplotlib Figure, got {type(fig).__name__}")
    fig.savefig(path, dpi=120, bbox_inches="tight")
    import matplotlib.pyplot as plt  # only to release a pyplot-managed figure

    plt.close(fig)


def set_data(fig: Figure, data: dict[str, Any]) -> Figure:
    """Attach ``data``, the key numbers a figure draws, as ``fig.fdi_data``; return ``fig``."""
    fig.fdi_data = data  # type: ignore[attr-defined]  # our attribute on matplotlib's Figure
    return fig


def maybe_save(fig: Figure, path: str | PathLike | None) -> Figure:
    """Save ``fig`` to ``path`` (120 dpi, tight) when a path is given; return ``fig``."""
    if path is not None:
        fig.savefig(path, dpi=120, bbox_inches="tight")
    return fig
