"""Distributions over many runs: empirical CDFs with the paper's value marked.

A single run is one draw of the dither and the sensor noise; the book's robustness sections
show, for many seeds, the distribution of each number the paper reports (a detection delay, a
final angle, a fault magnitude) as an empirical cumulative distribution function (ECDF), with
the paper's value and, where known, the true value as vertical lines.  The figure is drawn from
arrays of per-run values (e.g. the columns of :func:`fdi_repro.studies.metrics.run_metrics`); it
never runs a simulation.  Re-exported by :mod:`fdi_repro.figures`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from os import PathLike

import numpy as np
from matplotlib.figure import Figure

from .base import maybe_save, set_data

__all__ = ["EcdfPanel", "ecdf", "fig_ecdfs"]


@dataclass(frozen=True)
class EcdfPanel:
    """One panel of :func:`fig_ecdfs`.

    Parameters
    ----------
    title : str
        Panel title (e.g. ``"F1a: detection delay"``).
    samples : mapping of str to array_like, shape (n,)
        Per-run values of each group (e.g. ``{"F1a": delays}``); NaN marks a run without a
        value (undetected, never isolated), which counts in ``n`` but never in the curve.
    xlabel : str
    paper : float or None
        The paper's value, drawn as a dashed black line.
    truth : float or None
        The true value (e.g. the simulated fault size), drawn as a dotted grey line.
    log : bool
        Logarithmic x axis (delays spanning decades).
    """

    title: str
    samples: Mapping[str, Sequence[float]]
    xlabel: str = ""
    paper: float | None = None
    truth: float | None = None
    log: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.title, str):
            raise ValueError(f"title must be a str, got {self.title!r}")
        if not isinstance(self.samples, Mapping) or not self.samples:
            raise ValueError("samples must be a non-empty mapping of group name -> values")
        for name, v in self.samples.items():
            arr = np.asarray(v, dtype=float)
            if arr.ndim != 1 or arr.size == 0:
                raise ValueError(f"samples[{name!r}] must be a non-empty 1-D array of values")
            if np.any(np.isinf(arr)):
                raise ValueError(f"samples[{name!r}] contains inf (use NaN for 'no value')")
        for name in ("paper", "truth"):
            x = getattr(self, name)
            if x is not None and not np.isfinite(float(x)):
                raise ValueError(f"{name} must be a finite number or None, got {x!r}")


def ecdf(values: Sequence[float]) -> tuple[np.ndarray, np.ndarray, int]:
    """Empirical CDF of ``values`` over *all* runs, NaN (no value) included in the count.

    Returns
    -------
    x : ndarray, shape (k,)
        The finite values, sorted.
    p : ndarray, shape (k,)
        ``p[i] = (i + 1) / n``: the fraction of the ``n`` runs with a value ``<= x[i]``; it tops
        out at ``k / n``, the fraction of runs that have a value at all.
    n : int
        Number of runs.
    """
    v = np.asarray(values, dtype=float).ravel()
    if np.any(np.isinf(v)):
        raise ValueError("values contains inf (use NaN for 'no value')")
    n = v.size
    x = np.sort(v[np.isfinite(v)])
    return x, np.arange(1, x.size + 1) / max(n, 1), n


def fig_ecdfs(
    panels: Sequence[EcdfPanel],
    *,
    ncols: int = 2,
    title: str | None = None,
    path: str | PathLike | None = None,
) -> Figure:
    """A grid of ECDF panels (:class:`EcdfPanel`), one step curve per group.

    Each curve is the fraction of *all* runs with a value at most ``x`` (:func:`ecdf`), so a
    curve that stops below 1 says how many runs had no value (e.g. were never detected); the
    legend gives ``finite / n`` and the median of the finite values.

    Parameters
    ----------
    panels : sequence of EcdfPanel
    ncols : int
        Panels per row.
    title : str, optional
        Figure title.
    path : str or path-like, optional
        If given, also save the figure there.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per panel.  ``fig.fdi_data["panels"]``: per panel a dict ``title`` and
        ``groups``: name -> ``{"n", "finite", "median", "x", "p"}`` (the curve drawn).
    """
    panels = list(panels)
    if not panels or not all(isinstance(p, EcdfPanel) for p in panels):
        raise ValueError("panels must be a non-empty sequence of EcdfPanel")
    if isinstance(ncols, bool) or not isinstance(ncols, int) or ncols < 1:
        raise ValueError(f"ncols must be a positive int, got {ncols!r}")
    ncols = min(ncols, len(panels))
    nrows = -(-len(panels) // ncols)
    fig = Figure(figsize=(4.6 * ncols, 3.2 * nrows), layout="constrained")
    axs = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    data = []
    for ax, pan in zip(axs, panels):
        groups = {}
        for name, values in pan.samples.items():
            x, p, n = ecdf(values)
            med = float(np.median(x)) if x.size else float("nan")
            groups[name] = dict(n=n, finite=int(x.size), median=med, x=x, p=p)
            if x.size:
                # start the step at the first value, from 0
                ax.step(
                    np.r_[x[0], x],
                    np.r_[0.0, p],
                    where="post",
                    lw=1.3,
                    label=f"{name}: {x.size}/{n}, median {med:.3g}",
                )
            else:
                ax.plot([], [], label=f"{name}: 0/{n}")
        if pan.paper is not None:
            ax.axvline(
                float(pan.paper), color="k", ls="--", lw=1.1, label=f"paper: {float(pan.paper):g}"
            )
        if pan.truth is not None:
            ax.axvline(
                float(pan.truth), color="0.5", ls=":", lw=1.3, label=f"true: {float(pan.truth):g}"
            )
        if pan.log:
            ax.set_xscale("log")
        ax.set_ylim(0, 1.02)
        ax.set_title(pan.title, fontsize=10)
        ax.set_xlabel(pan.xlabel)
        ax.set_ylabel("fraction of runs")
        ax.grid(True, lw=0.3, alpha=0.6)
        ax.legend(fontsize=7.5, loc="best")
        data.append(dict(title=pan.title, groups=groups))
    for ax in axs[len(panels) :]:
        ax.set_axis_off()
    if title:
        fig.suptitle(title)
    set_data(fig, dict(panels=data))
    return maybe_save(fig, path)
