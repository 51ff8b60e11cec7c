"""ARX(na, nb, nk) models, paper section II.A, eq. (1).

``A(q^-1) y(k) = q^-nk B(q^-1) u(k) + e(k)`` with ``A = 1 + a1 q^-1 + ... + a_na q^-na`` and
``B = b0 + b1 q^-1 + ... + b_(nb-1) q^-(nb-1)``, so that ``y(k) = phi(k)^T theta + e(k)`` with

    theta  = [a1 .. a_na, b0 .. b_(nb-1)]                                   (eq. 1, 2)
    phi(k) = [-y(k-1) .. -y(k-na), u(k-nk) .. u(k-nk-nb+1)]

Note the minus signs on the output lags: they make ``a_i`` the coefficients of ``A`` itself.
In the paper's closed-loop use (III.B) the "input" ``u`` is the reference ``r(k)`` and the
output is ``y(k)``: ARX(3, 2, 6), five parameters.

All functions accept a leading batch axis: ``y, u`` of shape ``(..., K)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import as_finite_array, check_int, check_positive

if TYPE_CHECKING:  # python-control takes seconds to import: only arx_tf needs it
    import control

__all__ = [
    "ARXOrder",
    "regressor_matrix",
    "fit_arx",
    "predict_arx",
    "simulate_arx",
    "arx_tf",
    "fit_quality",
]


@dataclass(frozen=True)
class ARXOrder:
    """Structure ``ARX(na, nb, nk)`` of eq. (1) (paper III.B: na = 3, nb = 2, nk = 6).

    Parameters
    ----------
    na : int
        Order of ``A`` (number of output lags), ``>= 0``.
    nb : int
        Number of ``B`` coefficients, ``>= 1``.
    nk : int
        Pure delay in samples, ``>= 0``.
    """

    na: int = 3
    nb: int = 2
    nk: int = 6

    def __post_init__(self) -> None:
        check_int(self.na, "na", minimum=0)
        check_int(self.nb, "nb", minimum=1)
        check_int(self.nk, "nk", minimum=0)

    @property
    def n_params(self) -> int:
        """``m = na + nb``."""
        return self.na + self.nb

    @property
    def start(self) -> int:
        """First sample ``k`` whose regressor uses no pre-sample value: ``max(na, nk + nb - 1)``."""
        return max(self.na, self.nk + self.nb - 1)

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names ``("a1", .., "b0", ..)``."""
        return tuple(f"a{i + 1}" for i in range(self.na)) + tuple(f"b{j}" for j in range(self.nb))


