"""The "traditional" PCA the paper contrasts itself with: PCA on the loop signals (II.D).

"The main contribution of the paper is the application of PCA to ARX parameters, theta(k),
instead of the traditional way of application to the input-output signals."  This baseline
applies the paper's own detector to the signals: the vector ``z(k) = [r(k), y(k), u(k), r(k-1),
..., u(k-lags)]`` is standardised and projected on a PCA model of the nominal training run
(percent-variance test), and the statistic is the T^2 of the centroid of the last ``L``
projected vectors, against a limit derived for that statistic (the window mean,
:func:`fdi_repro.detect.limits.t2_limit_window`).  Detection only: there is no influence matrix of
the signals.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from .._engine import window as _window
from .._validate import check_int
from ..detect.limits import t2_limit_window
from ..detect.pca import PCAModel, fit_pca
from ..detect.window import alarm_sequence
from ..loop.simulation import LoopConfig, SimRecord
from .base import SchemeResult
from .paper.config import DiagnosisConfig

__all__ = ["SignalPCADetector", "signal_pca_detector", "lagged_signals", "SignalPCAScheme"]


def lagged_signals(record: SimRecord, lags: int) -> np.ndarray:
    """``z(k)`` for every run and sample, shape (N, K, 3 (lags + 1)); zeros before the record."""
    lags = check_int(lags, "lags", minimum=0)
    sig = np.stack([record.r, record.y, record.u], axis=-1)  # (N, K, 3)
    n, K, _ = sig.shape
    Z = np.zeros((n, K, 3 * (lags + 1)))
    for j in range(lags + 1):
        Z[:, j:, 3 * j : 3 * j + 3] = sig[:, : K - j]
    return Z


@dataclass(frozen=True, eq=False)
class SignalPCADetector:
    """Sliding-window PCA detection on the loop signals.

    Attributes
    ----------
    pca : PCAModel
        Of the lagged signal vectors of the nominal region.
    lags : int
    window : int
    limit : float
        Limit of the window-mean T^2 (:func:`fdi_repro.detect.limits.t2_limit_window`, the diagnosis
        configuration's ``alpha`` and ``gain``).
    arm : int
        First monitored sample (end of start-up).
    rearm : int
    """

    pca: PCAModel
    lags: int
    window: int
    limit: float
    arm: int
    rearm: int = 1

    def statistic(self, record: SimRecord) -> np.ndarray:
        """Centroid T^2 of each run, shape (N, K) (compiled); 0 until ``window`` samples from
        ``arm`` are in."""
        if not isinstance(record, SimRecord):
            raise ValueError(f"record must be a SimRecord, got {type(record).__name__}")
        out = np.empty(record.y.shape)
        m = self.pca
        _window.signal_t2_series(
            np.ascontiguousarray(record.r),
            np.ascontiguousarray(record.y),
            np.ascontiguousarray(record.u),
            self.lags,
            np.ascontiguousarray(m.mean),
            1.0 / m.scale,
            np.ascontiguousarray(m.loadings),
            1.0 / m.eigenvalues[: m.n_components],
            self.window,
            self.arm,
            out,
        )
        return out

    def detect(self, record: SimRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(cd, fd, onset)``, each (N, K), with the latch of
        :func:`fdi_repro.detect.window.alarm_sequence`."""
        cd = self.statistic(record)
        valid = np.arange(cd.shape[1]) >= self.arm + self.window - 1
        fd, onset = alarm_sequence(cd, self.limit, valid[None, :], self.rearm)
        return cd, fd, onset


def signal_pca_detector(
    record: SimRecord, cfg: DiagnosisConfig = DiagnosisConfig(), lags: int = 2
) -> SignalPCADetector:
    """Fit :class:`SignalPCADetector` on the nominal region of a fault-free training record.

    Uses ``cfg.training_window`` (40–840 s), ``cfg.variance``, ``cfg.window``, ``cfg.alpha``,
    ``cfg.gain`` and the arming step of ``cfg``; the limit accounts for the autocorrelation of
    the projected signals inside the window (:func:`fdi_repro.detect.limits.t2_limit_window`).
    """
    if not isinstance(record, SimRecord):
        raise ValueError(f"record must be a SimRecord, got {type(record).__name__}")
    lags = check_int(lags, "lags", minimum=0)
    Ts = record.Ts
    k0 = int(round(cfg.training_window[0] / Ts))
    k1 = min(int(round(cfg.training_window[1] / Ts)), record.y.shape[1])
    Zr = lagged_signals(record, lags)[:, max(k0, lags) : k1]
    Z = Zr.reshape(-1, 3 * (lags + 1))
    pca = fit_pca(Z, n_components=cfg.n_components, variance=cfg.variance)
    limit = t2_limit_window(pca, Zr[0], cfg.window, cfg.alpha, cfg.gain)
    return SignalPCADetector(
        pca=pca, lags=lags, window=cfg.window, limit=limit, arm=cfg.arm_step(Ts), rearm=cfg.rearm
    )


@dataclass(frozen=True)
class SignalPCAScheme:
    """The signal-PCA baseline as a registry scheme (detection only).

    Parameters
    ----------
    name, description : str
    lags : int
        Lags of the signal vectors.
    diagnosis : DiagnosisConfig
        Training window, variance test, window, alpha, gain and arming.
    """

    name: str = "signal-pca"
    description: str = "PCA on lagged [r, y, u] (detection only)"
    lags: int = 2
    diagnosis: DiagnosisConfig = field(default_factory=DiagnosisConfig)

    isolates: ClassVar[bool] = False
    statistic: ClassVar[str] = "signal-pca T2"

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name must be a non-empty string, got {self.name!r}")
        check_int(self.lags, "lags", minimum=0)
        if not isinstance(self.diagnosis, DiagnosisConfig):
            raise ValueError(f"diagnosis must be a DiagnosisConfig, got {self.diagnosis!r}")

    def fit(self, training: SimRecord, loop: LoopConfig) -> SignalPCADetector:
        """:func:`signal_pca_detector` on the training record (``loop`` is not needed)."""
        return signal_pca_detector(training, self.diagnosis, self.lags)

    def run(self, records: SimRecord, model: SignalPCADetector) -> SchemeResult:
        """Detection on ``records``; no isolation (``fi`` 0); its statistic for the ROC."""
        if not isinstance(model, SignalPCADetector):
            raise ValueError(f"model must be a SignalPCADetector, got {type(model).__name__}")
        t0 = time.perf_counter()
        cd, fd, onset = model.detect(records)
        N, K = fd.shape
        return SchemeResult(
            fd=fd,
            onset=onset,
            fi=np.zeros((N, K), dtype=np.int64),
            magnitude=np.full((N, K), np.nan),
            names=(),
            Ts=records.Ts,
            cost_s=time.perf_counter() - t0,
            scheme=self.name,
            statistics={self.statistic: cd},
            statistic_limits={self.statistic: float(model.limit)},
        )
