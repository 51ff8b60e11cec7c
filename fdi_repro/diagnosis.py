"""The on-line diagnosis loop of paper III.C: VFF-RLS -> sliding-window PCA -> influence matrix.

Per sample ``k`` (one compiled loop over time, runs in parallel; :mod:`fdi_repro._engine`):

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
region without faults").  Both are axes of the readings search (:mod:`fdi_repro.readings`).

Training (the PCA nominal model, "built off-line for the nominal region", III.C) is a separate
step, :func:`train_nominal`: RLS over a fault-free record, and the ``theta(k)`` of the nominal
region (default 40–840 s, 2400 samples) feed :func:`fdi_repro.detect.pca.fit_pca`.  ``theta_nom`` of
the isolation is the mean of the same samples ("estimated in the nominal region").
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._engine import isolation as _isolation
from ._engine import online as _online
from ._validate import check_int, check_positive, check_probability
from .detect.limits import t2_limit, t2_limit_chi2, t2_limit_mean, t2_limit_paper, t2_limit_window
from .detect.pca import PCAModel, fit_pca
from .ident.arx import ARXOrder
from .ident.rls import ForgettingSchedule, _schedule_args
from .isolate.influence_matrix import InfluenceMatrix
from .loop.simulation import SimRecord

__all__ = [
    "THRESHOLDS",
    "ISOLATION_SPACES",
    "DEVIATIONS",
    "ISOLATE_WHEN",
    "ThresholdMode",
    "IsolationSpace",
    "Deviation",
    "IsolateWhen",
    "DiagnosisConfig",
    "NominalModel",
    "DiagnosisResult",
    "train_nominal",
    "threshold",
    "diagnose",
    "online_arx",
    "OnlineResult",
    "isolation_signals",
    "open_loop_estimates",
]

#: Threshold modes of :func:`threshold` (a float or a callable is also accepted).
ThresholdMode = Literal["paper", "paper-F-only", "eq7", "mean", "window", "chi2"]
#: Spaces in which ``Delta theta`` and the influence vectors are compared.
IsolationSpace = Literal["theta", "scaled", "scores"]
#: How ``Delta theta`` is formed.
Deviation = Literal["sample", "window", "since-onset"]
#: When the isolation signal is active.
IsolateWhen = Literal["alarm", "latched"]
#: The values of :data:`ThresholdMode`.
THRESHOLDS: tuple[ThresholdMode, ...] = get_args(ThresholdMode)
#: The values of :data:`IsolationSpace`.
ISOLATION_SPACES: tuple[IsolationSpace, ...] = get_args(IsolationSpace)
#: The values of :data:`Deviation`.
DEVIATIONS: tuple[Deviation, ...] = get_args(Deviation)
#: The values of :data:`IsolateWhen`.
ISOLATE_WHEN: tuple[IsolateWhen, ...] = get_args(IsolateWhen)

# What rls._schedule_args returns, (const_lam, Ts, tau_s, tau_n, tau_f, beta, startup_steps,
# recover_steps), spelled out so that a type checker can match the kernels' positional arguments.
_ScheduleArgs = tuple[float, float, float, float, float, float, int, int]


@dataclass(frozen=True)
class DiagnosisConfig:
    """Settings of the diagnosis scheme (paper III.C defaults).

    Parameters
    ----------
    order : ARXOrder
        ARX(3, 2, 6).
    forgetting : ForgettingSchedule or float
        The paper's variable forgetting factor, or a constant ``lambda`` (for comparison).
    window : int
        Sliding-window length ``L`` (15).
    threshold : str, float or callable
        ``"paper"``: eq. (7) with the printed ``F = 12.97`` and ``n = L = 15``, ``a = 2``, times
        ``gain`` (35.76); ``"paper-F-only"``: ``12.97 * gain`` (15.56), the other reading;
        ``"eq7"``: eq. (7) with ``F_alpha(a, n - a)`` from scipy, ``n = L``; ``"mean"``: the limit
        for the mean of ``L`` independent observations with ``n`` = training samples
        (:func:`fdi_repro.detect.limits.t2_limit_mean`); ``"window"``: the limit of the window-mean
        statistic with the autocorrelation of the nominal estimates
        (:func:`fdi_repro.detect.limits.t2_limit_window`); ``"chi2"``: ``chi2_alpha(a)``; all times
        ``gain``. The two paper modes use the printed F, an ``a = 2`` value: with
        ``n_components != 2`` they apply eq. (7)'s factor for the new ``a`` to that same F (a
        reading the paper does not cover; prefer ``"eq7"`` there).  A float is the limit itself
        (``gain`` not applied); a callable ``f(a, n_train, window) -> float`` computes it.
    alpha : float
        Significance level for the computed limits (0.001 reproduces the printed 12.97 as
        ``F_0.001(2, 12)``, see :func:`fdi_repro.detect.limits.f_table_lookup`).
    gain : float
        The paper's 1.2 "to reduce the false alarm rate".
    n_components : int or None
        ``a``; None = percent-variance test at ``variance`` (the paper keeps ``a = 2``).
    variance : float
        Percent-variance threshold (0.80).
    training : {"separate", "same-run"}
        Nominal samples from a separate fault-free run (seed ``training_seed``) or from the
        nominal region of each diagnosed run itself (before its fault).
    training_window : tuple of float
        Nominal region [s] (40 s = end of start-up, 840 s = fault time: 2400 samples).
    training_seed : int
        Seed of the separate fault-free training run.
    rearm : int
        Samples back inside the ellipse before the detector re-arms (see WindowDetector).
    isolation : {"angle", "projection"}
        The paper's angle method, or the max-projection rule of eq. (14) (same decisions).
    p0 : float
        Initial RLS covariance ``p0 I``.
    arm : float or None
        Time [s] from which the detector runs; None = the end of the forgetting schedule's
        start-up (40 s; also for a constant ``lambda``, whose estimator converges from
        ``theta = 0`` just the same).
    release : float or None
        After a detection onset, seconds the alarm must stay off before the estimator returns
        to its nominal law (see the module notes); None keeps the post-fault law.
    isolation_space : {"theta", "scaled", "scores"}
        Where angles and magnitudes are computed: the raw ARX parameters (the paper's Fig. 5),
        the autoscaled parameters the PCA model works in (divided by the nominal standard
        deviations, eq. (4)), or the PCA scores (the retained subspace, eq. (6)).
    deviation : {"sample", "window", "since-onset"}
        ``Delta theta`` from ``theta(k)`` (the paper's "having estimated theta"), from the
        window mean of the detector's last ``L`` estimates, or from the mean of the estimates
        since the latest detection onset.
    isolate : {"latched", "alarm"}
        Isolate from the first detection onset on ("The fault isolation task only performs
        after a fault is detected. Fault isolation signal becomes j when fault j is isolated",
        III.C) or only while the alarm is on (``fd``).  Default ``"latched"``, chosen by the
        readings search (:mod:`fdi_repro.readings`): over 200 fresh seeds it makes R+ the
        isolation of F1a on most samples after the detection (the paper's "indicates an
        increase in the physical parameter, R") on 93 % of them instead of 4 %, and changes
        nothing else (the detection is the same).
    """

    order: ARXOrder = field(default_factory=ARXOrder)
    forgetting: ForgettingSchedule | float = field(default_factory=ForgettingSchedule)
    window: int = 15
    threshold: ThresholdMode | float | Callable[[int, int, int], float] = "paper"
    alpha: float = 0.001
    gain: float = 1.2
    n_components: int | None = None
    variance: float = 0.80
    training: Literal["separate", "same-run"] = "separate"
    training_window: tuple[float, float] = (40.0, 840.0)
    training_seed: int = 20051
    rearm: int = 1
    isolation: Literal["angle", "projection"] = "angle"
    p0: float = 1e3
    arm: float | None = None
    release: float | None = None
    isolation_space: IsolationSpace = "theta"
    deviation: Deviation = "sample"
    isolate: IsolateWhen = "latched"

    def __post_init__(self) -> None:
        if not isinstance(self.order, ARXOrder):
            raise ValueError("order must be an ARXOrder")
        if not isinstance(self.forgetting, ForgettingSchedule):
            check_probability(self.forgetting, "forgetting", open_high=False)
        check_int(self.window, "window", minimum=2)
        thr = self.threshold
        if isinstance(thr, str):
            if thr not in THRESHOLDS:
                raise ValueError(
                    f"threshold must be one of {THRESHOLDS}, a float or a callable, got {thr!r}"
                )
        elif isinstance(thr, (int, float, np.floating)) and not isinstance(thr, bool):
            object.__setattr__(self, "threshold", check_positive(thr, "threshold"))
        elif not callable(thr):
            raise ValueError(
                f"threshold must be one of {THRESHOLDS}, a float or a callable, got {thr!r}"
            )
        check_probability(self.alpha, "alpha")
        check_positive(self.gain, "gain")
        if self.training not in ("separate", "same-run"):
            raise ValueError(f"training must be 'separate' or 'same-run', got {self.training!r}")
        t0, t1 = self.training_window
        if not (0 <= t0 < t1):
            raise ValueError(
                f"training_window must be (t0, t1) with 0 <= t0 < t1, got {self.training_window}"
            )
        check_int(self.training_seed, "training_seed", minimum=0)
        check_int(self.rearm, "rearm", minimum=1)
        if self.isolation not in ("angle", "projection"):
            raise ValueError(f"isolation must be 'angle' or 'projection', got {self.isolation!r}")
        check_positive(self.p0, "p0")
        if self.arm is not None:
            object.__setattr__(self, "arm", check_positive(self.arm, "arm", allow_zero=True))
        if self.release is not None:
            object.__setattr__(self, "release", check_positive(self.release, "release"))
        for name, allowed in (
            ("isolation_space", ISOLATION_SPACES),
            ("deviation", DEVIATIONS),
            ("isolate", ISOLATE_WHEN),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")

    def schedule_for(self, Ts: float) -> ForgettingSchedule | float:
        """The forgetting law with the loop's sampling period."""
        f = self.forgetting
        return f.for_period(Ts) if isinstance(f, ForgettingSchedule) else f

    def arm_step(self, Ts: float) -> int:
        """First sample at which the detector runs (never before the regressor is complete)."""
        f = self.schedule_for(Ts)
        if self.arm is not None:
            k = int(round(self.arm / Ts))
        elif isinstance(f, ForgettingSchedule):
            k = f.startup_steps
        else:
            k = int(round(ForgettingSchedule().startup / Ts))
        return max(self.order.start, k)

    def release_steps(self, Ts: float) -> int:
        """``release`` in samples (-1: never)."""
        return -1 if self.release is None else max(1, int(round(self.release / Ts)))


@dataclass(frozen=True, eq=False)
class NominalModel:
    """The off-line nominal model: PCA of nominal ``theta(k)``, ``theta_nom`` and the limit.

    Attributes
    ----------
    pca : PCAModel
    theta_nom : ndarray, shape (m,)
        Mean nominal ARX parameters (= ``pca.mean``).
    limit : float
        Detection threshold on ``cd``.
    samples : ndarray, shape (n, m)
        The nominal ``theta(k)`` used.
    """

    pca: PCAModel
    theta_nom: np.ndarray
    limit: float
    samples: np.ndarray


def threshold(
    cfg: DiagnosisConfig,
    a: int,
    n_train: int,
    pca: PCAModel | None = None,
    samples: NDArray[np.float64] | None = None,
) -> float:
    """Detection limit on ``cd`` for ``a`` components and ``n_train`` training samples.

    The ``"window"`` mode also needs the nominal model ``pca`` and its contiguous training
    ``samples`` (n, m).
    """
    L = cfg.window
    thr = cfg.threshold
    if isinstance(thr, float):
        return thr
    if callable(thr):
        try:
            value = thr(a, n_train, L)
        except Exception as exc:  # a user callable: say which argument failed
            raise ValueError(f"threshold: the callable raised {type(exc).__name__}: {exc}") from exc
        return check_positive(value, "threshold (callable's result)")
    if thr == "paper":
        return t2_limit_paper(gain=cfg.gain, a=a, n=L, apply_factor=True)
    if thr == "paper-F-only":
        return t2_limit_paper(gain=cfg.gain, a=a, n=L, apply_factor=False)
    if thr == "eq7":
        return t2_limit(a, L, cfg.alpha, cfg.gain)
    if thr == "mean":
        return t2_limit_mean(a, n_train, L, cfg.alpha, cfg.gain)
    if thr == "window":
        if pca is None or samples is None:
            raise ValueError("threshold 'window' needs the nominal pca and its samples")
        return t2_limit_window(pca, samples, L, cfg.alpha, cfg.gain)
    return cfg.gain * t2_limit_chi2(a, cfg.alpha)


def _window_steps(cfg: DiagnosisConfig, Ts: float, K: int) -> tuple[int, int]:
    t0, t1 = cfg.training_window
    k0 = max(int(round(t0 / Ts)), cfg.order.start)
    k1 = min(int(round(t1 / Ts)), K)
    if k1 - k0 < cfg.window:
        raise ValueError(
            f"training_window {cfg.training_window} holds only {max(k1 - k0, 0)} samples"
        )
    return k0, k1


def open_loop_estimates(
    record: SimRecord, cfg: DiagnosisConfig = DiagnosisConfig(), keep_from: int = 0
) -> NDArray[np.float64]:
    """VFF-RLS estimates of ``cfg``'s ARX model with no detector (the schedule's start-up and
    nominal law only), from sample ``keep_from`` on: shape (N, K - keep_from, m).

    The on-line kernel with the detector never armed, so the estimates equal those of
    :func:`fdi_repro.ident.rls.rls` (and of the diagnosis loop before its first detection) exactly.
    """
    order = cfg.order
    m = order.n_params
    N, K = record.y.shape
    if K <= order.start:
        raise ValueError(
            f"record is too short: {K} samples for an ARX regressor starting at {order.start}"
        )
    keep_from = check_int(keep_from, "keep_from", minimum=0)
    if keep_from >= K:
        raise ValueError(f"keep_from must be < K = {K}, got {keep_from}")
    sched: _ScheduleArgs = _schedule_args(cfg.schedule_for(record.Ts))
    theta = np.empty((N, K - keep_from, m))
    no = np.zeros((0, K))
    _online.online_series(
        np.ascontiguousarray(record.y),
        np.ascontiguousarray(record.r),
        order.na,
        order.nb,
        order.nk,
        order.start,
        np.full(N, K, dtype=np.int64),
        keep_from,
        float(cfg.p0),
        *sched,
        -1,
        1e8,
        np.zeros(m),
        np.ones(m),
        np.eye(m, 1),
        np.ones(1),
        cfg.window,
        cfg.rearm,
        np.array([np.inf]),
        np.array([np.inf]),
        np.zeros(1, bool),
        np.zeros(1, bool),
        np.array([-1]),
        theta,
        np.zeros((0, 0, 1)),
        no,
        no.copy(),
        no.copy(),
        np.empty((N, K), dtype=bool),
        np.empty((N, K), dtype=bool),
    )
    return theta


def train_nominal(record: SimRecord, cfg: DiagnosisConfig = DiagnosisConfig()) -> NominalModel:
    """Fit the nominal PCA model on the nominal region of a (fault-free) record.

    Parameters
    ----------
    record : SimRecord
        One or more runs; the ``theta(k)`` of every run's nominal region are pooled.
    cfg : DiagnosisConfig

    Returns
    -------
    NominalModel
    """
    if not isinstance(record, SimRecord):
        raise ValueError(f"record must be a SimRecord, got {type(record).__name__}")
    Ts = record.Ts
    k0, k1 = _window_steps(cfg, Ts, record.y.shape[1])
    samples = open_loop_estimates(record, cfg, keep_from=k0)[:, : k1 - k0]
    samples = samples.reshape(-1, cfg.order.n_params)
    pca = fit_pca(samples, n_components=cfg.n_components, variance=cfg.variance)
    # the "window" limit's autocorrelation comes from the first run's contiguous samples
    limit = threshold(cfg, pca.n_components, samples.shape[0], pca, samples[: k1 - k0])
    return NominalModel(pca=pca, theta_nom=pca.mean.copy(), limit=limit, samples=samples)


@dataclass(frozen=True, eq=False)
class DiagnosisResult:
    """Every signal of Figs. 2–3 for ``N`` runs of ``K`` samples.

    Attributes
    ----------
    record : SimRecord
        ``t``, ``r``, ``y``, ``u`` and the true fault signal.
    theta : ndarray, shape (N, K, m)
        VFF-RLS estimates.
    tau : ndarray, shape (N, K)
        Memory horizon ``tau(k)`` [samples] the estimator used at each sample.
    scores : ndarray, shape (N, K, a)
        PCA scores of ``theta(k)`` (eq. 6), for Fig. 4.
    cd : ndarray, shape (N, K)
        Centroid statistic (0 before the detector is armed and the window full).
    fd : ndarray of bool, shape (N, K)
        Fault detection signal.
    onset : ndarray of bool, shape (N, K)
        Detection onset samples ``k`` (fed back to the RLS as ``k_f = k + 1``).
    an : ndarray, shape (N, K, p)
        Direct angles [deg] between ``Delta theta`` and each ``+Omega_j`` (in the configured
        isolation space).
    fm : ndarray, shape (N, K, p)
        Eq. (12) magnitudes for each influence vector.
    fi : ndarray of int, shape (N, K)
        Fault isolation signal ``+-(j+1)`` where isolation is active, else 0.
    nominal : NominalModel
    imx : InfluenceMatrix
    config : DiagnosisConfig
    """

    record: SimRecord
    theta: np.ndarray
    tau: np.ndarray
    scores: np.ndarray
    cd: np.ndarray
    fd: np.ndarray
    onset: np.ndarray
    an: np.ndarray
    fm: np.ndarray
    fi: np.ndarray
    nominal: NominalModel
    imx: InfluenceMatrix
    config: DiagnosisConfig

    @property
    def t(self) -> np.ndarray:
        return self.record.t

    @property
    def n_runs(self) -> int:
        return self.theta.shape[0]


@dataclass(frozen=True, eq=False)
class OnlineResult:
    """Output of :func:`online_arx` for ``R`` stacked rows of ``K`` samples.

    Attributes
    ----------
    theta : ndarray, shape (R, K - keep_from, m)
        RLS estimates from ``keep_from`` on.
    scores : ndarray, shape (R, K - keep_from, a) or None
        Their PCA scores (eq. (6)), when asked for.
    cd, q : ndarray, shape (T N, K)
        Centroid T² and Q statistics of the traced groups (0 until the window is full; ``q`` 0
        where not computed).
    fd, onset : ndarray of bool, shape (R, K)
    tau : ndarray, shape (T N, K)
        Memory horizon [samples] the estimator used (traced groups).
    keep_from : int
    """

    theta: np.ndarray
    scores: np.ndarray | None
    cd: np.ndarray
    q: np.ndarray
    fd: np.ndarray
    onset: np.ndarray
    tau: np.ndarray
    keep_from: int


def _group_flags(
    values: Sequence[bool] | NDArray[np.bool_] | None, G: int, name: str, default: bool
) -> NDArray[np.bool_]:
    if values is None:
        return np.full(G, default)
    arr = np.asarray(values)
    if arr.dtype != bool or arr.shape != (G,):
        raise ValueError(f"{name} must be {G} bools (one per limit), got {values!r}")
    return arr.copy()


def online_arx(
    record: SimRecord,
    pca: PCAModel,
    cfg: DiagnosisConfig,
    limits: ArrayLike,
    q_limits: ArrayLike | None = None,
    arm: int | ArrayLike | None = None,
    keep_from: int = 0,
    q_groups: Sequence[bool] | NDArray[np.bool_] | None = None,
    feedback: Sequence[bool] | NDArray[np.bool_] | None = None,
    scores: bool = False,
    trace: Sequence[bool] | NDArray[np.bool_] | None = None,
) -> OnlineResult:
    """The on-line loop of :func:`diagnose` (compiled), with stacked detection rows.

    Row ``g * N + i`` (group ``g`` of ``G = len(limits)``) processes run ``i`` of ``record`` with
    T² limit ``limits[g]`` and Q limit ``q_limits[g]``; an alarm is ``cd > limit or Q > q_limit``
    (``inf`` disables a test; ``limits[g] = inf`` gives an open-loop row that never feeds back).
    With one group, a finite limit and no Q, this is the loop of ``diagnose``.

    Parameters
    ----------
    record : SimRecord
    pca : PCAModel
        Nominal model (of ``cfg``'s forgetting law).
    cfg : DiagnosisConfig
        Order, forgetting, window, re-arm, ``p0``, ``release``.
    limits : sequence of float
    q_limits : sequence of float, optional
        Default all ``inf``.
    arm : int or array_like of int, shape (N,), optional
        First monitored sample (default ``cfg.arm_step``), or one per run (e.g. armed when the
        run's estimator has settled, :func:`fdi_repro.arming.settled_arm`).
    keep_from : int
        First sample of ``theta`` to return.
    q_groups : sequence of bool, optional
        Groups whose Q statistic is computed (default: those with a finite Q limit); ``q`` is
        0 for the others.
    feedback : sequence of bool, optional
        Groups whose detection onsets switch the RLS to its post-fault law (default all, as in
        ``diagnose``); False keeps the nominal law whatever the detector says.
    scores : bool
        Also return the PCA scores of the kept estimates.
    trace : sequence of bool, optional
        Groups whose ``cd``, ``q`` and ``tau`` are returned (default all); the others' rows of
        those arrays are left out (a Monte Carlo needs them for one group only).

    Returns
    -------
    OnlineResult
        ``cd``, ``q``, ``tau`` have ``T N`` rows, ``T`` the number of traced groups, in group
        order.
    """
    if not isinstance(record, SimRecord):
        raise ValueError(f"record must be a SimRecord, got {type(record).__name__}")
    if not isinstance(pca, PCAModel):
        raise ValueError(f"pca must be a PCAModel, got {type(pca).__name__}")
    if not isinstance(cfg, DiagnosisConfig):
        raise ValueError(f"cfg must be a DiagnosisConfig, got {type(cfg).__name__}")
    try:
        lim_g = np.asarray(limits, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"limits must be a sequence of numbers, got {limits!r}") from None
    G = lim_g.size
    if G == 0 or np.any(np.isnan(lim_g)) or np.any(lim_g <= 0):
        raise ValueError(f"limits must be a non-empty sequence of values > 0, got {limits!r}")
    try:
        q_g = np.full(G, np.inf) if q_limits is None else np.asarray(q_limits, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"q_limits must be a sequence of numbers, got {q_limits!r}") from None
    if q_g.shape != (G,) or np.any(np.isnan(q_g)) or np.any(q_g <= 0):
        raise ValueError(f"q_limits must have one value > 0 per limit, got {q_limits!r}")
    qg = np.isfinite(q_g) if q_groups is None else _group_flags(q_groups, G, "q_groups", False)
    fb_g = _group_flags(feedback, G, "feedback", True)
    tr_g = _group_flags(trace, G, "trace", True)
    order = cfg.order
    m = order.n_params
    if pca.n_features != m:
        raise ValueError(f"pca has {pca.n_features} features, the ARX order {m} parameters")
    Ts = record.Ts
    sched: _ScheduleArgs = _schedule_args(cfg.schedule_for(Ts))
    N, K = record.y.shape
    start = order.start
    if K <= start:
        raise ValueError(
            f"record is too short: {K} samples for an ARX regressor starting at {start}"
        )
    if arm is None:
        arm_runs = np.full(N, cfg.arm_step(Ts), dtype=np.int64)
    elif np.ndim(arm) == 0:
        arm_runs = np.full(N, check_int(arm, "arm", minimum=start), dtype=np.int64)
    else:
        arm_runs = np.asarray(arm)
        if arm_runs.shape != (N,) or arm_runs.dtype.kind not in "iu" or np.any(arm_runs < start):
            raise ValueError(
                f"arm must be an int >= {start} or {N} such ints (one per run), got {arm!r}"
            )
        arm_runs = arm_runs.astype(np.int64)
    keep_from = check_int(keep_from, "keep_from", minimum=0)
    if keep_from >= K:
        raise ValueError(f"keep_from must be < K = {K}, got {keep_from}")
    R = G * N
    T = int(tr_g.sum())
    trace_idx = np.where(tr_g, np.cumsum(tr_g) - 1, -1).astype(np.int64)
    a = pca.n_components
    theta = np.empty((R, K - keep_from, m))
    sc = np.empty((R if scores else 0, K - keep_from, a))
    cd = np.empty((T * N, K))
    q = np.empty((T * N, K))
    tau = np.empty((T * N, K))
    fd = np.empty((R, K), dtype=bool)
    onset = np.empty((R, K), dtype=bool)
    _online.online_series(
        np.ascontiguousarray(record.y),
        np.ascontiguousarray(record.r),
        order.na,
        order.nb,
        order.nk,
        start,
        arm_runs,
        keep_from,
        float(cfg.p0),
        *sched,
        cfg.release_steps(Ts),
        1e8,
        # fresh copies: a frozen model's read-only arrays would compile a second kernel
        np.array(pca.mean, dtype=np.float64),
        1.0 / pca.scale,
        np.array(pca.loadings, dtype=np.float64),
        1.0 / pca.eigenvalues[:a],
        cfg.window,
        cfg.rearm,
        lim_g,
        q_g,
        qg,
        fb_g,
        trace_idx,
        theta,
        sc,
        cd,
        q,
        tau,
        fd,
        onset,
    )
    return OnlineResult(
        theta=theta,
        scores=sc if scores else None,
        cd=cd,
        q=q,
        fd=fd,
        onset=onset,
        tau=tau,
        keep_from=keep_from,
    )


def _space(cfg: DiagnosisConfig, pca: PCAModel, m: int) -> np.ndarray:
    """Linear map ``T`` (m2, m) of the isolation space: ``I``, ``diag(1/sigma)`` or
    ``P^T diag(1/sigma)``."""
    if cfg.isolation_space == "theta":
        return np.eye(m)
    D = np.diag(1.0 / pca.scale)
    if cfg.isolation_space == "scaled":
        return D
    return np.ascontiguousarray(pca.loadings.T @ D)


def isolation_signals(
    theta: np.ndarray,
    fd: np.ndarray,
    onset: np.ndarray,
    imx: InfluenceMatrix,
    pca: PCAModel,
    cfg: DiagnosisConfig,
    record_from: int = 0,
    prior_onset: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The isolation pass of :func:`diagnose` over given estimates (compiled).

    Parameters
    ----------
    theta : ndarray, shape (N, K, m)
        RLS estimates.
    fd, onset : ndarray of bool, shape (N, K)
        Detection signal and onsets of the same samples.
    imx : InfluenceMatrix
        With ``theta_nom`` set.
    pca : PCAModel
        Nominal model (scales and loadings of the ``"scaled"``/``"scores"`` spaces).
    cfg : DiagnosisConfig
        ``isolation_space``, ``deviation``, ``isolate``, ``window``.
    record_from : int
        First sample whose angles and magnitudes are returned (a Monte Carlo needs the final
        tail only; the decisions are made at every sample either way).
    prior_onset : ndarray of bool, shape (N,), optional
        Whether each run had a detection onset before the first sample of ``theta`` (for
        ``isolate="latched"`` on a part of a record).

    Returns
    -------
    an, fm : ndarray, shape (N, K - record_from, p)
        Direct angles [deg] and eq. (12) magnitudes.
    fi : ndarray of int, shape (N, K)
        ``sign * (index + 1)`` where isolation is active, else 0.
    """
    if not isinstance(imx, InfluenceMatrix) or imx.theta_nom is None:
        raise ValueError("imx must be an InfluenceMatrix with theta_nom")
    N, K, m = theta.shape
    if imx.m != m or fd.shape != (N, K) or onset.shape != (N, K):
        raise ValueError(
            f"theta (N, K, m) = {theta.shape}, fd/onset (N, K) and imx (m rows) "
            f"must agree, got {fd.shape}, {onset.shape}, m = {imx.m}"
        )
    T = _space(cfg, pca, m)
    W = T @ imx.Omega
    norms = np.linalg.norm(W, axis=0)
    if np.any(norms == 0):
        raise ValueError(
            f"imx: an influence vector vanishes in the isolation space {cfg.isolation_space!r}"
        )
    if cfg.isolate == "alarm":
        active = fd
    else:
        active = np.logical_or.accumulate(onset, axis=1)
        if prior_onset is not None:
            active = active | np.asarray(prior_onset, dtype=bool).reshape(N, 1)
    dev = {
        "sample": _isolation.DEV_SAMPLE,
        "window": _isolation.DEV_WINDOW,
        "since-onset": _isolation.DEV_SINCE_ONSET,
    }[cfg.deviation]
    p = imx.p
    record_from = check_int(record_from, "record_from", minimum=0)
    if record_from >= K:
        raise ValueError(f"record_from must be < K = {K}, got {record_from}")
    an = np.empty((N, K - record_from, p))
    fm = np.empty((N, K - record_from, p))
    fi = np.empty((N, K), dtype=np.int64)
    _isolation.isolate_series(
        np.ascontiguousarray(theta),
        np.ascontiguousarray(imx.theta_nom),
        T,
        cfg.isolation_space == "theta",
        np.ascontiguousarray(W / norms),
        norms,
        np.ones(p),
        np.ascontiguousarray(active),
        np.ascontiguousarray(onset),
        dev,
        cfg.window,
        record_from,
        an,
        fm,
        fi,
    )
    return an, fm, fi


def diagnose(
    record: SimRecord,
    nominal: NominalModel,
    imx: InfluenceMatrix,
    cfg: DiagnosisConfig = DiagnosisConfig(),
) -> DiagnosisResult:
    """Run the on-line diagnosis loop over simulated records (batched over runs, compiled).

    Parameters
    ----------
    record : SimRecord
        Closed-loop records (``N`` runs).
    nominal : NominalModel
        From :func:`train_nominal`.
    imx : InfluenceMatrix
        Influence matrix (e.g. :func:`fdi_repro.isolate.influence.influence_matrix`); its
        ``theta_nom`` is replaced by ``nominal.theta_nom``.
    cfg : DiagnosisConfig

    Returns
    -------
    DiagnosisResult
    """
    if not isinstance(nominal, NominalModel):
        raise ValueError("nominal must be a NominalModel (see train_nominal)")
    if not isinstance(imx, InfluenceMatrix):
        raise ValueError("imx must be an InfluenceMatrix")
    if not isinstance(cfg, DiagnosisConfig):
        raise ValueError(f"cfg must be a DiagnosisConfig, got {type(cfg).__name__}")
    m = cfg.order.n_params
    if imx.m != m or nominal.pca.n_features != m:
        raise ValueError(f"imx and nominal must have m = {m} parameters")
    loop = online_arx(record, nominal.pca, cfg, [nominal.limit], scores=True)
    assert loop.scores is not None  # asked for (scores=True)
    imx = InfluenceMatrix(imx.Omega, imx.names, nominal.theta_nom)
    an, fm, fi = isolation_signals(loop.theta, loop.fd, loop.onset, imx, nominal.pca, cfg)
    return DiagnosisResult(
        record=record,
        theta=loop.theta,
        tau=loop.tau,
        scores=loop.scores,
        cd=loop.cd,
        fd=loop.fd,
        onset=loop.onset,
        an=an,
        fm=fm,
        fi=fi,
        nominal=nominal,
        imx=imx,
        config=cfg,
    )
