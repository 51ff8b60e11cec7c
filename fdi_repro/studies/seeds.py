"""The seeds of the studies' default runs, as constants with no numerical library behind them
(the command line reads them to build its parser).

Every random draw of the package comes from a seed its caller gives; these are the seeds the
book and the command use when the reader gives none.
"""

from __future__ import annotations

__all__ = ["DEFAULT_SEED", "VALIDATION_SEED0"]

#: Seed of the book's and the command's example runs (F1a and F1b, the Monte Carlo's base seed).
DEFAULT_SEED = 7
#: First of the fresh seeds ``VALIDATION_SEED0, VALIDATION_SEED0 + 1, ...`` on which the
#: readings search re-runs its finalists (:func:`fdi_repro.studies.readingsearch.search`): far
#: from the search's own seeds ``0 .. N-1``.
VALIDATION_SEED0 = 10_000
