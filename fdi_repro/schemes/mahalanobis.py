"""The paper's scheme with the Mahalanobis GLR isolation of :mod:`fdi_repro.isolate.mahalanobis`.

:func:`fit_gaussian_templates` builds the Gaussian templates from the paper's nominal model (the
covariance of ``theta(k)`` over the training samples of its PCA model) and the influence matrix;
:func:`run_paper_mahalanobis` runs the paper's detection and replaces only its isolation by
the Mahalanobis GLR of ``Delta theta(k)``.
"""

from __future__ import annotations

import time

import numpy as np

from .._validate import check_positive
from ..isolate.influence_matrix import InfluenceMatrix
from ..isolate.mahalanobis import GaussianTemplates, mahalanobis_isolation
from ..loop.simulation import SimRecord
from .base import SchemeResult
from .paper.config import DiagnosisConfig
from .paper.diagnosis import diagnose
from .paper.nominal import NominalModel

__all__ = ["fit_gaussian_templates", "run_paper_mahalanobis"]


def fit_gaussian_templates(
    nominal: NominalModel, imx: InfluenceMatrix, rel_eig: float = 1e-9
) -> GaussianTemplates:
    """Nominal covariance from the training samples of ``nominal`` and the columns of ``imx``."""
    if not isinstance(nominal, NominalModel):
        raise ValueError("nominal must be a NominalModel")
    if not isinstance(imx, InfluenceMatrix):
        raise ValueError("imx must be an InfluenceMatrix")
    rel_eig = check_positive(rel_eig, "rel_eig")
    S = np.cov(nominal.samples, rowvar=False)
    w, V = np.linalg.eigh(S)
    keep = w > rel_eig * w.sum()
    prec = (V[:, keep] / w[keep]) @ V[:, keep].T
    return GaussianTemplates(
        theta_nom=nominal.theta_nom.copy(),
        precision=prec,
        rank=int(keep.sum()),
        Omega=np.array(imx.Omega, dtype=float),
        names=tuple(imx.names),
    )


def run_paper_mahalanobis(
    record: SimRecord,
    nominal: NominalModel,
    imx: InfluenceMatrix,
    cfg: DiagnosisConfig = DiagnosisConfig(),
    margin: float = 9.2,
    alpha: float = 1e-3,
    tolerance: float = 1.0,
    scheme: str = "paper+mahalanobis",
) -> SchemeResult:
    """The paper's detection with the Mahalanobis GLR isolation of its ``Delta theta(k)``."""
    if not isinstance(record, SimRecord):
        raise ValueError(f"record must be a SimRecord, got {type(record).__name__}")
    t0 = time.perf_counter()
    res = diagnose(record, nominal, imx, cfg)
    model = fit_gaussian_templates(nominal, imx)
    code, mag = mahalanobis_isolation(
        res.theta - nominal.theta_nom, model, res.fd, margin, alpha, tolerance
    )
    return SchemeResult(
        fd=res.fd.copy(),
        onset=res.onset.copy(),
        fi=code,
        magnitude=mag,
        names=tuple(imx.names),
        Ts=record.Ts,
        cost_s=time.perf_counter() - t0,
        scheme=scheme,
    )
