"""The on-line part of the paper's scheme (III.C): the compiled loop of VFF-RLS, the
sliding-window detector and the detection fed back to the RLS (:func:`online_arx`, for stacked
rows of runs and limits), and the isolation signals ``an``, ``fm`` and ``fi`` of its estimates
(:func:`isolation_signals`, a second compiled pass).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..._engine import isolation as _isolation
from ..._engine import online as _online
from ..._validate import check_int
from ...detect.pca import PCAModel
from ...ident.rls import TRACE_MAX, _schedule_args
from ...isolate.influence_matrix import (
    InfluenceMatrix,
    direct_angles,
    fault_magnitudes,
    isolation_codes,
)
from ...loop.simulation import SimRecord
from .config import DiagnosisConfig, _ScheduleArgs

__all__ = ["online_arx", "OnlineResult", "isolation_signals"]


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


def _check_monitored(cfg: DiagnosisConfig, Ts: float, K: int, own_arm: bool) -> None:
    """Refuse a configuration whose detector would never test a full window in ``K`` samples:
    a ``window`` longer than the record, or (with the configuration's own arming) an ``arm``
    too late for one full window before the end."""
    start = cfg.order.start
    if cfg.window > K - start:
        raise ValueError(
            f"window L = {cfg.window} is longer than the record: {K} samples with the ARX "
            f"regressor complete from sample {start} (the detector's window would never fill)"
        )
    if not own_arm:
        return
    k = cfg.arm_step(Ts)
    if k + cfg.window - 1 >= K:
        what = f"arm = {cfg.arm:g} s" if cfg.arm is not None else "the end of the start-up"
        raise ValueError(
            f"arm: the detector armed at {k * Ts:g} s ({what}) needs {cfg.window} samples for "
            f"its first window, but the record ends at {K * Ts:g} s (K = {K}): it would never "
            "run; give an arm before the end of the record, or a longer record"
        )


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
    """The on-line loop of :func:`~fdi_repro.schemes.paper.diagnosis.diagnose` (compiled), with
    stacked detection rows.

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
        run's estimator has settled, :func:`fdi_repro.schemes.settled.settled_arm`).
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
    _check_monitored(cfg, Ts, K, arm is None)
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
    _online.run_online(
        np.ascontiguousarray(record.y),
        np.ascontiguousarray(record.r),
        (order.na, order.nb, order.nk, start),
        arm_runs,
        keep_from,
        _online.Law(float(cfg.p0), *sched, cfg.release_steps(Ts), TRACE_MAX),
        _online.Detector(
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
        ),
        _online.Outputs(theta, sc, cd, q, tau, fd, onset),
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
    """The isolation pass of :func:`~fdi_repro.schemes.paper.diagnosis.diagnose` over given
    estimates (compiled).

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
        ``isolation`` (the minimum angle, compiled along the record with the deviation of
        ``deviation``; or the largest projection of eq. (14) on ``Delta theta(k)``,
        :func:`fdi_repro.isolate.influence_matrix.isolation_codes` with unit vectors, the
        decision of :func:`~fdi_repro.isolate.influence_matrix.isolate_by_projection` without
        its angles), ``isolation_space``, ``deviation``, ``isolate``, ``window``.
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
    p = imx.p
    record_from = check_int(record_from, "record_from", minimum=0)
    if record_from >= K:
        raise ValueError(f"record_from must be < K = {K}, got {record_from}")
    if cfg.isolation == "projection":
        # eq. (14) by its own function (the decision of the angle rule, module notes of
        # fdi_repro.isolate.influence_matrix), on Delta theta(k) in the isolation space
        D = np.asarray(theta) - imx.theta_nom
        if cfg.isolation_space != "theta":
            D = D @ T.T
        space = InfluenceMatrix(W, imx.names)
        # argmax_j |Omega_hat_j^T Delta theta| without the trigonometry (the angles are
        # computed where they are returned)
        fi = isolation_codes(D, space, active=active, normalize=True)
        tail = D[:, record_from:]
        return direct_angles(tail, space), fault_magnitudes(tail, space), fi
    dev = {
        "sample": _isolation.DEV_SAMPLE,
        "window": _isolation.DEV_WINDOW,
        "since-onset": _isolation.DEV_SINCE_ONSET,
    }[cfg.deviation]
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
