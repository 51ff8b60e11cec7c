"""The paper's scheme, on-line diagnosis loop of paper III.C: VFF-RLS -> sliding-window PCA ->
influence matrix.

Per sample ``k`` (one compiled loop over time, runs in parallel; :mod:`fdi_repro._engine.online`):

1. VFF-RLS updates ``theta(k)`` of ARX(3, 2, 6) from ``(r, y)`` (II.C, :mod:`fdi_repro.ident.rls`);
2. after start-up, the window detector tests the centroid of the last ``L = 15`` projected
   ``theta`` against the T^2 ellipse (II.D, :mod:`fdi_repro.detect.window`);
3. a detection onset at sample ``k`` is fed back to the RLS as ``k_f = k + 1``: the post-fault
   forgetting law acts from the next sample on ("k_f is updated after fault detection");
4. from the first detection onset on, ``Delta theta = theta(k) - theta_nom`` is isolated by the
   angle method and its magnitude estimated by eq. (12) (II.E,
   :mod:`fdi_repro.isolate.influence_matrix`); ``DiagnosisConfig(isolate="alarm")`` isolates only
   while the alarm is on.

Isolation does not feed back into the loop, so step 4 is a second compiled pass over the
record; ``an(k)`` and ``fm(k)`` are computed at every sample (as plotted in Figs. 2–3), the
isolation signal ``fi(k)`` only where isolation is active.

After a detection that the data do not confirm
----------------------------------------------
The paper gives the memory horizon for three situations (start-up, "the nominal region without
faults", "the faulty situations") and updates ``k_f`` "after fault detection"; it does not say
what happens when an alarm ends.  ``DiagnosisConfig.release`` decides: ``None`` (the default,
the reading closest to the paper's single-fault runs) keeps the post-fault law, which tends to
``tau_s``, for the rest of the run; a number of seconds returns the estimator to the nominal
law (``tau_n``) once the alarm has been off for that long (the detector is back in "the nominal
region without faults").  Both are axes of the readings search (:mod:`fdi_repro.studies.readings`).

Training (the PCA nominal model, "built off-line for the nominal region", III.C) is a separate
step, :func:`~fdi_repro.schemes.paper.nominal.train_nominal`: RLS over a fault-free record, and
the ``theta(k)`` of the nominal region (default 40–840 s, 2400 samples) feed
:func:`fdi_repro.detect.pca.fit_pca`.  ``theta_nom`` of the isolation is the mean of the same
samples ("estimated in the nominal region").

Modules, in the order of the data flow:

* :mod:`~fdi_repro.schemes.paper.config`: :class:`~fdi_repro.schemes.paper.config.DiagnosisConfig`
  and the values of its modes;
* :mod:`~fdi_repro.schemes.paper.nominal`: the nominal model, its training and its limit;
* :mod:`~fdi_repro.schemes.paper.online`: the on-line loop (RLS, window detector, feedback) and
  the isolation signals;
* :mod:`~fdi_repro.schemes.paper.models`: the off-line models of the family of the paper's
  scheme and its variants (what they share, and each member's);
* :mod:`~fdi_repro.schemes.paper.scheme`: the paper's scheme and its variants as schemes of
  the registry (:class:`~fdi_repro.schemes.paper.scheme.PaperScheme`), and their family, which
  runs them together sharing the on-line loops;
* :mod:`~fdi_repro.schemes.paper.diagnosis`: the whole diagnosis of a record
  (:func:`~fdi_repro.schemes.paper.diagnosis.diagnose`, every signal of Figs. 2–3) and the
  paper's scheme from a trained nominal model
  (:func:`~fdi_repro.schemes.paper.diagnosis.run_paper`).

The public names of the six modules are re-exported here (imported when first used).
"""

from __future__ import annotations

import importlib
from typing import Any

#: Public name -> the module of this package that defines it.
_EXPORTS = {
    "THRESHOLDS": "config",
    "ISOLATION_SPACES": "config",
    "DEVIATIONS": "config",
    "ISOLATE_WHEN": "config",
    "ThresholdMode": "config",
    "IsolationSpace": "config",
    "Deviation": "config",
    "IsolateWhen": "config",
    "DiagnosisConfig": "config",
    "NominalModel": "nominal",
    "threshold": "nominal",
    "train_nominal": "nominal",
    "open_loop_estimates": "nominal",
    "OnlineResult": "online",
    "online_arx": "online",
    "isolation_signals": "online",
    "PaperBase": "models",
    "PaperModel": "models",
    "Estimator": "models",
    "paper_base": "models",
    "PaperScheme": "scheme",
    "PaperFamily": "scheme",
    "DiagnosisResult": "diagnosis",
    "diagnose": "diagnosis",
    "run_paper": "diagnosis",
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
