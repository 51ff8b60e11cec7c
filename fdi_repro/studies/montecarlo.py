"""Monte Carlo evaluation of the diagnosis schemes, beyond the paper's two single runs.

The paper shows one run per fault.  Here every *scenario* (:mod:`fdi_repro.loop.scenarios`: a
fault, parameter and factor, or no fault) is simulated ``N`` times with independent noise, and
every run is diagnosed by several schemes of the registry (:mod:`fdi_repro.schemes.registry`:
the paper's scheme, its variants, and any registered scheme) on the **same** records, so that
the comparisons are paired.  This module holds the plan (everything off-line, computed once:
one fitted model per scheme), the chunk runner and the per-run result table;
:mod:`fdi_repro.studies.summary` summarises it with intervals and writes it,
:mod:`fdi_repro.figures.montecarlo` draws it.

Seeds and reproducibility
-------------------------
Run ``i`` of *every* scenario uses the seed :func:`~fdi_repro.loop.scenarios.run_seed` ``(seed, i)``
(common random numbers): its dither and sensor noise, hence its first 840 s, are identical
across scenarios, and every scheme sees exactly the same record.  Results depend only on
``(seed, i)``, never on the number of workers, threads or the chunking.

Sharing
-------
A chunk is simulated once and diagnosed by every scheme through
:func:`fdi_repro.studies.pipeline.diagnose_runs`: the members of one family
(:class:`fdi_repro.schemes.base.Family`) run together, once per chunk.  The paper's family
(:class:`fdi_repro.schemes.paper.scheme.PaperFamily`) runs one compiled on-line loop per
estimator with one stacked row per detector that feeds back; the variants that never feed the
detection back share the open-loop row (no alarm at all), and the settled arming reads its
arming samples off it; isolation does not feed back, so it is computed afterwards from the
fault on, once per row, rule and influence matrix.  For the ``paper`` variant the per-run
numbers equal those of :func:`fdi_repro.studies.experiments.run_experiments` +
:func:`fdi_repro.studies.experiments.summarize` (tested).

ROC from first crossings
------------------------
The detection feeds back into the RLS forgetting (a detection switches the memory horizon), so
``cd`` after the first onset depends on the threshold.  Before the first onset, however, the
loop does not depend on the threshold at all.  Hence for any threshold ``h`` the *first*
crossing of ``h`` is read off the ``cd`` trace of the open-loop row.  The schemes return these
traces (:attr:`fdi_repro.schemes.base.SchemeResult.statistics`), and the ROC uses

* false-alarm probability: fraction of fault-free runs whose open-loop ``cd`` exceeds ``h``
  anywhere after start-up (40 s to the end);
* detection probability: fraction of fault runs whose open-loop ``cd`` exceeds ``h`` within
  ``roc_window`` seconds (default 120 s) from the fault, crossings before the fault ignored
  (the detector as if armed at the fault).

Because almost every false alarm of the VFF scheme happens right after start-up, a second,
*matched-window* false-alarm probability is also given: fault-free runs crossing ``h`` in the
same clock window ``[fault time, fault time + roc_window)`` (steady-state discrimination).  The
ROC also gives every detector's detection probability at a *common* false-alarm probability
(:mod:`fdi_repro.studies.summary`), the fair comparison of statistics whose limits are not equally
conservative.  ``T2 or Q`` is the statistic ``max(cd / T2_limit, Q / Q_limit)``.

Caveats
-------
* ``constant-forgetting`` starts the RLS from ``theta = 0`` with the long memory, so its
  nominal training samples (40–840 s) still carry a slow convergence transient: its nominal
  model is wider than the paper's and the comparison mixes the forgetting law with the
  start-up.  ``no-feedback`` is the clean test of the post-fault law.
* ``label_end`` is the isolation signal at the last sample, which is "none" when the alarm
  has ended; ``label_majority`` (most frequent non-zero isolation from the detection on) is the
  summary of what the isolation said while the alarm was on.
* A label read at a horizon after the detection that falls past the end of the run is
  ``"censored"`` (:data:`fdi_repro.studies.metrics.CENSORED`): not observed, neither correct
  nor missed.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import pickle
import signal
import tempfile
import threading
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Protocol, cast

import numpy as np
from numpy.typing import ArrayLike

from .._validate import check_int, check_positive
from ..isolate.influence_matrix import InfluenceMatrix
from ..loop.scenarios import (
    DEFAULT_SCENARIOS,
    FAULT_TIME,
    Scenario,
    ScenarioSpec,
    check_scenarios,
    parse_scenario,
    run_seed,
)
from ..loop.simulation import LoopConfig, simulate
from ..schemes.base import Scheme
from ..schemes.paper.config import DiagnosisConfig
from ..schemes.paper.models import PaperBase, PaperModel
from ..schemes.paper.nominal import NominalModel
from ..schemes.paper.scheme import PaperFamily, PaperScheme
from ..schemes.registry import resolve
from ..schemes.signalpca import SignalPCADetector
from ..schemes.structured import StructuredModel
from ..schemes.variants import DEFAULT_VARIANTS
from . import metrics as M
from .experiments import DEFAULT_SEED, Setup, setup
from .pipeline import diagnose_runs

__all__ = [
    "MonteCarloPlan",
    "build_plan",
    "fit_models",
    "run_chunk",
    "MonteCarloResult",
    "run_montecarlo",
    "COLUMNS",
    "ROC_PARTS",
    # re-exported for convenience: the scenario and scheme vocabularies
    "parse_scenario",
    "DEFAULT_SCENARIOS",
    "run_seed",
    "DEFAULT_VARIANTS",
]

#: The three scores of a run for each ROC statistic.
ROC_PARTS = ("nominal_region", "after_fault", "fault_window")

#: Columns of the per-run table (one row per run x scheme), in CSV order.
COLUMNS = (
    ("scenario", "parameter", "factor", "true_delta", "true_label", "run", "seed", "variant")
    + M.RUN_METRICS
    + ("score_nominal_region", "score_after_fault")
)


# --------------------------------------------------------------------------- plan
@dataclass(frozen=True, eq=False)
class MonteCarloPlan:
    """Everything off-line, computed once and sent to every worker.

    Attributes
    ----------
    setup : Setup
        The paper's set-up (nominal model, influence study, central matrix): the shared part
        of the paper's family of schemes.
    scenarios : tuple of Scenario
    variants : tuple of Scheme
        The schemes compared (registry names resolved, :func:`fdi_repro.schemes.registry.resolve`).
    models : mapping of str to model
        Each scheme's fitted model, by name (:func:`fit_models`).
    base : PaperBase
        The paper's family's shared part, from ``setup``.
    roc : bool
        Whether the schemes are asked for their ROC statistics (the open-loop row).
    roc_window : float
        Detection window of the ROC [s].
    fault_time : float
        Fault time of the scenarios [s].
    horizons : tuple of float
        Confusion-matrix horizons after detection [s] (the end of the run is added).
    tail : float
        Averaging time of the final magnitude and angles [s].
    mismatched : mapping of model condition to mapping of str to model
        The schemes' models fitted on the loop of each scenario ``model`` condition
        (:attr:`fdi_repro.loop.conditions.Conditions.model`: signatures learned on a model off
        from the true loop, the training record the true loop's), by condition, then scheme
        name.  A scheme missing from a condition's mapping cannot be built on that model (the
        paper's influence study needs a steady state inside the actuator range) and has no
        rows for its scenarios.
    """

    setup: Setup
    scenarios: tuple[Scenario, ...]
    variants: tuple[Scheme, ...]
    models: Mapping[str, Any]
    base: PaperBase
    roc: bool = True
    roc_window: float = 120.0
    fault_time: float = FAULT_TIME
    horizons: tuple[float, ...] = (1.0, 30.0, 120.0)
    tail: float = 30.0
    mismatched: Mapping[tuple[tuple[str, float], ...], Mapping[str, Any]] = field(
        default_factory=dict
    )

    def models_for(self, scenario: Scenario) -> Mapping[str, Any]:
        """The models that diagnose ``scenario``'s runs: :attr:`models`, or those fitted on its
        ``model`` condition (:attr:`mismatched`)."""
        key = scenario.conditions.model
        return self.mismatched[key] if key else self.models

    @property
    def loop(self) -> LoopConfig:
        return self.setup.loop.nominal()

    @property
    def Ts(self) -> float:
        return self.loop.Ts

    @property
    def K(self) -> int:
        return self.loop.n_samples

    @property
    def arm(self) -> int:
        return self.setup.diagnosis.arm_step(self.Ts)

    @property
    def fault_step(self) -> int:
        return int(math.ceil(self.fault_time / self.Ts - 1e-9))

    @property
    def ntail(self) -> int:
        return max(1, int(round(self.tail / self.Ts)))

    @property
    def keep_from(self) -> int:
        """First sample of ``theta`` kept for isolation (the earliest fault onset of the
        scenarios, the fault time, or the final tail)."""
        onsets = [s.onset_step(self.loop, self.fault_time) for s in self.scenarios]
        return min([self.fault_step, self.K - self.ntail] + onsets)

    @property
    def names(self) -> tuple[str, ...]:
        """The influence vectors of the paper's set-up (the true codes of the table)."""
        return self.setup.imx.names

    @property
    def variant_names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.variants)

    def _paper_models(self) -> dict[str, PaperModel]:
        return {n: m for n, m in self.models.items() if isinstance(m, PaperModel)}

    @property
    def limits(self) -> dict[str, float]:
        """T² limit of each scheme of the paper's family that runs its VFF estimator."""
        return {
            n: float(m.limit)
            for n, m in self._paper_models().items()
            if m.estimator is self.base.estimator
        }

    @property
    def q_limit(self) -> float:
        """Limit of the Q statistic of the window mean
        (:func:`fdi_repro.detect.limits.q_limit_window`)."""
        return float(self.base.estimator.q_limit)

    @property
    def imx(self) -> Mapping[str, InfluenceMatrix]:
        """Influence matrices by kind (``"central"``, ``"secant"``), ``theta_nom`` of the
        paper's nominal model."""
        return self.base.influence

    def _other_estimator(self) -> PaperModel | None:
        return next(
            (m for m in self._paper_models().values() if m.estimator is not self.base.estimator),
            None,
        )

    @property
    def constant(self) -> NominalModel | None:
        """Nominal model of the constant-forgetting estimator, if a scheme runs one."""
        m = self._other_estimator()
        return None if m is None else m.nominal

    @property
    def constant_cfg(self) -> DiagnosisConfig | None:
        m = self._other_estimator()
        return None if m is None else m.config

    @property
    def signal(self) -> SignalPCADetector | None:
        """The signal-PCA detector, if a scheme runs one."""
        return next((m for m in self.models.values() if isinstance(m, SignalPCADetector)), None)

    @property
    def structured(self) -> StructuredModel | None:
        """The first structured scheme's model, if one is compared."""
        return next((m for m in self.models.values() if isinstance(m, StructuredModel)), None)

    def describe(self) -> dict[str, Any]:
        """JSON-able description of the off-line part."""
        nom = self.setup.nominal
        d: dict[str, Any] = {
            "eigenvalues": nom.pca.eigenvalues.tolist(),
            "n_components": nom.pca.n_components,
            "n_training_samples": int(nom.samples.shape[0]),
            "t2_limits": self.limits,
            "q_limit": self.q_limit,
            "influence_names": list(self.names),
            "omega_central": self.imx["central"].Omega.tolist(),
            "omega_secant_1.5": self.imx["secant"].Omega.tolist(),
            "angle_R_Kp_deg": self.setup.imx.angle_between(*self.names[:2])
            if len(self.names) >= 2
            else None,
            "arm_s": self.arm * self.Ts,
            "fault_time_s": self.fault_time,
            "duration_s": self.K * self.Ts,
            "Ts": self.Ts,
            "roc_window_s": self.roc_window,
            "horizons_s": list(self.horizons),
            "tail_s": self.tail,
            "schemes": {v.name: v.description for v in self.variants},
        }
        cf = self._other_estimator()
        if cf is not None:
            lam = cf.config.forgetting
            d["constant_forgetting"] = {
                "lambda": float(lam) if isinstance(lam, float) else None,
                "eigenvalues": cf.nominal.pca.eigenvalues.tolist(),
                "limit": float(cf.nominal.limit),
            }
        sig = self.signal
        if sig is not None:
            d["signal_pca"] = {
                "lags": sig.lags,
                "n_features": sig.pca.n_features,
                "n_components": sig.pca.n_components,
                "eigenvalues": sig.pca.eigenvalues.tolist(),
                "limit": float(sig.limit),
            }
        return d


