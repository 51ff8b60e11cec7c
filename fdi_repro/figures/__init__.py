"""Figures, seventh stage of the data flow: the paper's figures 1–5 (and the book's others) drawn
from result records, matplotlib only.

Every function takes a result record -- a
:class:`~fdi_repro.schemes.paper.diagnosis.DiagnosisResult`, the rows of
:func:`~fdi_repro.studies.loopdelay.delay_study`, a Monte Carlo or readings result -- and
**never re-runs an algorithm**; it returns the :class:`matplotlib.figure.Figure` without showing
or saving it (use :func:`~fdi_repro.figures.base.save`, or pass ``path=``).  Figures are built
with the object-oriented API (:class:`matplotlib.figure.Figure`, no pyplot state), so they
display inline in a notebook when they are the value of a cell and never touch the pyplot
figure manager of a script; the CLI saves them as PNG with any backend.

The key numbers drawn on each figure are attached as ``fig.fdi_data``, a plain ``dict``
(documented per function), so notebooks and tests can read them without digging into artists.

The figures are written by concept -- the signals versus time
(:mod:`~fdi_repro.figures.signals`), the scores and parameter spaces
(:mod:`~fdi_repro.figures.spaces`), the loop itself (:mod:`~fdi_repro.figures.loop`) and the
distributions over many runs (:mod:`~fdi_repro.figures.distributions`) -- over the shared
checks and styles of :mod:`~fdi_repro.figures.base`; the figures of a Monte Carlo
(:mod:`~fdi_repro.figures.montecarlo`), of a readings search (:mod:`~fdi_repro.figures.readings`)
and of the structured scheme (:mod:`~fdi_repro.figures.schemes`) have their own modules.  The
paper's figures are re-exported here (``from fdi_repro import figures; figures.fig2(...)``),
imported when first used:

=====================  =====================================================================
Function               Paper
=====================  =====================================================================
fig1_block_diagram     Fig. 1, closed-loop architecture (II.B), plus our loop delay ``z^-d``
fig_signals            Figs. 2-3: r, y, u, cd, an, fm, fd, fi versus time (IV.A)
fig2, fig3             the same with the paper's captions (F1a, F1b)
fig4_scores            Fig. 4: PCA scores and the T^2 threshold ellipse of eq. (7)
fig5_influence         Fig. 5: influence vectors and feature deviation in the {a1; a2} plane
fig_loop_delay         not in the paper: relay tuning and stability versus loop delay ``d``
fig_ecdfs              not in the paper: distributions over many seeds, the paper's value marked
=====================  =====================================================================
"""

from __future__ import annotations

import importlib
from typing import Any

#: Public name -> the module of this package that defines it.
_EXPORTS = {
    "fig1_block_diagram": "loop",
    "fig_signals": "signals",
    "fig2": "signals",
    "fig3": "signals",
    "fig4_scores": "spaces",
    "fig5_influence": "spaces",
    "fig_loop_delay": "loop",
    "fig_ecdfs": "distributions",
    "EcdfPanel": "distributions",
    "ecdf": "distributions",
    "save": "base",
    "true_fault": "base",
    "IV_COLORS": "base",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
