"""Monte Carlo evaluation of the diagnosis scheme, beyond the paper's two single runs.

The paper shows one run per fault.  Here every *scenario* (:mod:`fdi_repro.loop.scenarios`: a fault,
parameter and factor, or no fault) is simulated ``N`` times with independent noise, and every
run is diagnosed by several *variants* of the scheme (:mod:`fdi_repro.schemes.variants`) on the
**same** records, so that the comparisons are paired.  This module holds the plan (everything
off-line, computed once), the chunk runner and the per-run result table;
:mod:`fdi_repro.studies.summary` summarises it with intervals and writes it,
:mod:`fdi_repro.figures.montecarlo` draws it.

Seeds and reproducibility
-------------------------
Run ``i`` of *every* scenario uses the seed :func:`~fdi_repro.loop.scenarios.run_seed` ``(seed, i)``
(common random numbers): its dither and sensor noise, hence its first 840 s, are identical
across scenarios, and every variant sees exactly the same record.  Results depend only on
``(seed, i)``, never on the number of workers, threads or the chunking.

On-line loops
-------------
Variants that share a detection rule share one compiled on-line loop
(:func:`fdi_repro.schemes.paper.online.online_arx`, rows stacked).  Variants that never feed the
detection back into the estimator share one trajectory: the open-loop row (no alarm at all) carries
it, and each such variant's alarms are its statistic run through the detector's latch.  Isolation
does not feed back, so it is computed afterwards on the post-fault part of the estimates; the
decision at every sample (no trigonometry), the angles and magnitudes in the final tail only.
For the ``paper`` variant the per-run numbers equal those of
:func:`fdi_repro.studies.experiments.run_experiments` +
:func:`fdi_repro.studies.experiments.summarize` (tested).

ROC from first crossings
------------------------
The detection feeds back into the RLS forgetting (a detection switches the memory horizon), so
``cd`` after the first onset depends on the threshold.  Before the first onset, however, the
loop does not depend on the threshold at all.  Hence for any threshold ``h`` the *first*
crossing of ``h`` is read off the ``cd`` trace of the open-loop row.  The ROC uses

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
from collections.abc import Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import check_int, check_positive
from ..detect.limits import q_limit_window
from ..detect.window import latch
from ..ident.rls import ForgettingSchedule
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
from ..schemes.paper.config import DiagnosisConfig
from ..schemes.paper.nominal import NominalModel, threshold, train_nominal
from ..schemes.paper.online import OnlineResult, isolation_signals, online_arx
from ..schemes.settled import settled_arm
from ..schemes.signalpca import SignalPCADetector, signal_pca_detector
from ..schemes.structured import StructuredModel, fit_structured, run_structured
from ..schemes.variants import DEFAULT_VARIANTS, VARIANTS, Variant, check_variants
from . import metrics as M
from .experiments import DEFAULT_SEED, Setup, setup

__all__ = [
    "MonteCarloPlan",
    "build_plan",
    "run_chunk",
    "MonteCarloResult",
    "run_montecarlo",
    "COLUMNS",
    "ROC_METHODS",
    # re-exported for convenience: the scenario and variant vocabularies
    "Scenario",
    "parse_scenario",
    "DEFAULT_SCENARIOS",
    "run_seed",
    "VARIANTS",
    "DEFAULT_VARIANTS",
    "Variant",
]

#: ROC statistics.
ROC_METHODS = ("T2", "Q", "T2 or Q", "constant-forgetting T2", "signal-pca T2")

#: Columns of the per-run table (one row per run x variant), in CSV order.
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
        The paper's set-up (nominal model, influence study, central matrix).
    scenarios : tuple of Scenario
    variants : tuple of Variant
    limits : dict of str -> float
        T² limit of each variant's detector (name -> limit).
    q_limit : float
        Limit of the Q statistic of the window mean
        (:func:`fdi_repro.detect.limits.q_limit_window`).
    imx : dict of str -> InfluenceMatrix
        Influence matrices by kind (``"central"``, ``"secant"``), ``theta_nom`` of the paper's
        nominal model.
    constant : NominalModel or None
        Nominal model of the constant-forgetting estimator.
    constant_cfg : DiagnosisConfig
    signal : SignalPCADetector or None
    structured : StructuredModel or None
        The structured scheme's off-line model
        (:func:`fdi_repro.schemes.structured.fit_structured`).
    roc : bool
        Whether the open-loop row of the ROC is simulated.
    roc_window : float
        Detection window of the ROC [s].
    fault_time : float
        Fault time of the scenarios [s].
    settled_fraction, settled_latest : float
        Settled arming (:func:`fdi_repro.schemes.settled.settled_arm`): the fraction of the limit
        the open-loop statistic must stay under for a window, and the latest arming time [s].
    horizons : tuple of float
        Confusion-matrix horizons after detection [s] (the end of the run is added).
    tail : float
        Averaging time of the final magnitude and angles [s].
    """

    setup: Setup
    scenarios: tuple[Scenario, ...]
    variants: tuple[Variant, ...]
    limits: dict[str, float]
    q_limit: float
    imx: dict[str, InfluenceMatrix]
    constant: NominalModel | None
    constant_cfg: DiagnosisConfig
    signal: SignalPCADetector | None
    structured: StructuredModel | None = None
    roc: bool = True
    roc_window: float = 120.0
    fault_time: float = FAULT_TIME
    settled_fraction: float = 0.5
    settled_latest: float = 160.0
    horizons: tuple[float, ...] = (1.0, 30.0, 120.0)
    tail: float = 30.0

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
        return self.setup.imx.names

    @property
    def variant_names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.variants)

    def describe(self) -> dict[str, Any]:
        """JSON-able description of the off-line part."""
        nom = self.setup.nominal
        d: dict[str, Any] = {
            "eigenvalues": nom.pca.eigenvalues.tolist(),
            "n_components": nom.pca.n_components,
            "n_training_samples": int(nom.samples.shape[0]),
            "t2_limits": {k: float(v) for k, v in self.limits.items()},
            "q_limit": float(self.q_limit),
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
        }
        if self.constant is not None:
            lam = self.constant_cfg.forgetting  # a float (build_plan); None for a schedule
            d["constant_forgetting"] = {
                "lambda": None if isinstance(lam, ForgettingSchedule) else float(lam),
                "eigenvalues": self.constant.pca.eigenvalues.tolist(),
                "limit": float(self.constant.limit),
            }
        if self.signal is not None:
            d["signal_pca"] = {
                "lags": self.signal.lags,
                "n_features": self.signal.pca.n_features,
                "n_components": self.signal.pca.n_components,
                "eigenvalues": self.signal.pca.eigenvalues.tolist(),
                "limit": float(self.signal.limit),
            }
        return d


