"""The interface every diagnosis scheme offers to the evaluation.

A *scheme* is an off-line ``fit_<scheme>(...)`` that returns a frozen model and an on-line
``run_<scheme>(record, model) -> SchemeResult``.  :class:`SchemeResult` carries, per run and
sample, what the evaluation (:mod:`fdi_repro.studies.evaluation`) needs and nothing else:

* ``fd`` (N, K) bool — the alarm is on;
* ``onset`` (N, K) bool — first sample of each alarm (a detection instant);
* ``fi`` (N, K) int — the isolation: ``+(j + 1)`` / ``-(j + 1)`` for an increase / decrease
  of parameter ``names[j]``, ``0`` for none or "not yet isolated" (alarm on, decision
  pending), and :data:`~fdi_repro.isolate.influence_matrix.UNKNOWN` for "a fault, but none of
  the templates explains it";
* ``magnitude`` (N, K) float — estimated ``Delta gamma`` of the isolated parameter (NaN
  where nothing is isolated);
* ``cost_s`` — wall-clock seconds of the on-line part (the simulation excluded).

:func:`fdi_repro.schemes.paper.diagnosis.run_paper` wraps the paper's scheme in this interface,
so the paper and the new schemes are evaluated by one function on the same records.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..isolate.influence_matrix import UNKNOWN

__all__ = ["SchemeResult"]


@dataclass(frozen=True, eq=False)
class SchemeResult:
    """Per-sample output of a diagnosis scheme for ``N`` runs of ``K`` samples.

    Attributes
    ----------
    fd, onset : ndarray of bool, shape (N, K)
    fi : ndarray of int64, shape (N, K)
        Isolation codes (see the module docstring).
    magnitude : ndarray of float, shape (N, K)
    names : tuple of str
        Template parameters of the codes ``+-(j + 1)``.
    Ts : float
        Sampling period [s].
    cost_s : float
        Wall-clock time of the on-line part for all ``N`` runs [s].
    scheme : str
        Name of the scheme (for tables).
    """

    fd: np.ndarray
    onset: np.ndarray
    fi: np.ndarray
    magnitude: np.ndarray
    names: tuple[str, ...]
    Ts: float
    cost_s: float
    scheme: str

    def __post_init__(self) -> None:
        fd = np.asarray(self.fd)
        if fd.ndim != 2 or fd.dtype != bool:
            raise ValueError(f"fd must be a bool array of shape (N, K), got {fd.dtype} {fd.shape}")
        for name in ("onset", "fi", "magnitude"):
            a = np.asarray(getattr(self, name))
            if a.shape != fd.shape:
                raise ValueError(f"{name} must have the shape of fd {fd.shape}, got {a.shape}")
        if np.asarray(self.onset).dtype != bool:
            raise ValueError("onset must be a bool array")
        fi = np.asarray(self.fi)
        if not np.issubdtype(fi.dtype, np.integer):
            raise ValueError(f"fi must hold integer codes, got {fi.dtype}")
        p = len(self.names)
        bad = (fi != UNKNOWN) & (np.abs(fi) > p)
        if bad.any():
            raise ValueError(f"fi: codes must be in [-{p}, {p}] or UNKNOWN = {UNKNOWN}")
        if not self.Ts > 0:
            raise ValueError(f"Ts must be > 0, got {self.Ts!r}")

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(np.asarray(self.fd).shape)
