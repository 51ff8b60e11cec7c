"""The configuration of the paper's scheme: :class:`DiagnosisConfig` (the ARX order, the
forgetting schedule, the detector's window, limit and arming, the isolation's space, deviation
and activity, the release of a detection) and the values of its modes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np

from ..._validate import check_int, check_positive, check_probability
from ...ident.arx import ARXOrder
from ...ident.rls import ForgettingSchedule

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
]


#: Threshold modes of :func:`~fdi_repro.schemes.paper.nominal.threshold` (a float or a callable is
#: also accepted).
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


def _check_window(window: object) -> tuple[float, float]:
    """``training_window`` as ``(t0, t1)`` floats with ``0 <= t0 < t1``, or ValueError."""
    bad = ValueError(
        f"training_window must be (t0, t1) in seconds with 0 <= t0 < t1, got {window!r}"
    )
    if isinstance(window, (str, bytes)) or not isinstance(window, (tuple, list)):
        raise bad
    if len(window) != 2:
        raise bad
    try:
        t0, t1 = (check_positive(t, "training_window", allow_zero=True) for t in window)
    except ValueError:
        raise bad from None
    if not t0 < t1:
        raise bad
    return t0, t1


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
        Sliding-window length ``L`` (15), at least 2; a window longer than the monitored part
        of a record is refused when the record is diagnosed.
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
        ``a``, from 1 to the number of ARX parameters ``m``; None = percent-variance test at
        ``variance`` (the paper keeps ``a = 2``).
    variance : float
        Percent-variance threshold (0.80), in (0, 1].
    training : {"separate", "same-run"}
        Nominal samples from a separate fault-free run (seed ``training_seed``) or from the
        nominal region of each diagnosed run itself (before its fault).
    training_window : tuple of float
        Nominal region ``(t0, t1)`` [s], ``0 <= t0 < t1`` (40 s = end of start-up, 840 s = fault
        time: 2400 samples); the part of it inside the training record is used, which must hold
        at least ``window`` samples (:func:`~fdi_repro.schemes.paper.nominal.train_nominal`).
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
        ``theta = 0`` just the same).  An ``arm`` at or beyond the end of a diagnosed record
        is refused then (the detector would never run).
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
        readings search (:mod:`fdi_repro.studies.readings`): over 200 fresh seeds it makes R+ the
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
        if self.n_components is not None:
            a = check_int(self.n_components, "n_components", minimum=1)
            if a > self.order.n_params:
                raise ValueError(
                    f"n_components must be <= m = {self.order.n_params} (the ARX parameters), "
                    f"got {a}"
                )
        check_probability(self.variance, "variance", open_high=False)
        if self.training not in ("separate", "same-run"):
            raise ValueError(f"training must be 'separate' or 'same-run', got {self.training!r}")
        object.__setattr__(self, "training_window", _check_window(self.training_window))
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