def build_plan(
    scenarios: str | Scenario | Iterable[ScenarioSpec] = DEFAULT_SCENARIOS,
    variants: str | Variant | Iterable[str | Variant] = DEFAULT_VARIANTS,
    s: Setup | None = None,
    roc: bool = True,
    roc_window: float = 120.0,
    signal_lags: int = 2,
    fault_time: float = FAULT_TIME,
) -> MonteCarloPlan:
    """Build the off-line part once: one :func:`~fdi_repro.studies.experiments.setup` and its
    derivatives.

    Parameters
    ----------
    scenarios : sequence of scenario specs
        Scenario specs (:func:`fdi_repro.loop.scenarios.parse_scenario`), or one name.
    variants : sequence of str or Variant
        Names from :data:`fdi_repro.schemes.variants.VARIANTS`, or new :class:`Variant` objects.
    s : Setup, optional
        The paper's set-up (default :func:`fdi_repro.studies.experiments.setup` ``()``), central
        influence vectors.
    roc : bool
        Also simulate the open-loop row of the ROC.
    roc_window : float
        Detection window of the ROC [s].
    signal_lags : int
        Lags of the signal-PCA vectors.
    fault_time : float
        Fault time of every fault scenario [s] (the paper: 840 s).
    """
    scen = check_scenarios(scenarios)
    var = check_variants(variants)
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
    nom = s.nominal
    a, n = nom.pca.n_components, nom.samples.shape[0]
    k0, k1 = (int(round(t / loop.Ts)) for t in cfg.training_window)
    contiguous = nom.samples[: min(k1, loop.n_samples) - max(k0, cfg.order.start)]
    limits = {
        v.name: threshold(replace(cfg, threshold=v.threshold), a, n, nom.pca, contiguous)
        for v in var
        if v.estimator == "vff"
    }
    q_limit = q_limit_window(nom.pca, contiguous, cfg.window, cfg.alpha, cfg.gain)
    sec = s.influence.secant["1.5"]
    imx = {"central": s.imx, "secant": InfluenceMatrix(sec.Omega, sec.names, nom.theta_nom)}
    ccfg = replace(cfg, forgetting=1.0 - loop.Ts / 120.0)
    constant = signal = structured = None
    if any(v.estimator in ("constant", "signals", "structured") for v in var):
        train = simulate(loop, [cfg.training_seed])
        if any(v.estimator == "constant" for v in var):
            constant = train_nominal(train, ccfg)
        if any(v.estimator == "signals" for v in var):
            signal = signal_pca_detector(train, cfg, signal_lags)
        if any(v.estimator == "structured" for v in var):
            structured = fit_structured(train, loop)
    return MonteCarloPlan(
        setup=s,
        scenarios=scen,
        variants=var,
        limits=limits,
        q_limit=q_limit,
        imx=imx,
        constant=constant,
        constant_cfg=ccfg,
        signal=signal,
        structured=structured,
        roc=bool(roc),
        roc_window=roc_window,
        fault_time=fault_time,
    )


