"""Sequential change detection on residuals: log-likelihood ratios, CUSUM, alarm episodes.

Basseville & Nikiforov, *Detection of Abrupt Changes* (1993), ch. 2: for independent
observations with density ``p0`` before and ``p1`` after an unknown change time, Page's CUSUM

    g(k) = max(0, g(k-1) + s(k)),      s(k) = ln p1(x_k) / p0(x_k)

alarms at the first ``k`` with ``g(k) >= h``.  It is the generalised likelihood ratio over the
change time, and ``argmax`` of that ratio — one sample after the last zero of ``g`` — estimates
the change time.  Two facts fix the threshold and say what it costs (Lorden 1971; Basseville &
Nikiforov eq. 2.2.35 and sec. 5.2):

* mean time between false alarms ``ARL0 >= exp(h)`` samples (Lorden's bound), so
  ``h = ln(ARL0)`` guarantees a false-alarm rate below ``1 / ARL0`` per sample;
* mean detection delay ``~ h / K`` samples for a change of Kullback–Leibler information ``K``
  per sample (Wald's approximation), so a large change is detected within a few samples.

Two log-likelihood ratios are used by the diagnosis:

* :func:`variance_llr` — a white Gaussian residual whose variance grows from ``sigma^2`` to
  ``rho sigma^2`` (any plant fault increases the energy of the output-error residual);
* :func:`signature_llr` — a residual ``eps(k) = Delta psi(k) + noise`` with a known signature
  ``psi`` and a change of magnitude ``+-delta`` (the controller parity residual under a
  ``Kp`` fault), one statistic per sign.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._engine.sequential import cusum_kernel, episodes_kernel
from .._validate import as_finite_array, check_int, check_positive

__all__ = [
    "variance_llr",
    "signature_llr",
    "lorden_threshold",
    "cusum",
    "alarm_episodes",
    "cusum_delay",
]


def _as_2d(x: ArrayLike, name: str) -> NDArray[np.float64]:
    a = as_finite_array(x, name)
    if a.ndim != 2:
        raise ValueError(f"{name} must have shape (N, K), got {a.shape}")
    return np.ascontiguousarray(a)


def variance_llr(z: ArrayLike, rho: float) -> NDArray[np.float64]:
    """Log-likelihood ratio of ``N(0, rho)`` against ``N(0, 1)`` for standardised residuals.

    ``s = ((1 - 1/rho) z^2 - ln rho) / 2``; its mean is ``(1 - 1/rho - ln rho) / 2 < 0``
    under ``N(0, 1)`` and grows with ``z^2`` after a change.

    Parameters
    ----------
    z : array_like
        Residual divided by its nominal standard deviation.
    rho : float > 1
        Variance ratio the test is tuned to.
    """
    z = as_finite_array(z, "z")
    rho = check_positive(rho, "rho")
    if rho <= 1.0:
        raise ValueError(f"rho must be > 1, got {rho!r}")
    return 0.5 * ((1.0 - 1.0 / rho) * z * z - math.log(rho))


def signature_llr(
    eps: ArrayLike, psi: ArrayLike, delta: float, sigma: float, valid: ArrayLike | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Log-likelihood ratios of ``eps = +-delta psi + N(0, sigma^2)`` against
    ``eps = N(0, sigma^2)``.

    ``s_+- = (+-delta psi eps - delta^2 psi^2 / 2) / sigma^2``; 0 where ``valid`` is False.

    Returns
    -------
    s_plus, s_minus : ndarray, shape of ``eps``
    """
    eps = as_finite_array(eps, "eps")
    psi = as_finite_array(psi, "psi")
    if psi.shape != eps.shape:
        raise ValueError(f"psi must have the shape of eps {eps.shape}, got {psi.shape}")
    delta = check_positive(delta, "delta")
    sigma = check_positive(sigma, "sigma")
    quad = 0.5 * delta * delta * psi * psi
    lin = delta * psi * eps
    sp = (lin - quad) / sigma**2
    sm = (-lin - quad) / sigma**2
    if valid is not None:
        v = np.asarray(valid)
        if v.shape != eps.shape or v.dtype != bool:
            raise ValueError(f"valid must be a bool array of shape {eps.shape}")
        sp = np.where(v, sp, 0.0)
        sm = np.where(v, sm, 0.0)
    return sp, sm


def lorden_threshold(arl0: float) -> float:
    """CUSUM threshold ``h = ln(ARL0)`` that guarantees a mean time to false alarm >= ``ARL0``."""
    arl0 = check_positive(arl0, "arl0")
    if arl0 <= 1.0:
        raise ValueError(f"arl0 must be > 1 sample, got {arl0!r}")
    return math.log(arl0)


def cusum_delay(h: float, kl: float) -> float:
    """Wald's approximation ``h / K`` of the mean CUSUM detection delay [samples]."""
    return check_positive(h, "h") / check_positive(kl, "kl")


def cusum(llr: ArrayLike, start: int = 0) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Page's CUSUM of log-likelihood-ratio increments, per run.

    Parameters
    ----------
    llr : array_like, shape (N, K)
        Increments ``s(k)``.
    start : int
        First sample accumulated (earlier samples give ``g = 0``).

    Returns
    -------
    g : ndarray, shape (N, K)
    last_zero : ndarray of int64, shape (N, K)
        Last sample ``j <= k`` with ``g(j) = 0``: the change is estimated to act from ``j + 1``.
    """
    a = _as_2d(llr, "llr")
    start = check_int(start, "start", minimum=0)
    return cusum_kernel(a, start)


def alarm_episodes(
    stats: ArrayLike, thresholds: ArrayLike
) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.int64]]:
    """Alarm episodes of several CUSUM channels (see
    :func:`fdi_repro._engine.sequential.episodes_kernel`).

    Parameters
    ----------
    stats : array_like, shape (N, K, C)
        CUSUM statistics (>= 0) of ``C`` channels.
    thresholds : array_like, shape (C,)
        One threshold > 0 per channel.

    Returns
    -------
    fd, onset : ndarray of bool, shape (N, K)
        Alarm on; first sample of each episode.
    crossed : ndarray of int64, shape (N, K)
        Bit mask of the channels that reached their threshold within the current episode.
    """
    g = as_finite_array(stats, "stats")
    if g.ndim != 3:
        raise ValueError(f"stats must have shape (N, K, C), got {g.shape}")
    if np.any(g < 0):
        raise ValueError("stats must be >= 0 (CUSUM statistics)")
    thr = as_finite_array(thresholds, "thresholds", ndim=1)
    if thr.shape != (g.shape[2],) or np.any(thr <= 0):
        raise ValueError(f"thresholds must be {g.shape[2]} values > 0, got {thresholds!r}")
    if g.shape[2] > 62:
        raise ValueError("stats: at most 62 channels")
    return episodes_kernel(np.ascontiguousarray(g), np.ascontiguousarray(thr))
