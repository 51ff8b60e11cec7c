"""The paper's figures 1–5 (and the loop-delay study) drawn from result records, matplotlib only.

Every function takes a result record -- a :class:`fdi_repro.schemes.paper.diagnosis.DiagnosisResult`
or the rows of :func:`fdi_repro.studies.loopdelay.delay_study` -- and **never re-runs an
algorithm**; it returns the :class:`matplotlib.figure.Figure` without showing or saving it (use
:func:`save`, or pass ``path=``).  Figures are built with the object-oriented API
(:class:`matplotlib.figure.Figure`, no pyplot state), so they display inline in a notebook when they
are the value of a cell and never touch the pyplot figure manager of a script; the CLI saves them as
PNG with any backend.

The key numbers drawn on each figure are attached as ``fig.fdi_data``, a plain ``dict``
(documented per function), so notebooks and tests can read them without digging into artists.

This module is the one place to import the figures from.  They are written by concept in four
modules -- the signals versus time (:mod:`fdi_repro.figsignals`), the scores and parameter
spaces (:mod:`fdi_repro.figspaces`), the loop itself (:mod:`fdi_repro.figloop`) and the
distributions over many runs (:mod:`fdi_repro.figdistributions`) -- over the shared checks and
styles of :mod:`fdi_repro.figbase`; every public name is re-exported here.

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

from .figbase import IV_COLORS, save, true_fault
from .figdistributions import EcdfPanel, ecdf, fig_ecdfs
from .figloop import fig1_block_diagram, fig_loop_delay
from .figsignals import fig2, fig3, fig_signals
from .figspaces import fig4_scores, fig5_influence

__all__ = [
    "fig1_block_diagram",
    "fig_signals",
    "fig2",
    "fig3",
    "fig4_scores",
    "fig5_influence",
    "fig_loop_delay",
    "fig_ecdfs",
    "EcdfPanel",
    "ecdf",
    "save",
    "true_fault",
    "IV_COLORS",
]
