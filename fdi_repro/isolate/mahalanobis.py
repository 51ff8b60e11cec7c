"""Isolation of the paper's ``Delta theta(k)`` with the estimator's uncertainty (Mahalanobis GLR).

The paper's angle rule (eq. 13–14) measures ``Delta theta = theta(k) - theta_nom`` against the
influence vectors in the Euclidean metric, although the five ARX parameters have very
different scales and strongly correlated errors.  With ``Sigma`` the covariance of ``theta(k)``
in the nominal region (the training samples of the PCA model) and the Gaussian model
``Delta theta = Omega_j Delta gamma + e``, ``e ~ N(0, Sigma)``, the generalised likelihood ratio
of template ``j`` against "no fault" is, maximised over ``Delta gamma``::

    Lambda_j = (Omega_j^T Sigma^-1 Delta theta)^2 / (2 Omega_j^T Sigma^-1 Omega_j)
    Delta gamma_j* = Omega_j^T Sigma^-1 Delta theta / (Omega_j^T Sigma^-1 Omega_j)

(the Mahalanobis counterpart of eq. 12; Basseville & Nikiforov sec. 7.2 for the GLR of a
known direction), and the part of ``Delta theta`` that template ``j`` leaves unexplained,
``D_j = Delta theta^T Sigma^-1 Delta theta - 2 Lambda_j``, is chi-square with ``m - 1``
degrees of freedom if the template is right.  The isolation (:func:`mahalanobis_isolation`)
names the template of largest ``Lambda_j`` with the sign of ``Delta gamma_j*`` when

* its margin over every other template, ``Lambda_best - Lambda_other``, reaches ``margin``
  (a sequential-test threshold: below it the state is "not yet isolated", code 0), and
* ``D_best`` stays below the chi-square quantile at ``alpha`` times ``tolerance`` (else
  :data:`~fdi_repro.isolate.influence_matrix.UNKNOWN`).

``Sigma`` is nearly singular in one direction (the fifth eigenvalue of the paper's PCA, the
closed-loop unit static gain that integral action enforces): its inverse is taken on the
eigen-directions holding all but ``1e-9`` of the variance (a pseudo-inverse), so that a
transient away from unit static gain is not an infinitely significant deviation.

The templates of the paper's scheme are fitted to its nominal model by
:func:`fdi_repro.schemes.mahalanobis.fit_gaussian_templates`, and the registry's
``mahalanobis`` scheme (:class:`fdi_repro.schemes.paper.scheme.PaperScheme` with
``isolation="mahalanobis"``) replaces only the isolation of the paper's scheme with this one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

from .._validate import as_finite_array, check_positive, check_probability
from .influence_matrix import UNKNOWN

__all__ = ["GaussianTemplates", "mahalanobis_glr", "mahalanobis_isolation"]


@dataclass(frozen=True, eq=False)
class GaussianTemplates:
    """Nominal covariance of ``theta(k)`` (as a pseudo-inverse) and the fault directions.

    Attributes
    ----------
    theta_nom : ndarray, shape (m,)
    precision : ndarray, shape (m, m)
        Pseudo-inverse of the nominal covariance.
    rank : int
        Directions kept in ``precision``.
    Omega : ndarray, shape (m, p)
    names : tuple of str
    """

    theta_nom: np.ndarray
    precision: np.ndarray
    rank: int
    Omega: np.ndarray
    names: tuple[str, ...]


def mahalanobis_glr(
    dtheta: ArrayLike, model: GaussianTemplates
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``Lambda_j``, ``Delta gamma_j*`` and ``D_j`` (each (..., p)) of ``dtheta`` (..., m)."""
    if not isinstance(model, GaussianTemplates):
        raise ValueError("model must be a GaussianTemplates")
    D = as_finite_array(dtheta, "dtheta")
    m = model.precision.shape[0]
    if D.ndim < 1 or D.shape[-1] != m:
        raise ValueError(f"dtheta must have shape (..., {m}), got {D.shape}")
    PO = model.precision @ model.Omega  # (m, p)
    q = np.einsum("jp,jp->p", model.Omega, PO)  # Omega^T P Omega
    proj = D @ PO  # (..., p)
    lam = proj**2 / (2.0 * q)
    total = np.einsum("...i,ij,...j->...", D, model.precision, D)
    return lam, proj / q, total[..., None] - 2.0 * lam


def mahalanobis_isolation(
    dtheta: ArrayLike,
    model: GaussianTemplates,
    active: ArrayLike | None = None,
    margin: float = 9.2,
    alpha: float = 1e-3,
    tolerance: float = 1.0,
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Isolation codes and magnitudes from the Mahalanobis GLR (see the module docstring).

    Parameters
    ----------
    dtheta : array_like, shape (..., m)
    model : GaussianTemplates
    active : array_like of bool, shape (...), optional
        Where to isolate (default everywhere); elsewhere code 0, magnitude NaN.
    margin : float
        Required ``Lambda_best - Lambda_other`` (default ``ln 1e4``).
    alpha : float
        Level of the chi-square test of ``D_best`` (``m - 1`` degrees of freedom).
    tolerance : float
        Multiplier of the chi-square quantile (>= 1 loosens the test).

    Returns
    -------
    code : ndarray of int64, shape (...)
        ``+-(j + 1)`` for template ``j``, 0 for none (not yet isolated, or inactive),
        :data:`~fdi_repro.isolate.influence_matrix.UNKNOWN` where no template explains ``dtheta``.
    magnitude : ndarray of float, shape (...)
        ``Delta gamma_j*`` of the named template; NaN where none is named.
    """
    check_positive(margin, "margin", allow_zero=True)
    check_probability(alpha, "alpha")
    check_positive(tolerance, "tolerance")
    lam, dg, res = mahalanobis_glr(dtheta, model)
    p = lam.shape[-1]
    best = np.argmax(lam, axis=-1)
    lb = np.take_along_axis(lam, best[..., None], -1)[..., 0]
    other = (
        np.where(np.arange(p) == best[..., None], -np.inf, lam).max(axis=-1) if p > 1 else 0 * lb
    )
    g = np.take_along_axis(dg, best[..., None], -1)[..., 0]
    d = np.take_along_axis(res, best[..., None], -1)[..., 0]
    limit = tolerance * stats.chi2.isf(alpha, max(model.rank - 1, 1))
    code = np.where(g > 0, best + 1, -(best + 1)).astype(np.int64)
    code = np.where(lb - other >= margin, code, 0)
    code = np.where(d > limit, UNKNOWN, code)
    if active is not None:
        act = np.broadcast_to(np.asarray(active, dtype=bool), code.shape)
        code = np.where(act, code, 0)
    mag = np.where((code != 0) & (code != UNKNOWN), g, np.nan)
    return code, mag
