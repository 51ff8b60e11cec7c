"""The off-line part of the paper's scheme (III.C): the nominal model, "built off-line for the
nominal region".

:func:`train_nominal` runs VFF-RLS over a fault-free record (:func:`open_loop_estimates`: the
on-line kernel with the detector never armed), fits the PCA model to the ``theta(k)`` of the
nominal region and sets the detection limit (:func:`threshold`); ``theta_nom`` of the isolation
is the mean of the same samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..._engine import online as _online
from ..._validate import check_int, check_positive
from ...detect.limits import t2_limit, t2_limit_chi2, t2_limit_mean, t2_limit_paper, t2_limit_window
from ...detect.pca import PCAModel, fit_pca
from ...ident.rls import TRACE_MAX, _schedule_args
from ...loop.simulation import SimRecord
from .config import DiagnosisConfig, _ScheduleArgs

__all__ = ["NominalModel", "train_nominal", "threshold", "open_loop_estimates"]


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
    Ts : float
        Sampling period [s] of the training record: the ARX parameters, hence the model, hold
        for that period only, and :func:`~fdi_repro.schemes.paper.diagnosis.diagnose` refuses
        a record of another.
    """

    pca: PCAModel
    theta_nom: np.ndarray
    limit: float
    samples: np.ndarray
    Ts: float

    def __post_init__(self) -> None:
        if not isinstance(self.pca, PCAModel):
            raise ValueError(f"pca must be a PCAModel, got {type(self.pca).__name__}")
        object.__setattr__(self, "Ts", check_positive(self.Ts, "Ts"))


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
    out = _online.estimates_only(N, K, keep_from, m)
    _online.run_online(
        np.ascontiguousarray(record.y),
        np.ascontiguousarray(record.r),
        (order.na, order.nb, order.nk, order.start),
        np.full(N, K, dtype=np.int64),  # never armed
        keep_from,
        _online.Law(float(cfg.p0), *sched, -1, TRACE_MAX),
        _online.detector_off(m, cfg.window, cfg.rearm),
        out,
    )
    return out.theta


def _check_fault_free(record: SimRecord, k0: int, k1: int, cfg: DiagnosisConfig) -> None:
    """Refuse a record with a fault active in the training samples ``k0 .. k1 - 1``."""
    faulty = np.flatnonzero(np.any(record.fault[:, k0:k1] != 0, axis=1))
    if faulty.size:
        i = int(faulty[0])
        k = k0 + int(np.argmax(record.fault[i, k0:k1] != 0))
        raise ValueError(
            f"record: run {i} has a fault from {record.t[k]:g} s, inside the training_window "
            f"{cfg.training_window} s: the nominal model is trained on fault-free samples "
            "(a fault that starts at or after the window's end is accepted)"
        )


def train_nominal(record: SimRecord, cfg: DiagnosisConfig = DiagnosisConfig()) -> NominalModel:
    """Fit the nominal PCA model on the nominal region of a (fault-free) record.

    Parameters
    ----------
    record : SimRecord
        One or more runs; the ``theta(k)`` of every run's nominal region
        (``cfg.training_window``) are pooled.  A run whose fault starts at or after the end of
        the window is accepted without a warning (its nominal region is fault-free: the
        ``training="same-run"`` reading of III.C trains on exactly that); a fault active inside
        the window is refused.
    cfg : DiagnosisConfig

    Returns
    -------
    NominalModel
        With the record's sampling period ``Ts``.

    Raises
    ------
    ValueError
        If ``record`` is not a SimRecord, is too short for the training window, or has a fault
        inside it.
    """
    if not isinstance(record, SimRecord):
        raise ValueError(f"record must be a SimRecord, got {type(record).__name__}")
    if not isinstance(cfg, DiagnosisConfig):
        raise ValueError(f"cfg must be a DiagnosisConfig, got {type(cfg).__name__}")
    Ts = record.Ts
    k0, k1 = _window_steps(cfg, Ts, record.y.shape[1])
    _check_fault_free(record, k0, k1, cfg)
    samples = open_loop_estimates(record, cfg, keep_from=k0)[:, : k1 - k0]
    samples = samples.reshape(-1, cfg.order.n_params)
    pca = fit_pca(samples, n_components=cfg.n_components, variance=cfg.variance)
    # the "window" limit's autocorrelation comes from the first run's contiguous samples
    limit = threshold(cfg, pca.n_components, samples.shape[0], pca, samples[: k1 - k0])
    return NominalModel(pca=pca, theta_nom=pca.mean.copy(), limit=limit, samples=samples, Ts=Ts)