# --------------------------------------------------------------------------- one chunk
def _isolation(plan: MonteCarloPlan, theta_keep, fd, onset, imx: InfluenceMatrix, pca):
    # the decision at every kept sample without trigonometry, angles and magnitudes in the
    # final tail only; the diagnosis configuration's isolation space, deviation and timing
    K, kk = theta_keep.shape[1], plan.keep_from
    an, fm, fi = isolation_signals(
        theta_keep,
        fd[:, kk:],
        onset[:, kk:],
        imx,
        pca,
        plan.setup.diagnosis,
        record_from=K - plan.ntail,
        prior_onset=onset[:, :kk].any(axis=1),
    )
    return fi, fm, an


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


def _true_code(truth: str, names: tuple[str, ...]) -> int:
    """``+-(j + 1)`` of a truth label ``"R+"`` naming ``names[j]``; 0 for "none"/"unknown"."""
    if truth in ("none", "unknown"):
        return 0
    return (names.index(truth[:-1]) + 1) * (1 if truth[-1] == "+" else -1)


def run_chunk(
    plan: MonteCarloPlan, scenario_index: ArrayLike, run_index: ArrayLike, seed: int
) -> dict[str, Any]:
    """Simulate and diagnose one chunk of runs by every variant of ``plan``.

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
        ``seed`` (n,), ``variants`` {variant: {column: (n,) array}}, ``roc`` {method:
        (nominal-region, after-fault, fault-window scores)}.
    """
    si = np.asarray(scenario_index, dtype=np.int64)
    ri = np.asarray(run_index, dtype=np.int64)
    scen = [plan.scenarios[i] for i in si]
    seeds = [run_seed(seed, int(i)) for i in ri]
    base = plan.loop
    rec = simulate([sc.config(base, plan.fault_time) for sc in scen], seeds)
    n, K = rec.y.shape
    Ts, arm, kk, ntail = plan.Ts, plan.arm, plan.keep_from, plan.ntail
    cfg = plan.setup.diagnosis
    names = plan.names
    kf = np.array([sc.onset_step(base, plan.fault_time) for sc in scen], dtype=np.int64)
    true_code = np.array([_true_code(sc.truth(names, plan.fault_time), names) for sc in scen])
    true_delta = np.array([sc.single.factor - 1.0 if sc.single else 0.0 for sc in scen])
    W = int(round(plan.roc_window / Ts))
    out: dict[str, Any] = {"seed": np.asarray(seeds, dtype=np.int64), "variants": {}, "roc": {}}

    def columns(
        onset: NDArray[np.bool_],
        fd: NDArray[np.bool_],
        iso: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
    ) -> dict[str, np.ndarray]:
        fi, fm, an = iso if iso is not None else (None, None, None)
        return M.run_metrics(
            onset,
            fd,
            kf,
            arm,
            Ts,
            names,
            true_code,
            true_delta,
            fi=fi,
            fi_from=kk,
            fm_tail=fm,
            an_tail=an,
            horizons=plan.horizons,
        )

    # ---- the VFF loop: one stacked row per detection rule that feeds back, plus the open row
    vff = [v for v in plan.variants if v.estimator == "vff"]
    fixed = list(dict.fromkeys(v.loop_key for v in vff if v.feedback and v.arming == "fixed"))
    settled = list(dict.fromkeys(v.loop_key for v in vff if v.feedback and v.arming == "settled"))
    need_open = plan.roc or any(not v.feedback for v in vff) or bool(settled)
    rep = {k: next(v for v in vff if v.loop_key == k) for k in fixed + settled}
    loops: dict[tuple[str | bool, ...], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    pca = plan.setup.nominal.pca

    def stacked(
        keys: list[tuple[str | bool, ...]], arm_at: int | NDArray[np.int64], open_row: bool
    ) -> OnlineResult:
        lims = [plan.limits[rep[k].name] for k in keys] + ([np.inf] if open_row else [])
        qlims = [plan.q_limit if k[1] else np.inf for k in keys] + ([np.inf] if open_row else [])
        qon = [bool(k[1]) for k in keys] + ([True] if open_row else [])
        res = online_arx(
            rec,
            pca,
            cfg,
            lims,
            qlims,
            arm=arm_at,
            keep_from=kk,
            q_groups=qon,
            feedback=[True] * len(keys) + ([False] if open_row else []),
            trace=[False] * len(keys) + ([True] if open_row else []),
        )
        for j, k in enumerate(keys):
            r = slice(j * n, (j + 1) * n)
            loops[k] = (res.theta[r], res.fd[r], res.onset[r])
        return res

    if fixed or need_open:
        res = stacked(fixed, arm, need_open)
        if need_open:
            cdo, qo = res.cd, res.q  # the traced group: the open row
            th_open = res.theta[len(fixed) * n :]
            valid = np.broadcast_to(np.arange(K) >= arm + cfg.window - 1, (n, K))
            if plan.roc:
                out["roc"]["T2"] = _scores(cdo, arm, kf, W, plan.fault_step)
                out["roc"]["Q"] = _scores(qo, arm, kf, W, plan.fault_step)
                comb = np.maximum(
                    cdo / plan.limits.get("paper", plan.setup.nominal.limit), qo / plan.q_limit
                )
                out["roc"]["T2 or Q"] = _scores(comb, arm, kf, W, plan.fault_step)
            for v in vff:
                if not v.feedback:
                    exceed = valid & ((cdo > plan.limits[v.name]) | (v.q & (qo > plan.q_limit)))
                    onv = latch(exceed, valid, cfg.rearm)
                    loops[("open", v.name)] = (th_open, exceed, onv)
        del res
        if settled:
            # each run armed once its own estimator has settled: read off the open row
            latest = min(int(round(plan.settled_latest / Ts)), K - 1)
            arm_runs = settled_arm(
                cdo,
                plan.setup.nominal.limit,
                cfg.window,
                arm,
                max(latest, arm),
                plan.settled_fraction,
            )
            stacked(settled, arm_runs, False)
    isolated: dict[tuple[Any, ...], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for v in vff:
        key = v.loop_key if v.feedback else ("open", v.name)
        th, fdv, onv = loops[key]
        iso = None
        if v.influence is not None:
            ik = (key, v.influence)
            if ik not in isolated:
                isolated[ik] = _isolation(plan, th, fdv, onv, plan.imx[v.influence], pca)
            iso = isolated[ik]
        out["variants"][v.name] = columns(onv, fdv, iso)
    loops.clear()  # free the estimates (clear, not del: the closure stacked() names it)
    isolated.clear()

    # ---- the structured scheme: its own residuals, detection and isolation
    if plan.structured is not None:
        sr = run_structured(rec, plan.structured)
        for v in plan.variants:
            if v.estimator == "structured":
                out["variants"][v.name] = M.run_metrics(
                    sr.onset,
                    sr.fd,
                    kf,
                    arm,
                    Ts,
                    names,
                    true_code,
                    true_delta,
                    fi=sr.fi[:, kk:],
                    fi_from=kk,
                    magnitude_tail=sr.magnitude[:, -ntail:],
                    horizons=plan.horizons,
                )
        del sr

    # ---- constant forgetting: its own nominal model, no feedback
    if plan.constant is not None:
        cn = plan.constant
        rc = online_arx(rec, cn.pca, plan.constant_cfg, [cn.limit], arm=arm, keep_from=kk)
        imx_c = InfluenceMatrix(plan.imx["central"].Omega, names, cn.theta_nom)
        for v in plan.variants:
            if v.estimator == "constant":
                iso = (
                    None
                    if v.influence is None
                    else _isolation(
                        plan,
                        rc.theta,
                        rc.fd,
                        rc.onset,
                        imx_c
                        if v.influence == "central"
                        else InfluenceMatrix(plan.imx[v.influence].Omega, names, cn.theta_nom),
                        cn.pca,
                    )
                )
                out["variants"][v.name] = columns(rc.onset, rc.fd, iso)
        out["roc"]["constant-forgetting T2"] = _scores(rc.cd, arm, kf, W, plan.fault_step)
        del rc

    # ---- traditional PCA on the signals
    if plan.signal is not None:
        cds, fds, ons = plan.signal.detect(rec)
        for v in plan.variants:
            if v.estimator == "signals":
                out["variants"][v.name] = columns(ons, fds, None)
        out["roc"]["signal-pca T2"] = _scores(cds, arm, kf, W, plan.fault_step)

    # ---- score columns of each variant (its own statistic's ROC scores)
    for v in plan.variants:
        c = out["variants"][v.name]
        pre, post, _ = out["roc"].get(v.statistic, (np.full(n, np.nan),) * 3)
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
        One entry per run x variant (columns :data:`COLUMNS` plus ``magnitude_<name>`` and
        ``angle_<name>`` per influence vector), ordered by variant, scenario, run.
    roc : dict of str -> dict of str -> ndarray
        ``method -> {"nominal_region", "after_fault", "fault_window"}`` scores, each (S*N,),
        ordered by scenario and run; ``roc_scenario`` gives each entry's scenario name.
    roc_scenario : ndarray of str
    elapsed_s : float
    workers : int
    chunk_size : int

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
    variants: str | Variant | Iterable[str | Variant] = DEFAULT_VARIANTS,
    seed: int = DEFAULT_SEED,
    workers: int = 1,
    chunk_size: int = 250,
    plan: MonteCarloPlan | None = None,
    progress: bool = False,
    roc: bool = True,
    roc_window: float = 120.0,
) -> MonteCarloResult:
    """Monte Carlo evaluation: ``n_runs`` runs of every scenario, diagnosed by every variant.

    Parameters
    ----------
    n_runs : int >= 1
        Runs per scenario.
    scenarios : sequence
        Scenario specs (default :data:`~fdi_repro.loop.scenarios.DEFAULT_SCENARIOS`); ignored when
        ``plan`` is given.
    variants : sequence of str or Variant
        Default all of :data:`~fdi_repro.schemes.variants.VARIANTS`; ignored when ``plan`` is given.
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
    tasks = [
        (si_all[a : a + chunk_size], ri_all[a : a + chunk_size], seed)
        for a in range(0, total, chunk_size)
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
        "true_delta": np.array([_factor(plan.scenarios[i]) - 1.0 for i in si_all]),
        "true_label": np.array([plan.scenarios[i].label for i in si_all], dtype=object),
        "run": ri_all.astype(np.int64),
        "seed": seeds,
    }
    table: dict = {}
    for v in plan.variant_names:
        part = {
            k: np.concatenate([r["variants"][v][k] for r in results])
            for k in results[0]["variants"][v]
        }
        part.update(base)
        part["variant"] = np.full(si_all.size, v, dtype=object)
        for k, x in part.items():
            table.setdefault(k, []).append(x)
    table = {k: np.concatenate(v) for k, v in table.items()}
    order = list(COLUMNS) + sorted(k for k in table if k not in COLUMNS)
    table = {k: table[k] for k in order if k in table}
    roc = {
        m: {
            key: np.concatenate([r["roc"][m][j] for r in results])
            for j, key in enumerate(("nominal_region", "after_fault", "fault_window"))
        }
        for m in results[0]["roc"]
    }
    return MonteCarloResult(
        plan=plan,
        n_runs=n_runs,
        seed=seed,
        table=table,
        roc=roc,
        roc_scenario=scen_names,
        elapsed_s=elapsed,
        workers=workers,
        chunk_size=chunk_size,
    )