def fit_models(
    schemes: Iterable[Scheme], training, loop: LoopConfig, base: PaperBase | None = None
) -> dict[str, Any]:
    """Each scheme's model, by name: one ``fit_many`` per family (the paper's family from
    ``base`` when given), a scheme without a family by its own ``fit``."""
    schemes = list(schemes)
    groups: dict[Any, list[Scheme]] = {}
    for s in schemes:
        fam = getattr(s, "family", None)
        groups.setdefault(("alone", s.name) if fam is None else fam, []).append(s)
    models: dict[str, Any] = {}
    for fam, members in groups.items():
        if isinstance(fam, tuple) and fam[:1] == ("alone",):
            fitted = [members[0].fit(training, loop)]
        elif isinstance(fam, PaperFamily) and base is not None:
            fitted = fam.fit_many(training, loop, cast("list[PaperScheme]", members), base=base)
        else:
            fitted = fam.fit_many(training, loop, members)
        models.update({s.name: m for s, m in zip(members, fitted)})
    return {s.name: models[s.name] for s in schemes}


def _fit_mismatched(
    schemes: Sequence[Scheme], training, loop: LoopConfig, s: Setup, approx: LoopConfig
) -> dict[str, Any]:
    """The schemes' models fitted on the approximate loop ``approx`` (the training record the
    true loop's), one family at a time; a family that cannot be built on ``approx`` (its
    off-line study simulates a perturbed loop outside the actuator range, say) is left out."""
    groups: dict[Any, list[Scheme]] = {}
    for v in schemes:
        fam = getattr(v, "family", None)
        groups.setdefault(("alone", v.name) if fam is None else fam, []).append(v)
    models: dict[str, Any] = {}
    for fam, members in groups.items():
        try:
            if isinstance(fam, PaperFamily):
                sm = setup(
                    loop=approx,
                    diagnosis=s.diagnosis,
                    parameters=tuple(s.imx.names),
                    influence=s.influence_spec,
                    nominal_record=training,
                    theta_nom=s.theta_nom,
                )
                sec = sm.influence.secant["1.5"]
                base = PaperBase.create(
                    sm.diagnosis,
                    sm.nominal,
                    sm.imx,
                    InfluenceMatrix(sec.Omega, sec.names),
                    training,
                )
                models.update(fit_models(members, training, approx, base))
            else:
                models.update(fit_models(members, training, approx))
        except ValueError:
            continue
    return {v.name: models[v.name] for v in schemes if v.name in models}


