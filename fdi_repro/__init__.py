"""fdi_repro: executable reproduction of Brito Palma, Vieira Coito & Neves da Silva.

The package is laid out in the order the data flow through the paper's scheme, one subpackage
per stage; a module imports only from its own stage or an earlier one
(``tests/test_layout.py`` checks it):

1. :mod:`fdi_repro._validate` (input checks) and :mod:`fdi_repro._engine` (the numba kernels),
   at the bottom;
2. :mod:`fdi_repro.loop`: the plant, the PI controller, the closed-loop simulation, the relay
   tuning, the linear loop, the fault scenarios;
3. :mod:`fdi_repro.ident`: ARX models, VFF-RLS, the output-error model, the parity residual;
4. :mod:`fdi_repro.detect`: PCA, its limits, the sliding-window test, sequential tests;
5. :mod:`fdi_repro.isolate`: the influence matrix and its vectors, fault signatures, the
   Mahalanobis GLR;
6. :mod:`fdi_repro.schemes`: complete diagnoses (the paper's, and the others);
7. :mod:`fdi_repro.studies`: the paper's experiments, the comparison with its numbers, Monte
   Carlo, the readings search;
8. :mod:`fdi_repro.figures`: the figures, drawn from result records;
9. :mod:`fdi_repro.explorer` and :mod:`fdi_repro.cli`: the interactive explorer and the command
   line.

The names a reader starts from are available here; each is imported from its module when first
used, so ``import fdi_repro`` stays light (no python-control, numba or matplotlib).
"""

from __future__ import annotations

import importlib
from typing import Any

#: Public name -> the module that defines it.
_EXPORTS = {
    "LoopConfig": "fdi_repro.loop.simulation",
    "Fault": "fdi_repro.loop.simulation",
    "simulate": "fdi_repro.loop.simulation",
    "parse_scenario": "fdi_repro.loop.scenarios",
    "InfluenceMatrix": "fdi_repro.isolate.influence_matrix",
    "DiagnosisConfig": "fdi_repro.schemes.paper.config",
    "train_nominal": "fdi_repro.schemes.paper.nominal",
    "diagnose": "fdi_repro.schemes.paper.diagnosis",
    "setup": "fdi_repro.studies.experiments",
    "run_experiments": "fdi_repro.studies.experiments",
    "reproduce": "fdi_repro.studies.results",
    "run_montecarlo": "fdi_repro.studies.montecarlo",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