def _check_io(
    y: ArrayLike, u: ArrayLike, order: ARXOrder, min_extra: int = 1
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    if not isinstance(order, ARXOrder):
        raise ValueError(f"order must be an ARXOrder, got {type(order).__name__}")
    y = as_finite_array(y, "y")
    u = as_finite_array(u, "u")
    if y.ndim == 0 or y.shape != u.shape:
        raise ValueError(f"y and u must have the same shape (..., K), got {y.shape} and {u.shape}")
    need = order.start + min_extra
    if y.shape[-1] < need:
        raise ValueError(
            f"y is too short: ARX{(order.na, order.nb, order.nk)} needs at least "
            f"{need} samples, got {y.shape[-1]}"
        )
    return y, u


def regressor_matrix(y: ArrayLike, u: ArrayLike, order: ARXOrder) -> NDArray[np.float64]:
    """Regressors ``phi(k)`` of eq. (1) for every sample.

    Parameters
    ----------
    y, u : array_like, shape (..., K)
        Output and input records.
    order : ARXOrder

    Returns
    -------
    Phi : ndarray, shape (..., K, na + nb)
        Row ``k`` is ``phi(k)``; pre-sample values (``k - i < 0``) are taken as zero, so rows
        ``k < order.start`` are incomplete and estimators start at ``order.start``.
    """
    y, u = _check_io(y, u, order, min_extra=0)
    K = y.shape[-1]
    Phi = np.zeros(y.shape + (order.n_params,))
    for i in range(1, order.na + 1):
        Phi[..., i:, i - 1] = -y[..., : K - i]
    for j in range(order.nb):
        lag = order.nk + j
        if lag < K:
            Phi[..., lag:, order.na + j] = u[..., : K - lag]
    return Phi


def fit_arx(
    y: ArrayLike, u: ArrayLike, order: ARXOrder, start: int | None = None
) -> NDArray[np.float64]:
    """Batch least-squares estimate of ``theta`` (eq. 1), one per leading batch index.

    Parameters
    ----------
    y, u : array_like, shape (..., K)
    order : ARXOrder
    start : int, optional
        First sample used (default ``order.start``; smaller values use zero pre-samples).

    Returns
    -------
    theta : ndarray, shape (..., na + nb)
    """
    y, u = _check_io(y, u, order, min_extra=1)
    k0 = order.start if start is None else check_int(start, "start", minimum=0)
    m = order.n_params
    if y.shape[-1] - k0 < m:
        raise ValueError(f"y is too short: {y.shape[-1] - k0} usable samples for {m} parameters")
    Phi = regressor_matrix(y, u, order)[..., k0:, :]
    Y = y[..., k0:]
    flatP = Phi.reshape(-1, Phi.shape[-2], m)
    flatY = Y.reshape(-1, Y.shape[-1])
    theta = np.empty((flatP.shape[0], m))
    for i in range(flatP.shape[0]):  # lstsq (QR/SVD) rather than normal equations: closed-loop
        theta[i] = np.linalg.lstsq(flatP[i], flatY[i], rcond=None)[0]  # regressors are collinear
    return theta.reshape(y.shape[:-1] + (m,))


def predict_arx(
    theta: ArrayLike, y: ArrayLike, u: ArrayLike, order: ARXOrder
) -> NDArray[np.float64]:
    """One-step-ahead prediction ``y_hat(k) = phi(k)^T theta``, shape ``(..., K)``.

    ``theta`` may be ``(..., m)`` (one model per record) or ``(..., K, m)`` (time-varying,
    e.g. RLS estimates: use ``theta(k-1)`` to predict ``y(k)`` honestly).
    """
    y, u = _check_io(y, u, order, min_extra=0)
    theta = as_finite_array(theta, "theta")
    if theta.shape[-1] != order.n_params:
        raise ValueError(f"theta must have {order.n_params} parameters, got shape {theta.shape}")
    Phi = regressor_matrix(y, u, order)
    if theta.ndim == Phi.ndim:
        return np.einsum("...km,...km->...k", Phi, theta)
    return np.einsum("...km,...m->...k", Phi, theta)


def simulate_arx(
    theta: ArrayLike, u: ArrayLike, order: ARXOrder, y0: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Free-run (noise-free) simulation of an ARX model driven by ``u``.

    Parameters
    ----------
    theta : array_like, shape (m,)
    u : array_like, shape (K,)
    order : ARXOrder
    y0 : array_like, shape (na,), optional
        Initial outputs ``y(0) .. y(na-1)`` (default: zeros); inputs before ``k = 0`` are zero.

    Returns
    -------
    y : ndarray, shape (K,)
    """
    if not isinstance(order, ARXOrder):
        raise ValueError(f"order must be an ARXOrder, got {type(order).__name__}")
    theta = as_finite_array(theta, "theta", ndim=1)
    if theta.shape[0] != order.n_params:
        raise ValueError(f"theta must have {order.n_params} parameters, got {theta.shape[0]}")
    u = as_finite_array(u, "u", ndim=1, min_len=1)
    a, b = theta[: order.na], theta[order.na :]
    K = u.shape[0]
    y = np.zeros(K)
    if y0 is not None:
        y0 = as_finite_array(y0, "y0", ndim=1)
        if y0.shape[0] != order.na:
            raise ValueError(f"y0 must have na = {order.na} values, got {y0.shape[0]}")
        y[: min(order.na, K)] = y0[: min(order.na, K)]
    for k in range(order.na if y0 is not None else 0, K):
        acc = 0.0
        for i in range(1, order.na + 1):
            if k - i >= 0:
                acc -= a[i - 1] * y[k - i]
        for j in range(order.nb):
            lag = k - order.nk - j
            if lag >= 0:
                acc += b[j] * u[lag]
        y[k] = acc
    return y


def arx_tf(theta: ArrayLike, order: ARXOrder, Ts: float) -> control.TransferFunction:
    """Discrete transfer function ``q^-nk B(q^-1) / A(q^-1)`` of an ARX model (python-control)."""
    theta = as_finite_array(theta, "theta", ndim=1)
    if theta.shape[0] != order.n_params:
        raise ValueError(f"theta must have {order.n_params} parameters, got {theta.shape[0]}")
    Ts = check_positive(Ts, "Ts")
    n = max(order.na, order.nk + order.nb - 1)
    den = np.zeros(n + 1)
    den[0] = 1.0
    den[1 : order.na + 1] = theta[: order.na]
    num = np.zeros(n + 1)
    num[order.nk : order.nk + order.nb] = theta[order.na :]
    import control

    return control.tf(num, den, Ts)


def fit_quality(y: ArrayLike, y_hat: ArrayLike) -> float:
    """Normalised fit ``100 (1 - ||y - y_hat|| / ||y - mean(y)||)`` [%] (Ljung's FIT)."""
    y = as_finite_array(y, "y")
    y_hat = as_finite_array(y_hat, "y_hat")
    if y.shape != y_hat.shape:
        raise ValueError(f"y and y_hat must have the same shape, got {y.shape} and {y_hat.shape}")
    return float(100.0 * (1.0 - np.linalg.norm(y - y_hat) / np.linalg.norm(y - y.mean())))