def build_plan(
    scenarios: str | Scenario | Iterable[ScenarioSpec] = DEFAULT_SCENARIOS,
    variants: str | Scheme | Iterable[str | Scheme] = DEFAULT_VARIANTS,
    s: Setup | None = None,
    roc: bool = True,
    roc_window: float = 120.0,
    fault_time: float = FAULT_TIME,
) -> MonteCarloPlan:
    """Build the off-line part once: the paper's set-up and one fitted model per scheme.

    Parameters
    ----------
    scenarios : sequence of scenario specs
        Scenario specs (:func:`fdi_repro.loop.scenarios.parse_scenario`), or one name.
    variants : sequence of str or Scheme
        Registry names (:func:`fdi_repro.schemes.registry.names`) or scheme objects.
    s : Setup, optional
        The paper's set-up (default :func:`fdi_repro.studies.experiments.setup` ``()``): the
        shared part of the paper's family (its configuration for the members without one).
    roc : bool
        Also ask the schemes for their ROC statistics (the open-loop row).
    roc_window : float
        Detection window of the ROC [s].
    fault_time : float
        Fault time of every fault scenario [s] (the paper: 840 s).
    """
    scen = check_scenarios(scenarios)
    var = resolve(variants, "variants")
    if not isinstance(roc, (bool, np.bool_)):
        raise ValueError(f"roc must be a bool, got {roc!r}")
    roc_window = check_positive(roc_window, "roc_window")
    fault_time = check_positive(fault_time, "fault_time")
    s = setup() if s is None else s
    if not isinstance(s, Setup):
        raise ValueError(f"s must be a Setup, got {type(s).__name__}")
    cfg = s.diagnosis
    if cfg.training != "separate":
        raise ValueError(
            "s: the Monte Carlo needs a nominal model trained on a separate run "
            f"(diagnosis.training = 'separate'), got {cfg.training!r}"
        )
    loop = s.loop.nominal()
    if fault_time >= loop.duration:
        raise ValueError(
            f"fault_time must be inside the run (< {loop.duration:g} s), got {fault_time:g}"
        )
    for sc in scen:  # every scenario's loop checked now, before any run
        if sc.config(loop, fault_time).duration != loop.duration:
            raise ValueError(
                f"scenarios: {sc.name!r}: a Monte Carlo runs every scenario for the set-up's "
                f"{loop.duration:g} s (give the set-up's loop that duration instead)"
            )
    approx = {}
    for sc in scen:  # the models of the scenarios' model conditions, checked now
        if sc.conditions.model and sc.conditions.model not in approx:
            try:
                approx[sc.conditions.model] = sc.conditions.model_loop(loop)
            except ValueError as exc:
                raise ValueError(f"scenarios: {sc.name!r}: {exc}") from None
    training = simulate(loop, [cfg.training_seed])
    sec = s.influence.secant["1.5"]
    base = PaperBase.create(cfg, s.nominal, s.imx, InfluenceMatrix(sec.Omega, sec.names), training)
    mismatched = {k: _fit_mismatched(var, training, loop, s, a) for k, a in approx.items()}
    return MonteCarloPlan(
        setup=s,
        scenarios=scen,
        variants=var,
        models=fit_models(var, training, loop, base),
        base=base,
        roc=bool(roc),
        roc_window=roc_window,
        fault_time=fault_time,
        mismatched=mismatched,
    )


