"""The paper's diagnosis of a record: :func:`diagnose` runs the on-line loop and the isolation
with a trained nominal model and returns every signal of Figs. 2–3 (:class:`DiagnosisResult`);
:func:`run_paper` is the same scheme behind the evaluation's interface
(:class:`~fdi_repro.schemes.base.SchemeResult`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ...isolate.influence_matrix import InfluenceMatrix
from ...loop.simulation import SimRecord
from ..base import SchemeResult
from .config import DiagnosisConfig
from .nominal import NominalModel
from .online import isolation_signals, online_arx

__all__ = ["DiagnosisResult", "diagnose", "run_paper"]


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
        From :func:`~fdi_repro.schemes.paper.nominal.train_nominal`.
    imx : InfluenceMatrix
        Influence matrix (e.g. :func:`fdi_repro.isolate.influence.influence_matrix`); its
        ``theta_nom`` is replaced by ``nominal.theta_nom``.
    cfg : DiagnosisConfig

    Returns
    -------
    DiagnosisResult

    Raises
    ------
    ValueError
        If an argument has the wrong type, the models' sizes differ from ``cfg.order``, the
        record's sampling period is not the nominal model's, or the detector would never run on
        the record (``cfg.window`` or ``cfg.arm`` beyond its end).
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
    if not isinstance(record, SimRecord):
        raise ValueError(f"record must be a SimRecord, got {type(record).__name__}")
    if not math.isclose(record.Ts, nominal.Ts, rel_tol=1e-9):
        raise ValueError(
            f"record is sampled at Ts = {record.Ts:g} s but the nominal model was trained at "
            f"Ts = {nominal.Ts:g} s (its ARX parameters hold for that period only): train it "
            "on a record of this period"
        )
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


def run_paper(
    record: SimRecord,
    nominal: NominalModel,
    imx: InfluenceMatrix,
    cfg: DiagnosisConfig = DiagnosisConfig(),
    scheme: str = "paper",
) -> SchemeResult:
    """The paper's scheme (VFF-RLS, window PCA, minimum angle) as a
    :class:`~fdi_repro.schemes.base.SchemeResult`.

    ``fi`` is the paper's isolation signal; the paper has no "unknown" and no "not yet".
    ``magnitude`` is eq. (12) along the isolated template where ``fi != 0``.
    """
    if not isinstance(record, SimRecord):
        raise ValueError(f"record must be a SimRecord, got {type(record).__name__}")
    t0 = time.perf_counter()
    res = diagnose(record, nominal, imx, cfg)
    cost = time.perf_counter() - t0
    fi = res.fi.astype(np.int64)
    col = np.clip(np.abs(fi) - 1, 0, imx.p - 1)
    mag = np.take_along_axis(res.fm, col[..., None], axis=-1)[..., 0]
    mag = np.where(fi != 0, mag, np.nan)
    return SchemeResult(
        fd=res.fd.copy(),
        onset=res.onset.copy(),
        fi=fi,
        magnitude=mag,
        names=tuple(imx.names),
        Ts=record.Ts,
        cost_s=cost,
        scheme=scheme,
    )
