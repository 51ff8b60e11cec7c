"""Static PCA on ARX parameter vectors (paper Sec. II.D, eqs. (3)-(6)).

A nominal PCA model is fitted off-line to ``n`` samples of the ARX parameter vector
``theta(k)`` (``m`` parameters) recorded in the nominal region:

* eq. (3): data matrix ``X`` of shape ``(n, m)``;
* eq. (4): each column standardised, ``x_i = (d_i - mu_i) / sigma_i``;
* eq. (5): correlation matrix ``S = X^T X / (n - 1) = V Lambda V^T`` (SVD);
* the number ``a`` of retained components is chosen by the percent-variance test;
* eq. (6): scores ``T = X P`` with ``P`` the first ``a`` columns of ``V``;
* eq. (7): elliptical confidence region ``sum_i t_i^2 / lambda_i <= T^2_alpha``, whose left-hand
  side is :meth:`PCAModel.t2` and whose limit ``T^2_alpha`` is in
  :mod:`fdi_repro.detect.limits`.

All quantities are dimensionless: ARX parameters carry the units of the normalised signals
(the paper normalises every signal to [0, 1]) and the standardised data are unit-free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._engine import window as _window
from .._validate import as_finite_array, check_int, check_probability

__all__ = ["PCAModel", "fit_pca", "select_n_components", "spe"]


_EPS = np.finfo(float).eps


def _readonly(x: np.ndarray) -> np.ndarray:
    """A read-only copy of a float array (every caller's comes from ``as_finite_array``)."""
    arr = x.copy()
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class PCAModel:
    """Nominal PCA model of the ARX parameters (paper eq. (3)-(7)); immutable.

    Parameters
    ----------
    mean : ndarray, shape (m,)
        Column means ``mu_i`` of the nominal parameter samples (eq. (4)).
    scale : ndarray, shape (m,)
        Column standard deviations ``sigma_i`` (``ddof=1``), all > 0 (eq. (4)).
    eigenvalues : ndarray, shape (m,)
        Eigenvalues ``lambda_1 >= ... >= lambda_m >= 0`` of the correlation matrix ``S``
        (eq. (5)); they sum to ``m`` (the "total unitary variance").
    eigenvectors : ndarray, shape (m, m)
        Orthonormal eigenvectors ``V`` of ``S``, one per column, in the order of
        ``eigenvalues``.  Sign convention: the component of largest magnitude in each column
        is positive (first one on ties), so the fit is deterministic.
    n_components : int
        Number ``a`` of retained principal components, ``1 <= a <= m``; ``lambda_a > 0``.
    n_samples : int
        Number ``n`` of nominal samples the model was estimated from (``n > a``).

    Notes
    -----
    Arrays are stored as read-only copies.  Equality is identity (``eq=False``), because
    element-wise array comparison has no single truth value.
    """

    mean: np.ndarray
    scale: np.ndarray
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    n_components: int
    n_samples: int

    def __post_init__(self) -> None:
        mean = as_finite_array(self.mean, "mean", ndim=1)
        m = mean.shape[0]
        if m < 1:
            raise ValueError("mean must have at least one element")
        scale = as_finite_array(self.scale, "scale", ndim=1)
        eig = as_finite_array(self.eigenvalues, "eigenvalues", ndim=1)
        vec = as_finite_array(self.eigenvectors, "eigenvectors", ndim=2)
        if scale.shape != (m,) or np.any(scale <= 0):
            raise ValueError(f"scale must have shape ({m},) and be > 0")
        if eig.shape != (m,) or np.any(eig < 0) or np.any(np.diff(eig) > 0):
            raise ValueError(f"eigenvalues must have shape ({m},), be >= 0 and descending")
        if vec.shape != (m, m):
            raise ValueError(f"eigenvectors must have shape ({m}, {m}), got {vec.shape}")
        a = check_int(self.n_components, "n_components", minimum=1)
        if a > m:
            raise ValueError(f"n_components must be <= m = {m}, got {a}")
        if not eig[a - 1] > 0:
            raise ValueError(
                f"n_components = {a} retains a zero eigenvalue "
                f"(lambda_{a} = {float(eig[a - 1])!r}); "
                "the T^2 statistic would divide by zero"
            )
        n = check_int(self.n_samples, "n_samples", minimum=a + 1)
        object.__setattr__(self, "mean", _readonly(mean))
        object.__setattr__(self, "scale", _readonly(scale))
        object.__setattr__(self, "eigenvalues", _readonly(eig))
        object.__setattr__(self, "eigenvectors", _readonly(vec))
        object.__setattr__(self, "n_components", a)
        object.__setattr__(self, "n_samples", n)

    # ------------------------------------------------------------------ properties
    @property
    def n_features(self) -> int:
        """Number ``m`` of ARX parameters."""
        return self.mean.shape[0]

    @property
    def loadings(self) -> np.ndarray:
        """Loading matrix ``P`` (first ``a`` columns of ``V``), shape ``(m, a)`` (eq. (6))."""
        return self.eigenvectors[:, : self.n_components]

    @property
    def explained_variance_ratio(self) -> np.ndarray:
        """``lambda_i / sum(lambda)``, shape ``(m,)``."""
        return self.eigenvalues / self.eigenvalues.sum()

    @property
    def cumulative_variance(self) -> np.ndarray:
        """Cumulative explained-variance ratio, shape ``(m,)`` (percent-variance test)."""
        return np.cumsum(self.explained_variance_ratio)

    # ------------------------------------------------------------------ methods
    def _check_theta(self, theta, name: str = "theta") -> np.ndarray:
        arr = as_finite_array(theta, name)
        m = self.n_features
        if arr.ndim < 1 or arr.shape[-1] != m:
            raise ValueError(f"{name} must have last dimension m = {m}, got shape {arr.shape}")
        return arr

    def standardize(self, theta: ArrayLike) -> np.ndarray:
        """Scale parameter vectors with the nominal mean and std (eq. (4)).

        Parameters
        ----------
        theta : array_like, shape (..., m)
            ARX parameter vectors.

        Returns
        -------
        ndarray, shape (..., m)
            ``(theta - mean) / scale`` (dimensionless).
        """
        arr = self._check_theta(theta)
        return (arr - self.mean) * (1.0 / self.scale)  # the detector kernel's arithmetic

    def transform(self, theta: ArrayLike) -> np.ndarray:
        """Project parameter vectors on the scores space, ``T = X P`` (eq. (6)).

        Parameters
        ----------
        theta : array_like, shape (..., m)
            ARX parameter vectors (not standardised).

        Returns
        -------
        ndarray, shape (..., a)
            Scores ``t_1 ... t_a``.
        """
        arr = self._check_theta(theta)
        flat = np.ascontiguousarray(arr.reshape(-1, self.n_features))
        out = np.empty((flat.shape[0], self.n_components))
        _window.scores_series(
            flat,
            np.ascontiguousarray(self.mean),
            1.0 / self.scale,
            np.ascontiguousarray(self.loadings),
            out,
        )
        return out.reshape(arr.shape[:-1] + (self.n_components,))

    def t2_from_scores(self, scores: ArrayLike) -> np.ndarray:
        """Hotelling statistic ``sum_{i<=a} t_i^2 / lambda_i`` (left side of eq. (7)).

        Parameters
        ----------
        scores : array_like, shape (..., a)
            Scores (or a centroid of scores).

        Returns
        -------
        ndarray, shape (...)
            The squared Mahalanobis distance from the origin of the scores space.
        """
        arr = as_finite_array(scores, "scores")
        a = self.n_components
        if arr.ndim < 1 or arr.shape[-1] != a:
            raise ValueError(f"scores must have last dimension a = {a}, got shape {arr.shape}")
        flat = np.ascontiguousarray(arr.reshape(-1, a))
        out = np.empty(flat.shape[0])
        _window.t2_series(flat, 1.0 / self.eigenvalues[:a], out)
        return out.reshape(arr.shape[:-1])[()]  # a float for a single vector

    def t2(self, theta: ArrayLike) -> np.ndarray:
        """T² of parameter vectors: :meth:`transform` then :meth:`t2_from_scores` (eq. (6)-(7)).

        Parameters
        ----------
        theta : array_like, shape (..., m)

        Returns
        -------
        ndarray, shape (...)
        """
        return self.t2_from_scores(self.transform(theta))


# ---------------------------------------------------------------------- fitting
def select_n_components(eigenvalues: ArrayLike, variance: float = 0.80) -> int:
    """Percent-variance test: smallest ``a`` whose cumulative variance ratio is ``>= variance``.

    Parameters
    ----------
    eigenvalues : array_like, shape (m,)
        Eigenvalues, descending, >= 0, not all zero.
    variance : float in (0, 1]
        Minimum fraction of the total variance to explain (paper: "greater than 80 %";
        the paper's eigenvalues give 0.886 for ``a = 2``).

    Returns
    -------
    int
        ``a`` in ``[1, m]``.
    """
    eig = as_finite_array(eigenvalues, "eigenvalues", ndim=1, min_len=1)
    if np.any(eig < 0) or not eig.sum() > 0 or np.any(np.diff(eig) > 0):
        raise ValueError("eigenvalues must be >= 0, descending and not all zero")
    v = check_probability(variance, "variance", open_high=False)
    cum = np.cumsum(eig) / eig.sum()
    # tolerance so that variance = 1 is reachable despite round-off in the cumulative sum
    a = int(np.searchsorted(cum, v - 1e-12, side="left")) + 1
    return min(a, eig.shape[0])


def fit_pca(theta: ArrayLike, n_components: int | None = None, variance: float = 0.80) -> PCAModel:
    """Fit the nominal PCA model to ARX parameter samples (eq. (3)-(6)).

    Parameters
    ----------
    theta : array_like, shape (n, m)
        ``n`` nominal parameter vectors (eq. (3)), ``n >= 3``, ``m >= 1``, finite, and no
        constant column.
    n_components : int, optional
        Number ``a`` of retained components, ``1 <= a <= m`` and ``a < n``.  If None, it is
        chosen by the percent-variance test (:func:`select_n_components`).
    variance : float in (0, 1]
        Threshold of the percent-variance test (used only if ``n_components`` is None).

    Returns
    -------
    PCAModel

    Raises
    ------
    ValueError
        On NaN/inf or complex values, too few samples, a constant parameter (zero standard
        deviation makes the scaling of eq. (4) singular), data whose mean or standard deviation
        overflows or whose variance underflows (rescale them), or an invalid
        ``n_components``/``variance``.

    Notes
    -----
    The eigen-decomposition of ``S = X^T X / (n-1)`` (eq. (5)) is obtained from the SVD of the
    standardised data ``X = U Sigma V^T``: ``Lambda = Sigma^2 / (n-1)``.  This is numerically
    better than forming ``S`` and gives the same ``V``.  When ``n < m`` the trailing
    ``m - n + 1`` (or more) eigenvalues are zero.
    """
    arr = as_finite_array(theta, "theta", ndim=2)
    n, m = arr.shape
    if n < 3:
        raise ValueError(f"theta needs at least 3 samples (rows), got {n}")
    if m < 1:
        raise ValueError("theta needs at least one parameter (column), got 0")
    v = check_probability(variance, "variance", open_high=False)

    with np.errstate(over="ignore", under="ignore"):  # refused below, by name
        mean = arr.mean(axis=0)
        scale = arr.std(axis=0, ddof=1)
    if not np.all(np.isfinite(scale) & np.isfinite(mean)):
        cols = np.flatnonzero(~(np.isfinite(scale) & np.isfinite(mean))).tolist()
        raise ValueError(
            f"theta is too large for floating point: the mean or standard deviation of "
            f"column(s) {cols} overflows; rescale theta"
        )
    tiny = (scale == 0) & (np.ptp(arr, axis=0) > 0)
    if np.any(tiny):
        raise ValueError(
            f"theta is too small for floating point: the variance of column(s) "
            f"{np.flatnonzero(tiny).tolist()} underflows to 0 although they vary; rescale theta"
        )
    const = (scale == 0) | (scale <= 1e3 * _EPS * np.abs(mean))
    if np.any(const):
        cols = np.flatnonzero(const).tolist()
        raise ValueError(
            f"theta has zero-variance (constant) column(s) {cols}: the scaling of eq. (4) "
            "divides by the standard deviation; drop the constant parameter(s)"
        )
    x = (arr - mean) / scale  # eq. (4)
    _, sv, vt = np.linalg.svd(x, full_matrices=n < m)  # eq. (5) via SVD of X
    eig = np.zeros(m)
    eig[: sv.shape[0]] = sv**2 / (n - 1)
    vec = vt.T.copy()
    # deterministic signs: largest-|.| entry of every column positive (first on ties); that
    # entry of a unit column is never 0, so its sign is +-1
    idx = np.argmax(np.abs(vec), axis=0)
    vec *= np.sign(vec[idx, np.arange(m)])

    if n_components is None:
        a = select_n_components(eig, v)
    else:
        a = check_int(n_components, "n_components", minimum=1)
        if a > m:
            raise ValueError(f"n_components must be <= m = {m}, got {a}")
    if a >= n:
        raise ValueError(f"n_components must be < n = {n} (number of samples), got {a}")
    if not eig[a - 1] > m * _EPS * eig[0]:
        raise ValueError(
            f"n_components = {a} retains a (numerically) zero eigenvalue "
            f"lambda_{a} = {eig[a - 1]:.3g}; choose fewer components"
        )
    return PCAModel(
        mean=mean, scale=scale, eigenvalues=eig, eigenvectors=vec, n_components=a, n_samples=n
    )


def spe(model: PCAModel, theta) -> np.ndarray:
    """Q (SPE) statistic: squared norm of the standardised ``theta`` outside the retained space.

    ``x = (theta - mean) / scale`` (eq. 4), ``Q = ||x - P P^T x||^2`` with ``P`` the loadings.

    Parameters
    ----------
    model : PCAModel
    theta : array_like, shape (..., m)

    Returns
    -------
    ndarray, shape (...)
    """
    x = model.standardize(theta)
    P = model.loadings
    r = x - (x @ P) @ P.T
    return np.sum(r * r, axis=-1)
