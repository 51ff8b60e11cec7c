"""The Gaussian templates of the Mahalanobis GLR isolation (:mod:`fdi_repro.isolate.mahalanobis`)
fitted to the paper's nominal model.

:func:`fit_gaussian_templates` builds them from the paper's nominal model (the covariance of
``theta(k)`` over the training samples of its PCA model) and the influence matrix.  The scheme
that uses them is the registry's ``mahalanobis`` (and ``mahalanobis-secant``): the paper's
detection with only its isolation replaced by the Mahalanobis GLR of ``Delta theta(k)``, a
member of the paper's family (:class:`fdi_repro.schemes.paper.scheme.PaperScheme` with
``isolation="mahalanobis"``), sharing the paper's on-line loop.
"""

from __future__ import annotations

import numpy as np

from .._validate import check_positive
from ..isolate.influence_matrix import InfluenceMatrix
from ..isolate.mahalanobis import GaussianTemplates
from .paper.nominal import NominalModel

__all__ = ["fit_gaussian_templates"]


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
