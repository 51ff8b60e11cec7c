"""Control limits of the PCA statistics of :mod:`fdi_repro.detect.pca` (paper Sec. II.D, eq. (7)).

* the T² limit of eq. (7) for one new observation (:func:`t2_factor`, :func:`t2_limit`), the
  paper's threshold built from its printed table value (:func:`t2_limit_paper`,
  :func:`f_table_lookup` finds the degrees of freedom and level that print it), the limit for the
  centroid of ``L`` independent observations (:func:`t2_limit_mean`) and the large-``n`` limit
  (:func:`t2_limit_chi2`);
* the Jackson–Mudholkar limit of the Q (SPE) statistic (:func:`q_limit_jackson_mudholkar`);
* the limits of the *window mean* of autocorrelated estimates: each score's variance factor
  (:func:`window_variance_factors`) and the Satterthwaite approximation of the weighted
  chi-square sums (:func:`t2_limit_window`, :func:`q_limit_window`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

from .._validate import (
    as_finite_array,
    as_real_array,
    check_int,
    check_positive,
    check_probability,
)
from .pca import PCAModel

__all__ = [
    "t2_factor",
    "t2_limit",
    "t2_limit_paper",
    "t2_limit_mean",
    "t2_limit_chi2",
    "f_table_lookup",
    "q_limit_jackson_mudholkar",
    "window_variance_factors",
    "t2_limit_window",
    "q_limit_window",
]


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
    lam = as_real_array(eigenvalues, "eigenvalues")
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


def _satterthwaite(w: np.ndarray, alpha: float) -> float:
    """Upper-alpha quantile of ``sum_i w_i chi2_1`` by Satterthwaite's ``g chi2_h`` match of the
    first two moments (``g = sum w^2 / sum w``, ``h = (sum w)^2 / sum w^2``); ``w`` the float
    window factors of :func:`window_variance_factors`."""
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
