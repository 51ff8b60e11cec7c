"""The interface of a diagnosis scheme: the :class:`Scheme` protocol and its :class:`SchemeResult`.

A *scheme* (modelled on scikit-learn's estimator protocol and PyOD's ``BaseDetector``) is a
configured object with

* ``name`` and ``description`` (a registry key and one line for the tables);
* ``fit(training, loop) -> model``: everything off-line, from a fault-free training record
  (:class:`~fdi_repro.loop.simulation.SimRecord`) and the nominal loop
  (:class:`~fdi_repro.loop.simulation.LoopConfig`); the model is a frozen object;
* ``run(records, model) -> SchemeResult``: the on-line part over ``N`` records at once.

Optional attributes, read where present: ``family`` (a hashable :class:`Family` whose members
share their off-line and on-line work), ``statistic`` (the name of the open-loop statistic in
:attr:`SchemeResult.statistics` whose first crossings describe its detector in a ROC) and
``isolates`` (False for a detection-only scheme; default True).  The registry of schemes is
:mod:`fdi_repro.schemes.registry`.

:class:`SchemeResult` carries, per run and sample, what the evaluation needs:

* ``fd`` (N, K) bool — the alarm is on;
* ``onset`` (N, K) bool — first sample of each alarm (a detection instant);
* ``fi`` (N, K - fi_from) int — the isolation from sample ``fi_from`` on: ``+(j + 1)`` /
  ``-(j + 1)`` for an increase / decrease of parameter ``names[j]``, ``0`` for none or "not yet
  isolated" (alarm on, decision pending), and
  :data:`~fdi_repro.isolate.influence_matrix.UNKNOWN` for "a fault, but none of the templates
  explains it";
* ``magnitude`` (N, T) float — estimated ``Delta gamma`` of the isolated parameter over the
  final ``T <= K - fi_from`` samples (NaN where nothing is isolated);
* ``fm``, ``an`` (N, T, p), optional — eq. (12) magnitudes and direct angles [deg] of every
  template over the same samples (the paper's isolation);
* ``statistics`` — optional open-loop statistic traces (N, K) by name, for the ROC, and
  ``statistic_limits``, the operating limit on each;
* ``cost_s`` — wall-clock seconds of the on-line part (the simulation excluded).

A batched run may skip the isolation before ``fi_from`` (a Monte Carlo needs it from the fault
on) and keep the magnitudes and angles of the final tail only (a Monte Carlo averages them
there); ``run`` gives the whole record (``fi_from = 0``, ``T = K``).
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..isolate.influence_matrix import UNKNOWN
from ..loop.simulation import LoopConfig, SimRecord

__all__ = ["SchemeResult", "Scheme", "Family"]


@dataclass(frozen=True, eq=False)
class SchemeResult:
    """Per-sample output of a diagnosis scheme for ``N`` runs of ``K`` samples.

    Attributes
    ----------
    fd, onset : ndarray of bool, shape (N, K)
    fi : ndarray of int64, shape (N, K - fi_from)
        Isolation codes (see the module docstring).
    magnitude : ndarray of float, shape (N, T)
        Over the final ``T`` samples, ``1 <= T <= K - fi_from``.
    names : tuple of str
        Template parameters of the codes ``+-(j + 1)``.
    Ts : float
        Sampling period [s].
    cost_s : float
        Wall-clock time of the on-line part for all ``N`` runs [s].
    scheme : str
        Name of the scheme (for tables).
    fi_from : int
        First sample of ``fi``.
    fm, an : ndarray, shape (N, T, p), optional
        Eq. (12) magnitudes and direct angles [deg] of every template over the samples of
        ``magnitude`` (influence-matrix schemes).
    statistics : mapping of str to ndarray, shape (N, K)
        Open-loop detection statistics by ROC name (e.g. ``"T2"``), for first-crossing ROCs.
    statistic_limits : mapping of str to float
        The operating limit of each statistic (its detector's threshold on it).
    """

    fd: np.ndarray
    onset: np.ndarray
    fi: np.ndarray
    magnitude: np.ndarray
    names: tuple[str, ...]
    Ts: float
    cost_s: float
    scheme: str
    fi_from: int = 0
    fm: np.ndarray | None = None
    an: np.ndarray | None = None
    statistics: Mapping[str, np.ndarray] = field(default_factory=dict)
    statistic_limits: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        fd = np.asarray(self.fd)
        if fd.ndim != 2 or fd.dtype != bool:
            raise ValueError(f"fd must be a bool array of shape (N, K), got {fd.dtype} {fd.shape}")
        N, K = fd.shape
        onset = np.asarray(self.onset)
        if onset.shape != fd.shape:
            raise ValueError(f"onset must have the shape of fd {fd.shape}, got {onset.shape}")
        if onset.dtype != bool:
            raise ValueError("onset must be a bool array")
        if (
            isinstance(self.fi_from, bool)
            or not isinstance(self.fi_from, (int, np.integer))
            or not 0 <= self.fi_from < K
        ):
            raise ValueError(f"fi_from must be an int in [0, {K}), got {self.fi_from!r}")
        part = (N, K - int(self.fi_from))
        fi = np.asarray(self.fi)
        if fi.shape != part:
            raise ValueError(
                f"fi must have shape {part} (fi_from = {self.fi_from}), got {fi.shape}"
            )
        mshape = np.shape(self.magnitude)
        if len(mshape) != 2 or mshape[0] != N or not 1 <= mshape[1] <= part[1]:
            raise ValueError(
                f"magnitude must have shape (N, T) = ({N}, T) with 1 <= T <= {part[1]}, "
                f"got {mshape}"
            )
        if not np.issubdtype(fi.dtype, np.integer):
            raise ValueError(f"fi must hold integer codes, got {fi.dtype}")
        p = len(self.names)
        bad = (fi != UNKNOWN) & (np.abs(fi) > p)
        if bad.any():
            raise ValueError(f"fi: codes must be in [-{p}, {p}] or UNKNOWN = {UNKNOWN}")
        for name in ("fm", "an"):
            a = getattr(self, name)
            if a is not None and np.shape(a) != mshape + (p,):
                raise ValueError(f"{name} must have shape {mshape + (p,)}, got {np.shape(a)}")
        if (self.fm is None) != (self.an is None):
            raise ValueError("fm and an must be given together")
        if not isinstance(self.statistics, Mapping):
            raise ValueError("statistics must map names to (N, K) arrays")
        for key, a in self.statistics.items():
            if np.shape(a) != (N, K):
                raise ValueError(f"statistics[{key!r}] must have shape {(N, K)}, got {np.shape(a)}")
        if not self.Ts > 0:
            raise ValueError(f"Ts must be > 0, got {self.Ts!r}")

    @property
    def shape(self) -> tuple[int, int]:
        """``(N, K)``: runs and samples."""
        N, K = np.asarray(self.fd).shape
        return N, K


@runtime_checkable
class Scheme(Protocol):
    """A configured diagnosis scheme (see the module docstring): ``name``, ``description``,
    ``fit`` and ``run`` (a frozen dataclass's fields serve as the two attributes)."""

    @property
    def name(self) -> str:
        """Registry key and the name of its results."""
        ...

    @property
    def description(self) -> str:
        """One line for the tables."""
        ...

    def fit(self, training: SimRecord, loop: LoopConfig) -> Any:
        """The off-line model from a fault-free training record and the nominal loop."""
        ...

    def run(self, records: SimRecord, model: Any) -> SchemeResult:
        """The on-line diagnosis of ``records`` (``N`` runs) with ``model``."""
        ...


@runtime_checkable
class Family(Hashable, Protocol):
    """Schemes that share work: fitted together, and run together on the same records.

    A scheme names its family in its ``family`` attribute (a hashable, compared by value); a
    Monte Carlo fits each family once (:meth:`fit_many`) and calls :meth:`run_many` once per
    chunk of records, so that what the members have in common (a compiled on-line loop, an
    isolation pass, a training step) is computed once.
    """

    def fit_many(self, training: SimRecord, loop: LoopConfig, schemes: Sequence[Any]) -> list[Any]:
        """The model of every scheme of ``schemes`` (members of this family), in order."""
        ...

    def run_many(
        self,
        records: SimRecord,
        members: Sequence[tuple[Any, Any]],
        *,
        keep_from: int = 0,
        statistics: bool = False,
        tail_from: int | None = None,
    ) -> list[SchemeResult]:
        """One result per ``(scheme, model)`` of ``members``, in order.

        ``keep_from``: the first sample whose isolation is needed (results have ``fi_from <=
        keep_from`` and equal a whole-record run from there on); ``tail_from``: the first
        sample whose magnitudes and angles are needed (default ``keep_from``); ``statistics``:
        also return the open-loop statistics a ROC needs, when they cost extra work.
        """
        ...