# --------------------------------------------------------------------------- one chunk
def _scores(
    x: np.ndarray, arm: int, kf: np.ndarray, window: int, fault_step: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ROC scores: max over [arm, kf) (nominal region), over [kf, kf + window) (after the
    fault; -inf for fault-free runs), and over [fault_step, fault_step + window) for every run
    (the same clock window in fault-free runs: the matched-window ROC)."""
    return (
        M.interval_max(x, arm, kf),
        M.interval_max(x, kf, kf + window),
        M.interval_max(x, fault_step, fault_step + window),
    )


def run_chunk(
    plan: MonteCarloPlan, scenario_index: ArrayLike, run_index: ArrayLike, seed: int
) -> dict[str, Any]:
    """Simulate and diagnose one chunk of runs by every scheme of ``plan``.

    Parameters
    ----------
    plan : MonteCarloPlan
    scenario_index, run_index : array_like of int, shape (n,)
        Scenario (index into ``plan.scenarios``) and run number of each run.
    seed : int
        Base seed: run ``i`` uses :func:`~fdi_repro.loop.scenarios.run_seed` ``(seed, i)``.

    Returns
    -------
    dict
        ``seed`` (n,), ``truth`` {``true_label``, ``true_delta``: (n,)}, ``variants``
        {scheme: {column: (n,) array}}, ``roc`` {statistic: (nominal-region, after-fault,
        fault-window scores)} and ``roc_limits`` {statistic: operating limit}.
    """
    si = np.asarray(scenario_index, dtype=np.int64)
    ri = np.asarray(run_index, dtype=np.int64)
    scen = [plan.scenarios[i] for i in si]
    keys = {sc.conditions.model for sc in scen}
    if len(keys) != 1:
        raise ValueError("scenario_index: a chunk's scenarios must share their model condition")
    mismatch = bool(next(iter(keys)))
    models = plan.models_for(scen[0])
    variants = tuple(v for v in plan.variants if v.name in models)
    seeds = [run_seed(seed, int(i)) for i in ri]
    dg = diagnose_runs(
        [sc.config(plan.loop, plan.fault_time) for sc in scen],
        seeds,
        variants,
        models,
        plan.arm,
        scenarios=scen,
        keep_from=plan.keep_from,
        statistics=plan.roc and not mismatch,  # the ROC is the true model's
        horizons=plan.horizons,
        tail_s=plan.tail,
    )
    n, K = len(scen), plan.K
    truths, results = dg.truths, dg.results
    kf = truths.fault_step
    W = int(round(plan.roc_window / plan.Ts))
    out: dict[str, Any] = {
        "seed": np.asarray(seeds, dtype=np.int64),
        "truth": {"true_label": truths.labels(plan.names), "true_delta": truths.delta},
        "variants": dg.metrics,
        "roc": {},
        "roc_limits": {},
    }
    for r in results.values():
        for name, trace in r.statistics.items():
            if name not in out["roc"]:
                out["roc"][name] = _scores(trace, plan.arm, kf, W, plan.fault_step)
                out["roc_limits"][name] = r.statistic_limits.get(name)
    del results, dg
    # ---- score columns of each scheme (its own statistic's ROC scores)
    nan = (np.full(n, np.nan),) * 3
    for v in variants:
        c = out["variants"][v.name]
        pre, post, _ = out["roc"].get(getattr(v, "statistic", None), nan)
        c["score_nominal_region"] = pre
        c["score_after_fault"] = np.where(kf < K, post, np.nan)
    return out


def _factor(sc: Scenario) -> float:
    """The factor of a single-fault scenario; 1 without a fault, NaN for several."""
    return sc.single.factor if sc.single else (1.0 if not sc.is_fault else math.nan)


# --------------------------------------------------------------------------- orchestration
_WORKER_PLAN: MonteCarloPlan | None = None


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored in the block (in the main thread; elsewhere nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _init_worker(plan_file: str, threads: int) -> None:
    global _WORKER_PLAN
    with open(plan_file, "rb") as fh:
        _WORKER_PLAN = pickle.load(fh)
    import numba

    numba.set_num_threads(threads)  # the processes share the cores; the kernels need not


def _dump_plan(plan: MonteCarloPlan, directory: str) -> str:
    path = os.path.join(directory, "plan.pickle")
    with open(path, "wb") as fh:
        pickle.dump(plan, fh, protocol=pickle.HIGHEST_PROTOCOL)
    return path


def _chunk_task(task: tuple[np.ndarray, np.ndarray, int]) -> dict[str, Any]:
    si, ri, seed = task
    if _WORKER_PLAN is None:
        raise RuntimeError("the Monte Carlo worker has no plan (its initializer did not run)")
    return run_chunk(_WORKER_PLAN, si, ri, seed)


@dataclass(eq=False)
class MonteCarloResult:
    """Per-run results of :func:`run_montecarlo`.

    Attributes
    ----------
    plan : MonteCarloPlan
    n_runs : int
        Runs per scenario.
    seed : int
    table : dict of str -> ndarray
        One entry per run x scheme (columns :data:`COLUMNS` plus ``magnitude_<name>`` and
        ``angle_<name>`` per influence vector, NaN for a scheme without them), ordered by
        scheme, scenario, run.
    roc : dict of str -> dict of str -> ndarray
        ``method -> {"nominal_region", "after_fault", "fault_window"}`` scores, each (S*N,),
        ordered by scenario and run; ``roc_scenario`` gives each entry's scenario name.
    roc_scenario : ndarray of str
    elapsed_s : float
    workers : int
    chunk_size : int
    roc_limits : dict of str -> float
        The operating limit of each ROC statistic (its detector's threshold).

    Notes
    -----
    The table is a dict of equal-length numpy columns rather than a ``pandas.DataFrame``: it is
    written once by the runner, read by boolean masks (:meth:`rows`) and by a handful of group
    summaries in :mod:`fdi_repro.studies.summary`, and written as CSV by ~15 lines of the standard
    library.  pandas would be a new runtime dependency (nothing else in the stack pulls it in)
    for that.  ``pandas.DataFrame(result.table)`` gives a data frame when a reader wants one.
    """

    plan: MonteCarloPlan
    n_runs: int
    seed: int
    table: dict[str, np.ndarray]
    roc: dict[str, dict[str, np.ndarray]]
    roc_scenario: np.ndarray
    elapsed_s: float
    workers: int
    chunk_size: int
    roc_limits: dict[str, float] = field(default_factory=dict)

    def rows(self, variant: str | None = None, scenario: str | None = None) -> np.ndarray:
        """Boolean mask of the table rows of a variant and/or scenario."""
        m = np.ones(len(self.table["variant"]), dtype=bool)
        if variant is not None:
            m &= self.table["variant"] == variant
        if scenario is not None:
            m &= self.table["scenario"] == scenario
        return m

    def column(
        self, name: str, variant: str | None = None, scenario: str | None = None
    ) -> np.ndarray:
        """Values of column ``name`` for the selected rows."""
        if name not in self.table:
            raise ValueError(f"name must be a column of the table, got {name!r}")
        return self.table[name][self.rows(variant, scenario)]


class _Bar(Protocol):
    def update(self, n: int) -> object: ...

    def close(self) -> None: ...


def _progress(total: int, enabled: bool) -> _Bar:
    """A tqdm bar over runs (renders in terminals and notebooks), or a no-op."""
    if not enabled:

        class _Null:
            def update(self, n: int) -> None:
                pass

            def close(self) -> None:
                pass

        return _Null()
    from tqdm.auto import tqdm

    return tqdm(total=total, unit="run", desc="montecarlo", smoothing=0.1)


def run_montecarlo(
    n_runs: int,
    scenarios: str | Scenario | Iterable[ScenarioSpec] = DEFAULT_SCENARIOS,
    variants: str | Scheme | Iterable[str | Scheme] = DEFAULT_VARIANTS,
    seed: int = DEFAULT_SEED,
    workers: int = 1,
    chunk_size: int = 250,
    plan: MonteCarloPlan | None = None,
    progress: bool = False,
    roc: bool = True,
    roc_window: float = 120.0,
) -> MonteCarloResult:
    """Monte Carlo evaluation: ``n_runs`` runs of every scenario, diagnosed by every scheme.

    Parameters
    ----------
    n_runs : int >= 1
        Runs per scenario.
    scenarios : sequence
        Scenario specs (default :data:`~fdi_repro.loop.scenarios.DEFAULT_SCENARIOS`); ignored when
        ``plan`` is given.
    variants : sequence of str or Scheme
        Registry names or schemes (default
        :data:`~fdi_repro.schemes.variants.DEFAULT_VARIANTS`); ignored when ``plan`` is given.
    seed : int >= 0
        Base seed (:func:`~fdi_repro.loop.scenarios.run_seed`).
    workers : int >= 1
        Processes (``spawn``); chunks are the tasks, so results do not depend on it.  The
        compiled kernels already use every core (numba threads); more processes also run the
        Python-level parts (metrics, the structured scheme's decisions) in parallel: on 2
        cores, 15 000 runs took 36 s with 2 workers and 44 s with 1, at twice the memory.
    chunk_size : int >= 1
        Runs per chunk: the memory of one chunk (~1 MB a run) bounds the peak; only the
        per-run numbers are kept between chunks.
    plan : MonteCarloPlan, optional
        Precomputed off-line part (:func:`build_plan`).
    progress : bool
        Show a progress bar with an ETA (tqdm).
    roc, roc_window
        See :func:`build_plan`.

    Returns
    -------
    MonteCarloResult
    """
    n_runs = check_int(n_runs, "runs", minimum=1)
    workers = check_int(workers, "workers", minimum=1)
    chunk_size = check_int(chunk_size, "chunk_size", minimum=1)
    seed = check_int(seed, "seed", minimum=0)
    if plan is None:
        plan = build_plan(scenarios, variants, roc=roc, roc_window=roc_window)
    elif not isinstance(plan, MonteCarloPlan):
        raise ValueError(f"plan must be a MonteCarloPlan, got {type(plan).__name__}")
    S = len(plan.scenarios)
    si_all = np.repeat(np.arange(S), n_runs)
    ri_all = np.tile(np.arange(n_runs), S)
    total = si_all.size
    # chunks never mix scenarios fitted on different models (Conditions.model)
    model_of = [sc.conditions.model for sc in plan.scenarios]
    bounds = [0] + [j * n_runs for j in range(1, S) if model_of[j] != model_of[j - 1]] + [total]
    tasks = [
        (si_all[a : min(a + chunk_size, b)], ri_all[a : min(a + chunk_size, b)], seed)
        for lo, b in zip(bounds[:-1], bounds[1:])
        for a in range(lo, b, chunk_size)
    ]
    bar = _progress(total, progress)
    t0 = time.perf_counter()
    results = []
    try:
        if workers == 1 or len(tasks) == 1:
            for t in tasks:
                results.append(run_chunk(plan, *t))
                bar.update(len(t[0]))
        else:
            # while a spawned child imports the main script, ``_inheriting`` is set (the flag
            # multiprocessing's own check reads); parent_process() is set only after that
            me = multiprocessing.current_process()
            if getattr(me, "_inheriting", False) or multiprocessing.parent_process() is not None:
                # we are a spawned process re-running an unguarded script: stop it here, which
                # ends this process and breaks the parent's pool (it raises, see below)
                raise RuntimeError(
                    "run_montecarlo with workers > 1 was called inside a worker process: the "
                    'script must start the run under `if __name__ == "__main__":`'
                )
            ctx = multiprocessing.get_context("spawn")
            import numba

            procs = min(workers, len(tasks))
            # the config attribute is set from the environment when numba is imported
            threads = max(1, numba.config.NUMBA_NUM_THREADS // procs)  # type: ignore[attr-defined]
            # A worker that dies (e.g. a script without the main guard that spawn needs) must
            # raise, not hang: an executor (multiprocessing.Pool waits forever), and the plan
            # goes by file (CPython writes a spawned child's start-up data to a pipe while it
            # holds the read end, so a large payload blocks forever if the child dies early)
            try:
                with (
                    tempfile.TemporaryDirectory(prefix="fdi-mc-") as tmp,
                    ProcessPoolExecutor(
                        max_workers=procs,
                        mp_context=ctx,
                        initializer=_init_worker,
                        initargs=(_dump_plan(plan, tmp), threads),
                    ) as pool,
                ):
                    # Ctrl-C reaches the whole process group: the workers, started while SIGINT
                    # is ignored, inherit that and leave the interrupt to this process, which
                    # cancels the chunks not started (instead of waiting for all of them)
                    with _sigint_ignored():
                        chunks = pool.map(_chunk_task, tasks)
                    try:
                        for t, r in zip(tasks, chunks):
                            results.append(r)
                            bar.update(len(t[0]))
                    except KeyboardInterrupt:
                        pool.shutdown(wait=True, cancel_futures=True)
                        raise
            except BrokenProcessPool as exc:
                raise RuntimeError(
                    "a Monte Carlo worker process died; with workers > 1 the calling script "
                    'must start the run under `if __name__ == "__main__":` (processes are '
                    "spawned), or use workers=1"
                ) from exc
    finally:
        bar.close()
    elapsed = time.perf_counter() - t0
    return _assemble(plan, n_runs, seed, si_all, ri_all, results, elapsed, workers, chunk_size)


def _assemble(plan, n_runs, seed, si_all, ri_all, results, elapsed, workers, chunk_size):
    seeds = np.concatenate([r["seed"] for r in results])
    scen_names = np.array([plan.scenarios[i].name for i in si_all], dtype=object)
    base = {
        "scenario": scen_names,
        "parameter": np.array(
            ["+".join(plan.scenarios[i].parameters) for i in si_all], dtype=object
        ),
        "factor": np.array([_factor(plan.scenarios[i]) for i in si_all]),
        "true_delta": np.concatenate([r["truth"]["true_delta"] for r in results]),
        "true_label": np.concatenate([r["truth"]["true_label"] for r in results]),
        "run": ri_all.astype(np.int64),
        "seed": seeds,
    }
    offsets = np.cumsum([0] + [len(r["seed"]) for r in results])
    parts = []
    for v in plan.variant_names:
        # the chunks that ran v: all but those on a model v could not be fitted on
        have = [c for c, r in enumerate(results) if v in r["variants"]]
        if not have:
            continue
        rows = np.concatenate([np.arange(offsets[c], offsets[c + 1]) for c in have])
        part = {
            k: np.concatenate([results[c]["variants"][v][k] for c in have])
            for k in results[have[0]]["variants"][v]
        }
        part.update({k: col[rows] for k, col in base.items()})
        part["variant"] = np.full(rows.size, v, dtype=object)
        parts.append(part)
    keys = list(dict.fromkeys(k for part in parts for k in part))
    table: dict = {}
    for part in parts:
        for k in keys:
            # a column a scheme does not have (e.g. the angles of a detection-only scheme)
            n_part = part["variant"].size
            table.setdefault(k, []).append(part[k] if k in part else np.full(n_part, np.nan))
    table = {k: np.concatenate(v) for k, v in table.items()}
    order = list(COLUMNS) + sorted(k for k in table if k not in COLUMNS)
    table = {k: table[k] for k in order if k in table}
    # the ROC is the true model's: the chunks of scenarios without a model condition
    true_model = [
        c for c, r in enumerate(results) if not plan.scenarios[si_all[offsets[c]]].conditions.model
    ]
    with_roc = [results[c] for c in true_model]
    roc_rows = (
        np.concatenate([np.arange(offsets[c], offsets[c + 1]) for c in true_model])
        if true_model
        else np.zeros(0, dtype=np.int64)
    )
    roc = {
        m: {
            key: np.concatenate([r["roc"][m][j] for r in with_roc])
            for j, key in enumerate(ROC_PARTS)
        }
        for m in (with_roc[0]["roc"] if with_roc else {})
    }
    return MonteCarloResult(
        plan=plan,
        n_runs=n_runs,
        seed=seed,
        table=table,
        roc=roc,
        roc_scenario=scen_names[roc_rows],
        elapsed_s=elapsed,
        workers=workers,
        chunk_size=chunk_size,
        roc_limits=dict(with_roc[0]["roc_limits"]) if with_roc else {},
    )
