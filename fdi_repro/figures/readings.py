"""Figures of a readings search (:mod:`fdi_repro.studies.readings`), and the command's output
directory.

* :func:`plot_heatmap`: the fraction of seeds on which each claim holds, for the best readings;
* :func:`plot_marginals`: the marginal effect of each axis value on each claim.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..studies.outputs import atomic_write, write_json
from ..studies.readingfiles import search_csv_rows, search_json
from ..studies.readings import AXES, CLAIM_IDS, HOLD, PAPER_CLAIMS, default_reading
from ..studies.readingsearch import SearchResult, marginal_effects

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["plot_heatmap", "plot_marginals", "marginal_table", "write_outputs"]


def _claim_labels() -> list[str]:
    return [c if c in PAPER_CLAIMS else f"{c} (not claimed)" for c in CLAIM_IDS]


def _figure(figsize) -> Figure:
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout="constrained")


def plot_heatmap(result: SearchResult, n: int = 30) -> Figure:
    """Claims (columns) x the ``n`` best readings (rows), colour = fraction of seeds; cells
    where the claim holds (>= 80 %) are marked."""
    best = result.ranked()[:n]
    M = np.array([[r.claims[c].fraction for c in CLAIM_IDS] for r in best])
    fig = _figure((13.0, 0.32 * len(best) + 2.6))
    ax = fig.add_subplot(1, 1, 1)
    im = ax.imshow(M, vmin=0, vmax=1, cmap="viridis", aspect="auto")
    ax.set_xticks(range(len(CLAIM_IDS)), _claim_labels(), rotation=60, ha="right", fontsize=8)
    ax.set_yticks(
        range(len(best)),
        [f"#{i + 1} ({r.n_holding}) " + r.reading.label for i, r in enumerate(best)],
        fontsize=6.5,
    )
    ii, jj = np.nonzero(M >= HOLD)
    ax.plot(jj, ii, "w.", ms=3)
    fig.colorbar(
        im,
        ax=ax,
        label=f"fraction of the {len(result.seeds)} seeds (dot: >= {HOLD:.0%})",
        shrink=0.8,
    )
    ax.set_title(f"the {len(best)} best readings (in brackets: paper claims holding)", fontsize=10)
    return fig


def marginal_table(result: SearchResult) -> dict:
    """``{axis: {value: {claim: effect}}}``: over the factorial stage for its axes (main
    effects: mean over the factorial's readings with the value, minus the factorial's mean),
    one-axis changes from the default for the others."""
    ref = result.reference
    fact_axes = set(result.stages.get("factorial", {}).get("axes", []))
    fact = [r for r in result.results if r.stage == "factorial"]
    out = {}
    others = {n: v for n, v in result.axes.items() if n not in fact_axes}
    if fact_axes:
        out.update(
            marginal_effects(fact, {n: result.axes[n] for n in result.axes if n in fact_axes})
        )
    base = default_reading()
    one = [r for r in result.results if len([n for n, v in r.reading.values if v != base[n]]) <= 1]
    for n, vals in others.items():
        sel = [r for r in one if all(r.reading[m] == base[m] for m in result.axes if m != n)]
        out[n] = marginal_effects(sel, {n: vals}, ref)[n]
    return {n: out[n] for n in result.axes if n in out}


def plot_marginals(result: SearchResult) -> Figure:
    """Effect of each axis value (rows, grouped by axis) on each claim's fraction (columns):
    main effects over the factorial for its axes, changes from the default for the others
    (:func:`marginal_table`)."""
    tab = marginal_table(result)
    fact_axes = set(result.stages.get("factorial", {}).get("axes", []))
    rows, labels = [], []
    for n, vals in tab.items():
        for v, eff in vals.items():
            rows.append([eff[c] for c in CLAIM_IDS])
            labels.append(
                f"{n} = {v}"
                + (" *" if v == AXES[n].default else "")
                + (" (F)" if n in fact_axes else "")
            )
    M = np.array(rows) if rows else np.zeros((0, len(CLAIM_IDS)))
    fig = _figure((13.0, 0.22 * len(rows) + 2.4))
    ax = fig.add_subplot(1, 1, 1)
    im = ax.imshow(M, vmin=-1, vmax=1, cmap="RdBu", aspect="auto")
    ax.set_xticks(range(len(CLAIM_IDS)), _claim_labels(), rotation=60, ha="right", fontsize=8)
    ax.set_yticks(range(len(labels)), labels, fontsize=6.5)
    fig.colorbar(im, ax=ax, label="effect on the fraction of seeds", shrink=0.8)
    ax.set_title(
        "effect of each axis value (* = default). (F): factorial axes, main effect = "
        "mean over the factorial at the value minus the factorial's mean; others: "
        "change from the default",
        fontsize=8,
    )
    return fig


def write_outputs(result: SearchResult, out_dir, plots: bool = True) -> dict:
    """Write ``readings.json``, ``readings.csv`` and (optionally) ``heatmap.png`` and
    ``marginals.png`` into ``out_dir``, each atomically.  Returns ``name -> path``."""
    out = Path(out_dir)
    paths = {"readings.json": write_json(out / "readings.json", search_json(result))}
    rows = list(search_csv_rows(result))

    def write(fh):
        csv.writer(fh).writerows(rows)

    paths["readings.csv"] = atomic_write(out / "readings.csv", write, newline="")
    if plots:
        for name, fig in (
            ("heatmap.png", plot_heatmap(result)),
            ("marginals.png", plot_marginals(result)),
        ):
            tmp = out / f".{name}.tmp.png"
            fig.savefig(tmp, dpi=110)
            tmp.replace(out / name)
            paths[name] = out / name
    return paths
