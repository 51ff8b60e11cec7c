"""Static PCA on ARX parameter vectors and its T² thresholds (paper Sec. II.D, eq. (3)-(7)).

A nominal PCA model is fitted off-line to ``n`` samples of the ARX parameter vector
``theta(k)`` (``m`` parameters) recorded in the nominal region:

* eq. (3): data matrix ``X`` of shape ``(n, m)``;
* eq. (4): each column standardised, ``x_i = (d_i - mu_i) / sigma_i``;
* eq. (5): correlation matrix ``S = X^T X / (n - 1) = V Lambda V^T`` (SVD);
* the number ``a`` of retained components is chosen by the percent-variance test;
* eq. (6): scores ``T = X P`` with ``P`` the first ``a`` columns of ``V``;
* eq. (7): elliptical confidence region ``sum_i t_i^2 / lambda_i <= T^2_alpha``.

All quantities are dimensionless: ARX parameters carry the units of the normalised signals
(the paper normalises every signal to [0, 1]) and the standardised data are unit-free.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

from ._engine import window as _window
from ._validate import as_finite_array, check_int, check_positive, check_probability

__all__ = [
    "PCAModel",
    "fit_pca",
    "select_n_components",
    "t2_factor",
    "t2_limit",
    "t2_limit_paper",
    "t2_limit_mean",
    "t2_limit_chi2",
    "f_table_lookup",
    "q_limit_jackson_mudholkar",
    "spe",
    "window_variance_factors",
    "t2_limit_window",
    "q_limit_window",
]

_EPS = np.finfo(float).eps


def _readonly(x: np.ndarray) -> np.ndarray:
    arr = np.array(x, dtype=float, copy=True)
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
        On NaN/inf, too few samples, a constant parameter (zero standard deviation makes the
        scaling of eq. (4) singular) or an invalid ``n_components``/``variance``.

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

    mean = arr.mean(axis=0)
    scale = arr.std(axis=0, ddof=1)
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
    # deterministic signs: largest-|.| entry of every column positive (first on ties)
    idx = np.argmax(np.abs(vec), axis=0)
    signs = np.sign(vec[idx, np.arange(m)])
    signs[signs == 0] = 1.0
    vec *= signs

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


# ---------------------------------------------------------------------- thresholds
def _check_a_n(a, n) -> tuple[int, int]:
    a = check_int(a, "a", minimum=1)
    n = check_int(n, "n")
    if n <= a:
        raise ValueError(f"n must be > a = {a}, got {n}")
    return a, n


def t2_factor(a: int, n: int) -> float:
    """Factor ``a (n-1)(n+1) / (n (n-a))`` multiplying ``F_alpha(a, n-a)`` in eq. (7).

    Parameters
    ----------
    a : int
        Number of retained components, >= 1.
    n : int
        Number of samples of the model, > a.
    """
    a, n = _check_a_n(a, n)
    return a * (n - 1) * (n + 1) / (n * (n - a))


def t2_limit(a: int, n: int, alpha: float, gain: float = 1.0) -> float:
    """Eq. (7) limit for one new observation: ``a(n-1)(n+1)/(n(n-a)) F_alpha(a, n-a)``.

    Parameters
    ----------
    a : int
        Number of retained components, >= 1.
    n : int
        Number of nominal samples used to build the model, > a.
    alpha : float in (0, 1)
        Significance level; ``F_alpha`` is the upper-``alpha`` quantile,
        ``scipy.stats.f.ppf(1 - alpha, a, n - a)``.
    gain : float > 0
        Multiplier applied to the limit (the paper uses 1.2 "to reduce the false alarm rate").

    Returns
    -------
    float
        ``gain * T^2_alpha``.

    Notes
    -----
    This is the prediction limit for a single future observation independent of the ``n``
    training samples (Jackson 2003, ref. [8]); it equals :func:`t2_limit_mean` with ``L = 1``.
    """
    a, n = _check_a_n(a, n)
    alpha = check_probability(alpha, "alpha")
    gain = check_positive(gain, "gain")
    return gain * t2_factor(a, n) * float(stats.f.ppf(1.0 - alpha, a, n - a))


def t2_limit_paper(
    F: float = 12.97, gain: float = 1.2, a: int = 2, n: int = 15, apply_factor: bool = True
) -> float:
    """The paper's threshold, built from its printed table value ``F = 12.97`` (Sec. III.C).

    The paper states that ``F_alpha(a, n-a) = 12.97`` was read from an F table for
    ``n = L = 15`` and ``a = 2`` and "multiplied by a gain (1.2)".  It does not say whether the
    eq. (7) factor ``a(n-1)(n+1)/(n(n-a))`` was then applied, so both readings are provided:

    * ``apply_factor=True``: ``gain * F * a(n-1)(n+1)/(n(n-a))``; with the defaults the factor
      is 448/195 = 2.297 and the limit is about 35.76;
    * ``apply_factor=False``: ``gain * F``, i.e. 15.564 with the defaults.

    Parameters
    ----------
    F : float > 0
        Printed F-table value.
    gain : float > 0
        Gain (paper: 1.2).
    a : int
        Number of components (paper: 2).
    n : int
        Sample count used in the factor (paper: ``n = L = 15``).
    apply_factor : bool
        Whether to apply the eq. (7) factor.

    Returns
    -------
    float
        Threshold on the centroid statistic ``cd``.

    See Also
    --------
    f_table_lookup : 12.97 is in fact ``F_0.001(2, 12)``, not ``F_alpha(2, 13)``.
    """
    F = check_positive(F, "F")
    gain = check_positive(gain, "gain")
    a, n = _check_a_n(a, n)
    if not isinstance(apply_factor, (bool, np.bool_)):
        raise ValueError(f"apply_factor must be a bool, got {apply_factor!r}")
    return gain * F * (t2_factor(a, n) if apply_factor else 1.0)


def t2_limit_mean(a: int, n: int, L: int, alpha: float, gain: float = 1.0) -> float:
    """Limit for the T² of the centroid of ``L`` new independent observations.

    Let the model be estimated from ``n`` i.i.d. nominal samples (mean ``mu_hat``,
    covariance ``S`` in the ``a``-dimensional scores space), and let ``c`` be the mean of
    ``L`` new observations, independent of the training data and of each other, from the same
    Gaussian distribution.  Then ``c - mu_hat ~ N(0, Sigma (1/L + 1/n))``, independent of
    ``(n-1) S ~ Wishart(Sigma, n-1)``, so the two-sample Hotelling statistic

    ``nL/(n+L) * (c - mu_hat)^T S^-1 (c - mu_hat) ~ a(n-1)/(n-a) F(a, n-a)``.

    Hence the centroid statistic ``cd = sum_i c_i^2 / lambda_i`` (scores are centred on
    ``mu_hat``, with covariance ``diag(lambda)``) has the limit

    ``T^2_alpha,L = (n+L)/(n L) * a(n-1)/(n-a) * F_alpha(a, n-a)``.

    For ``L = 1`` this is eq. (7); for ``n -> inf`` it tends to ``chi2_alpha(a) / L``.

    Parameters
    ----------
    a : int
        Number of retained components, >= 1.
    n : int
        Number of samples of the nominal model, > a.
    L : int
        Sliding-window length (number of averaged observations), >= 1.
    alpha : float in (0, 1)
        Significance level (false-alarm probability per independent window).
    gain : float > 0
        Multiplier of the limit.

    Returns
    -------
    float

    Notes
    -----
    * Exact when ``a = m`` (the T² on all standardised components equals Hotelling's T² on
      the raw parameters); for ``a < m`` the retained directions are themselves estimated from
      the data, and the formula is the usual approximation of the PCA literature.
    * The derivation assumes the ``L`` vectors of a window are independent.  RLS parameter
      estimates are strongly autocorrelated (memory horizon of tens to hundreds of samples),
      so the variance of their window mean is much larger than ``Sigma / L``: this limit is
      optimistic (too low) for RLS data, which is consistent with the paper's remark that the
      threshold had to be raised above the F-table value.
    """
    a, n = _check_a_n(a, n)
    L = check_int(L, "L", minimum=1)
    alpha = check_probability(alpha, "alpha")
    gain = check_positive(gain, "gain")
    fq = float(stats.f.ppf(1.0 - alpha, a, n - a))
    return gain * (n + L) / (n * L) * a * (n - 1) / (n - a) * fq


def t2_limit_chi2(a: int, alpha: float) -> float:
    """Large-``n`` limit for a single observation: ``chi2_alpha(a)``.

    Parameters
    ----------
    a : int
        Number of retained components, >= 1.
    alpha : float in (0, 1)
        Significance level.

    Returns
    -------
    float
        ``scipy.stats.chi2.ppf(1 - alpha, a)``; the ``n -> inf`` limit of eq. (7).
    """
    a = check_int(a, "a", minimum=1)
    alpha = check_probability(alpha, "alpha")
    return float(stats.chi2.ppf(1.0 - alpha, a))


def f_table_lookup(
    value: float = 12.97,
    a: int | None = 2,
    alphas: Iterable[float] = (0.1, 0.05, 0.025, 0.01, 0.005, 0.001),
    dfs: Iterable[int] = range(2, 101),
    tol: float = 0.01,
) -> list[tuple[float, int, int, float]]:
    """Find which F-table entries ``F_alpha(df1, df2)`` match a printed value.

    Parameters
    ----------
    value : float > 0
        Printed table value (paper: 12.97).
    a : int or None
        Numerator degrees of freedom ``df1``; if None, ``df1`` also runs over ``dfs``.
    alphas : iterable of float in (0, 1)
        Significance levels of a usual F table.
    dfs : iterable of int >= 1
        Denominator degrees of freedom to scan.
    tol : float > 0
        Absolute matching tolerance (0.01: the table is printed to two decimals).

    Returns
    -------
    list of (alpha, df1, df2, F)
        Matching entries, ``F = scipy.stats.f.ppf(1 - alpha, df1, df2)``.

    Notes
    -----
    Finding: with ``a = 2`` the only match is ``F_0.001(2, 12) = 12.974``, i.e. ``alpha =
    0.001`` with denominator ``n - a - 1 = 12`` for ``n = 15`` (or ``n - a`` with ``n = 14``).
    The paper's stated ``n = L = 15``, ``a = 2`` would give ``F_0.001(2, 13) = 12.31``.
    Scanning ``df1`` too (``a=None``) adds ``F_0.001(1, 34) = 12.965``, which does not fit the
    paper's ``a = 2``.
    """
    value = check_positive(value, "value")
    tol = check_positive(tol, "tol")
    alist = [check_probability(x, "alphas") for x in alphas]
    dlist = [check_int(d, "dfs", minimum=1) for d in dfs]
    if not alist:
        raise ValueError("alphas must not be empty")
    if not dlist:
        raise ValueError("dfs must not be empty")
    d1list = dlist if a is None else [check_int(a, "a", minimum=1)]
    al = np.asarray(alist)[:, None, None]
    d1 = np.asarray(d1list)[None, :, None]
    d2 = np.asarray(dlist)[None, None, :]
    fv = stats.f.ppf(1.0 - al, d1, d2)
    hits = np.argwhere(np.abs(fv - value) <= tol)
    return [(alist[i], d1list[j], dlist[k], float(fv[i, j, k])) for i, j, k in hits]


# ---------------------------------------------------------------------- Q (SPE) statistic
def q_limit_jackson_mudholkar(eigenvalues, a: int, alpha: float, gain: float = 1.0) -> float:
    """Jackson–Mudholkar limit of the Q (SPE) statistic of a PCA model with ``a`` components.

    ``theta_i = sum_{j > a} lambda_j^i`` (i = 1, 2, 3), ``h0 = 1 - 2 theta_1 theta_3 /
    (3 theta_2^2)``, ``c`` the standard normal upper-``alpha`` quantile::

        Q_alpha = theta_1 [c sqrt(2 theta_2 h0^2) / theta_1 + 1
                           + theta_2 h0 (h0 - 1) / theta_1^2]^(1/h0)

    (Jackson & Mudholkar 1979; Jackson 2003, the paper's ref. [8]), times ``gain``.

    Parameters
    ----------
    eigenvalues : array_like, shape (m,)
        Eigenvalues of the correlation matrix, descending.
    a : int
        Retained components, ``1 <= a < m``.
    alpha : float in (0, 1)
    gain : float > 0
    """
    lam = np.asarray(eigenvalues, dtype=float)
    if lam.ndim != 1 or np.any(~np.isfinite(lam)) or np.any(lam < 0):
        raise ValueError("eigenvalues must be a finite, non-negative 1-D array")
    a = check_int(a, "a", minimum=1)
    if a >= lam.size:
        raise ValueError(f"a must be < m = {lam.size} (no residual space), got {a}")
    alpha = check_probability(alpha, "alpha")
    gain = check_positive(gain, "gain")
    res = lam[a:]
    t1, t2, t3 = (float(np.sum(res**i)) for i in (1, 2, 3))
    if not t1 > 0:
        raise ValueError("eigenvalues: the residual eigenvalues are all zero")
    h0 = 1.0 - 2.0 * t1 * t3 / (3.0 * t2**2)
    c = float(stats.norm.ppf(1.0 - alpha))
    base = c * math.sqrt(2.0 * t2 * h0**2) / t1 + 1.0 + t2 * h0 * (h0 - 1.0) / t1**2
    return gain * t1 * base ** (1.0 / h0)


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


# ---------------------------------------------------------------------- limits of the window mean
def window_variance_factors(series: ArrayLike, L: int) -> np.ndarray:
    """Variance of the mean of ``L`` consecutive samples relative to one sample, per column.

    ``c = (1/L) [1 + 2 sum_{h=1}^{L-1} (1 - h/L) rho(h)]`` with ``rho`` the sample
    autocorrelation of each column of a contiguous series: ``1/L`` for white samples, close to 1
    for samples that hardly change within the window (the RLS estimates, whose memory is
    hundreds of samples long).

    Parameters
    ----------
    series : array_like, shape (n, c)
        A contiguous time series (rows are consecutive samples), ``n > 2 L``.
    L : int >= 1
        Window length.

    Returns
    -------
    ndarray, shape (c,), in ``(0, 1]``
    """
    x = as_finite_array(series, "series", ndim=2)
    L = check_int(L, "L", minimum=1)
    n = x.shape[0]
    if n <= 2 * L:
        raise ValueError(f"series is too short: {n} samples for a window of {L}")
    x = x - x.mean(axis=0)
    var = np.mean(x * x, axis=0)
    if np.any(var <= 0):
        raise ValueError("series has a constant column: no autocorrelation to estimate")
    acc = np.ones(x.shape[1])
    for h in range(1, L):
        rho = np.mean(x[h:] * x[:-h], axis=0) * (n / (n - h)) / var
        acc += 2.0 * (1.0 - h / L) * rho
    return np.clip(acc / L, 1e-12, 1.0)


def _satterthwaite(weights: np.ndarray, alpha: float) -> float:
    """Upper-alpha quantile of ``sum_i w_i chi2_1`` by Satterthwaite's ``g chi2_h`` match of the
    first two moments (``g = sum w^2 / sum w``, ``h = (sum w)^2 / sum w^2``)."""
    w = np.asarray(weights, dtype=float)
    g = float(np.sum(w * w) / np.sum(w))
    h = float(np.sum(w) ** 2 / np.sum(w * w))
    return g * float(stats.chi2.ppf(1.0 - alpha, h))


def t2_limit_window(
    model: PCAModel, series: ArrayLike, L: int, alpha: float, gain: float = 1.0
) -> float:
    """Limit of the detector's statistic itself: the T^2 of the mean of ``L`` consecutive
    projected vectors (left side of eq. (7) applied to the window centroid).

    With score ``i`` of variance ``lambda_i`` and window factor ``c_i``
    (:func:`window_variance_factors`, estimated on the nominal series), the centroid's T^2 is
    ``sum_i c_i chi2_1`` for Gaussian scores; its upper-``alpha`` quantile is taken by
    Satterthwaite's approximation, times ``gain``.  Independent samples give ``chi2_alpha(a)/L``
    (the ``"mean"`` limit's large-``n`` value); samples that do not change within the window
    give ``chi2_alpha(a)``, the single-observation limit.

    Parameters
    ----------
    model : PCAModel
    series : array_like, shape (n, m)
        Contiguous nominal samples (e.g. ``NominalModel.samples`` of one training run).
    L : int
        Window length (15).
    alpha : float in (0, 1)
    gain : float > 0
    """
    if not isinstance(model, PCAModel):
        raise ValueError(f"model must be a PCAModel, got {type(model).__name__}")
    L = check_int(L, "L", minimum=1)
    alpha = check_probability(alpha, "alpha")
    gain = check_positive(gain, "gain")
    c = window_variance_factors(model.transform(series), L)
    return gain * _satterthwaite(c, alpha)


def q_limit_window(
    model: PCAModel, series: ArrayLike, L: int, alpha: float, gain: float = 1.0
) -> float:
    """Limit of the Q statistic of the window mean: Jackson–Mudholkar
    (:func:`q_limit_jackson_mudholkar`) with each residual eigenvalue ``lambda_j`` scaled by the
    window factor ``c_j`` of its residual component (:func:`window_variance_factors`), i.e. for
    ``Q(x_bar) = sum_{j > a} lambda_j c_j chi2_1``.

    Parameters are those of :func:`t2_limit_window`.
    """
    if not isinstance(model, PCAModel):
        raise ValueError(f"model must be a PCAModel, got {type(model).__name__}")
    L = check_int(L, "L", minimum=1)
    a = model.n_components
    if a >= model.n_features:
        raise ValueError("model: no residual space (a = m)")
    x = model.standardize(series)
    res = x @ model.eigenvectors[:, a:]
    c = window_variance_factors(res, L)
    lam = np.concatenate([model.eigenvalues[:a], model.eigenvalues[a:] * c])
    return q_limit_jackson_mudholkar(lam, a, alpha, gain)
