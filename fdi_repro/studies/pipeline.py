"""One composition of a study: simulate -> schemes (on-line, isolation) -> per-run metrics.

* :class:`Truth` is what a run's fault schedule says the correct diagnosis is: the one place
  where true labels, codes, relative changes and fault samples are made (:func:`run_truth`;
  :class:`Truths` holds one per run).
* :func:`run_schemes` runs schemes on records through their families (members of one
  :class:`~fdi_repro.schemes.base.Family` share their work: one call of ``run_many``); a scheme
  without a family runs alone.
* :func:`scheme_metrics` turns a :class:`~fdi_repro.schemes.base.SchemeResult` and the runs'
  truths into the per-run numbers of :func:`fdi_repro.studies.metrics.run_metrics`.
* :func:`diagnose_runs` is the three together (:func:`diagnose_records` the last two, for
  records simulated beforehand): the Monte Carlo (:func:`fdi_repro.studies.montecarlo.run_chunk`),
  the per-seed evidence of the comparison with the paper
  (:func:`fdi_repro.studies.results.seed_evidence`) and ``fdi-repro reproduce --scheme`` run
  every scheme this way.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import check_int, check_positive
from ..loop.scenarios import Scenario, fault_label
from ..loop.simulation import LoopConfig, SimRecord, simulate
from ..schemes.base import Scheme, SchemeResult
from . import metrics as M

__all__ = [
    "Truth",
    "Truths",
    "run_truth",
    "run_schemes",
    "scheme_metrics",
    "diagnose_runs",
    "diagnose_records",
    "Diagnosed",
]


@dataclass(frozen=True)
class Truth:
    """The correct diagnosis of one run, from its fault schedule.

    The truth is the schedule's state at the end of the run (the semantics of
    :meth:`fdi_repro.loop.scenarios.Scenario.truth`): ``"none"`` when no parameter differs from
    nominal then (no fault, or an intermittent fault that has ended), the label of the one that
    does when the scheme knows it, ``"unknown"`` when it does not or when several differ (a
    joint fault).  Faults on one parameter combine by their product; a drift counts with its
    final value.

    Attributes
    ----------
    changed : tuple of (str, float)
        The parameters that differ from nominal at the end of the run and their net factors,
        sorted by name (empty: none).
    fault_step : int
        First faulty sample of the schedule (``K``, the run's length, without a fault).
    scheduled : bool
        Whether the schedule has a fault at all (an ended intermittent fault included).
    drift_end_step : int or None
        First sample at or after the end (start + ramp) of the schedule's last drift, from
        which a drift's label is judged (:meth:`fdi_repro.loop.scenarios.Scenario.drift_end`);
        None without a drift.
    end_step : int or None
        First sample at which the schedule's earliest-ending intermittent fault no longer acts
        (its end), from which its alarm and label must clear; None without one.
    next_step : int or None
        First sample of the first fault that starts at or after :attr:`end_step` (the second
        fault of an intermittent scenario); None without one.
    """

    changed: tuple[tuple[str, float], ...]
    fault_step: int
    scheduled: bool
    drift_end_step: int | None = None
    end_step: int | None = None
    next_step: int | None = None

    @property
    def is_fault(self) -> bool:
        return self.scheduled

    @property
    def parameter(self) -> str | None:
        """The one parameter that differs at the end (None: none, or several)."""
        return self.changed[0][0] if len(self.changed) == 1 else None

    @property
    def sign(self) -> int:
        """+1 increase, -1 decrease of :attr:`parameter`; 0 when there is no single one."""
        return int(np.sign(self.changed[0][1] - 1.0)) if len(self.changed) == 1 else 0

    @property
    def delta(self) -> float:
        """True relative change ``Delta gamma = factor - 1`` of :attr:`parameter` (0 when
        nothing differs at the end, NaN when several parameters do)."""
        if not self.changed:
            return 0.0
        return self.changed[0][1] - 1.0 if len(self.changed) == 1 else float("nan")

    def label(self, names: Sequence[str]) -> str:
        """The correct label for a scheme whose templates are ``names``: ``"R+"``, ``"Kp-"``...,
        ``"none"``, or ``"unknown"`` (a parameter outside ``names``, or several at once)."""
        if not self.changed:
            return "none"
        p = self.parameter
        if p is None or p not in tuple(names):
            return "unknown"
        return fault_label(p, self.sign)

    @classmethod
    def of_fault(cls, parameter: str | None, factor: float, fault_step: int, K: int) -> Truth:
        """The truth of a run with ``parameter -> factor * parameter`` from sample
        ``fault_step`` (``parameter=None``: no fault, the fault step is ``K``)."""
        K = check_int(K, "K", minimum=1)
        if parameter is None:
            return cls((), K, False)
        factor = check_positive(factor, "factor")
        fault_step = check_int(fault_step, "fault_step", minimum=0)
        changed = () if factor == 1.0 else ((parameter, float(factor)),)
        return cls(changed, min(fault_step, K), True)

    def code(self, names: Sequence[str]) -> int:
        """``+-(j + 1)`` of the fault in ``names``; 0 without a single fault in ``names``."""
        names = tuple(names)
        p = self.parameter
        if p is None or p not in names or self.sign == 0:
            return 0
        return (names.index(p) + 1) * self.sign


def run_truth(config: LoopConfig, K: int, scenario: Scenario | None = None) -> Truth:
    """The truth of a run of ``config`` with ``K`` samples (see :class:`Truth`).

    The configuration's fault schedule is the scenario's (``Scenario.config`` builds it), so the
    truth is the scenario's own (:meth:`~fdi_repro.loop.scenarios.Scenario.truth`) without
    asking it; ``scenario`` is accepted for the callers that have one.
    """
    if not isinstance(config, LoopConfig):
        raise ValueError(f"config must be a LoopConfig, got {type(config).__name__}")
    K = check_int(K, "K", minimum=1)
    if not config.faults:
        return Truth((), K, False)
    net: dict[str, float] = {}
    for f in config.faults:
        if config.in_force(f, K - 1):
            net[f.parameter] = net.get(f.parameter, 1.0) * f.factor
    changed = tuple(sorted((p, m) for p, m in net.items() if m != 1.0))
    first = min(config.fault_step(f) for f in config.faults)
    drifts = [config.step(f.time + f.ramp) for f in config.faults if f.ramp > 0]
    ends = [k for f in config.faults if (k := config.end_step(f)) is not None]
    end = min(ends, default=None)
    nxt = (
        None
        if end is None
        else min((k for f in config.faults if (k := config.fault_step(f)) >= end), default=None)
    )
    return Truth(
        changed,
        min(first, K),
        True,
        drift_end_step=None if not drifts else min(max(drifts), K),
        end_step=end,
        next_step=nxt,
    )


@dataclass(frozen=True, eq=False)
class Truths:
    """The :class:`Truth` of each of ``N`` runs, as arrays.

    Attributes
    ----------
    runs : tuple of Truth
    """

    runs: tuple[Truth, ...]

    @classmethod
    def of_records(cls, records: SimRecord, scenarios: Sequence[Scenario] | None = None) -> Truths:
        """The truths of the runs of ``records`` (their configurations, and their scenarios
        when given)."""
        if not isinstance(records, SimRecord):
            raise ValueError(f"records must be a SimRecord, got {type(records).__name__}")
        K = records.y.shape[1]
        sc: Sequence[Scenario | None] = (
            [None] * records.n_runs if scenarios is None else list(scenarios)
        )
        if len(sc) != records.n_runs:
            raise ValueError(f"scenarios must have one entry per run ({records.n_runs})")
        return cls(tuple(run_truth(c, K, s) for c, s in zip(records.configs, sc)))

    def __len__(self) -> int:
        return len(self.runs)

    @property
    def fault_step(self) -> np.ndarray:
        """(N,) int64."""
        return np.array([t.fault_step for t in self.runs], dtype=np.int64)

    @property
    def delta(self) -> np.ndarray:
        """(N,) float."""
        return np.array([t.delta for t in self.runs], dtype=float)

    def _steps(self, name: str) -> np.ndarray:
        return np.array(
            [-1 if (k := getattr(t, name)) is None else k for t in self.runs], dtype=np.int64
        )

    @property
    def drift_end_step(self) -> np.ndarray:
        """(N,) int64 of :attr:`Truth.drift_end_step`, -1 for None."""
        return self._steps("drift_end_step")

    @property
    def end_step(self) -> np.ndarray:
        """(N,) int64 of :attr:`Truth.end_step`, -1 for None."""
        return self._steps("end_step")

    @property
    def next_step(self) -> np.ndarray:
        """(N,) int64 of :attr:`Truth.next_step`, -1 for None."""
        return self._steps("next_step")

    def labels(self, names: Sequence[str]) -> np.ndarray:
        """(N,) object array of :meth:`Truth.label`."""
        return np.array([t.label(names) for t in self.runs], dtype=object)

    def codes(self, names: Sequence[str]) -> np.ndarray:
        """(N,) int64 of :meth:`Truth.code`."""
        return np.array([t.code(names) for t in self.runs], dtype=np.int64)


def run_schemes(
    records: SimRecord,
    schemes: Sequence[Scheme],
    models: Mapping[str, Any],
    *,
    keep_from: int = 0,
    statistics: bool = False,
    tail_from: int | None = None,
) -> dict[str, SchemeResult]:
    """Every scheme's result on ``records``, by name; members of a family run together.

    Parameters
    ----------
    records : SimRecord
    schemes : sequence of Scheme
    models : mapping of str to model
        Each scheme's fitted model, by name.
    keep_from : int
        First sample whose isolation is needed (a family may skip the samples before it).
    statistics : bool
        Ask the families for the open-loop statistics of a ROC.
    tail_from : int, optional
        First sample whose magnitudes and angles are needed (default ``keep_from``).
    """
    groups: dict[Any, list[Scheme]] = {}
    for s in schemes:
        if s.name not in models:
            raise ValueError(f"models: no model for scheme {s.name!r}")
        fam = getattr(s, "family", None)
        groups.setdefault(("alone", s.name) if fam is None else fam, []).append(s)
    out: dict[str, SchemeResult] = {}
    for fam, members in groups.items():
        if isinstance(fam, tuple) and fam[:1] == ("alone",):
            results = [members[0].run(records, models[members[0].name])]
        else:
            results = fam.run_many(
                records,
                [(s, models[s.name]) for s in members],
                keep_from=keep_from,
                statistics=statistics,
                tail_from=tail_from,
            )
        K = records.y.shape[1]
        need = K - (keep_from if tail_from is None else tail_from)
        for s, r in zip(members, results):
            if not isinstance(r, SchemeResult):
                raise ValueError(
                    f"scheme {s.name!r} returned a {type(r).__name__}, not a SchemeResult"
                )
            if r.shape != records.y.shape or r.fi_from > keep_from or r.magnitude.shape[1] < need:
                raise ValueError(
                    f"scheme {s.name!r}: a result of shape {r.shape} from sample {r.fi_from} "
                    f"(magnitudes of the last {r.magnitude.shape[1]}), expected "
                    f"{records.y.shape} from sample <= {keep_from} (the last {need})"
                )
            out[s.name] = r
    return {s.name: out[s.name] for s in schemes}


def scheme_metrics(
    result: SchemeResult,
    truths: Truths,
    arm: int,
    *,
    horizons: Sequence[float] = (1.0, 30.0, 120.0),
    tail_s: float = 30.0,
    isolates: bool = True,
    from_step: int | None = None,
) -> dict[str, np.ndarray]:
    """The per-run numbers (:func:`fdi_repro.studies.metrics.run_metrics`) of a result.

    Parameters
    ----------
    result : SchemeResult
    truths : Truths
        One per run of ``result``.
    arm : int
        First monitored sample (false alarms count from it).
    horizons : sequence of float
        Times after the detection [s] at which the isolation is read.
    tail_s : float
        Averaging time of the final magnitudes and angles [s].
    isolates : bool
        False for a detection-only scheme (labels "none"/"undetected"/"censored" only).
    from_step : int, optional
        First sample of the isolation read (default ``result.fi_from``; later samples only).
    """
    if not isinstance(result, SchemeResult):
        raise ValueError(f"result must be a SchemeResult, got {type(result).__name__}")
    if not isinstance(truths, Truths) or len(truths) != result.shape[0]:
        raise ValueError(f"truths must be Truths of the {result.shape[0]} runs of result")
    Ts = result.Ts
    N, K = result.shape
    ntail = max(1, int(round(check_positive(tail_s, "tail_s") / Ts)))
    names = tuple(result.names)
    k0 = result.fi_from if from_step is None else max(int(from_step), result.fi_from)
    off = k0 - result.fi_from
    kw: dict[str, Any] = {}
    if isolates:
        kw["fi"] = np.asarray(result.fi)[:, off:]
        kw["fi_from"] = k0
        if result.fm is not None and result.an is not None:
            kw["fm_tail"] = result.fm[:, -ntail:]
            kw["an_tail"] = result.an[:, -ntail:]
        else:
            kw["magnitude_tail"] = np.asarray(result.magnitude)[:, -ntail:]
    return M.run_metrics(
        result.onset,
        result.fd,
        truths.fault_step,
        arm,
        Ts,
        names,
        truths.codes(names),
        truths.delta,
        horizons=horizons,
        drift_end_step=truths.drift_end_step,
        end_step=truths.end_step,
        next_step=truths.next_step,
        **kw,
    )


@dataclass(frozen=True, eq=False)
class Diagnosed:
    """What :func:`diagnose_runs` returns.

    Attributes
    ----------
    records : SimRecord
        The simulated runs.
    truths : Truths
    metrics : dict
        ``scheme name -> column -> (N,) array`` (:func:`scheme_metrics`).
    results : dict
        ``scheme name -> SchemeResult``.
    """

    records: SimRecord
    truths: Truths
    metrics: dict[str, dict[str, np.ndarray]]
    results: dict[str, SchemeResult]


def diagnose_records(
    records: SimRecord,
    truths: Truths,
    schemes: Sequence[Scheme],
    models: Mapping[str, Any],
    arm: int,
    *,
    keep_from: int | None = None,
    statistics: bool = False,
    horizons: Sequence[float] = (1.0, 30.0, 120.0),
    tail_s: float = 30.0,
) -> Diagnosed:
    """Diagnose simulated ``records`` (with their ``truths``) by every scheme: the second half
    of :func:`diagnose_runs`, for a study that fits a model on the records themselves."""
    if not isinstance(truths, Truths) or len(truths) != records.n_runs:
        raise ValueError(f"truths must be Truths of the {records.n_runs} runs of records")
    K = records.y.shape[1]
    ntail = max(1, int(round(check_positive(tail_s, "tail_s") / records.Ts)))
    if keep_from is None:
        keep_from = min(int(truths.fault_step.min()), K - ntail)
    results = run_schemes(
        records,
        schemes,
        models,
        keep_from=keep_from,
        statistics=statistics,
        tail_from=max(keep_from, K - ntail),
    )
    metrics = {
        s.name: scheme_metrics(
            results[s.name],
            truths,
            arm,
            horizons=horizons,
            tail_s=tail_s,
            isolates=getattr(s, "isolates", True),
            from_step=keep_from,
        )
        for s in schemes
    }
    return Diagnosed(records, truths, metrics, results)


def diagnose_runs(
    configs: Sequence[LoopConfig],
    seeds: Sequence[int],
    schemes: Sequence[Scheme],
    models: Mapping[str, Any],
    arm: int,
    *,
    scenarios: Sequence[Scenario] | None = None,
    keep_from: int | None = None,
    statistics: bool = False,
    horizons: Sequence[float] = (1.0, 30.0, 120.0),
    tail_s: float = 30.0,
) -> Diagnosed:
    """Simulate one run per ``(config, seed)`` and diagnose every run by every scheme.

    Parameters
    ----------
    configs, seeds : sequences of equal length
        Loop configuration (a fault schedule) and noise seed of each run.
    schemes : sequence of Scheme
    models : mapping of str to model
    arm : int
        First monitored sample.
    scenarios : sequence of Scenario, optional
        The scenario of each run (its truth).
    keep_from : int, optional
        First sample whose isolation is read (default: the earliest fault, or the final tail).
    statistics : bool
        Also ask for the ROC statistics.
    horizons, tail_s
        See :func:`scheme_metrics`.

    Returns
    -------
    Diagnosed
    """
    configs, seeds = list(configs), list(seeds)
    if len(configs) != len(seeds):
        raise ValueError(
            f"configs and seeds have mismatched lengths {len(configs)} and {len(seeds)}"
        )
    records = simulate(configs, seeds)
    return diagnose_records(
        records,
        Truths.of_records(records, scenarios),
        schemes,
        models,
        arm,
        keep_from=keep_from,
        statistics=statistics,
        horizons=horizons,
        tail_s=tail_s,
    )
