"""Output-error (OE) model of the plant side ``u -> y``: identification, simulation, residual.

The paper identifies the *closed loop* ``r -> y`` with an ARX model (eq. 1).  The controller
output ``u(k)`` is also known to the supervision computer (Fig. 1), so the plant can be modelled
on its own side.  Here the noise enters where the simulated loop puts it, on the sensor::

    y(k) = q^-nk B(q^-1) / F(q^-1) u(k) + v(k),      v white, variance sigma^2

an *output-error* model (Ljung, *System Identification*, 2nd ed., sec. 4.2;
Söderström & Stoica, paper ref. [13]).  ``F = 1 + f1 q^-1 + ... + f_nf q^-nf`` and
``B = b0 + ... + b_(nb-1) q^-(nb-1)``; the parameter vector ``theta = [f1 .. f_nf, b0 ..]`` has
the layout of :class:`fdi_repro.ident.arx.ARXOrder` (``na`` plays the role of ``nf``), so
:func:`fdi_repro.ident.arx.regressor_matrix` builds its regressors.

Why an output-error model and not ARX
-------------------------------------
An ARX fit treats ``v`` as an equation error ``A(q) v``.  With this loop's slow plant pole
(0.92 at ``Ts = 1/3`` s) that is a poor noise model: the ARX estimate of the plant is biased
and its one-step residual is coloured.  The OE *simulation residual*
``r0(k) = y(k) - yhat0(k)``, ``yhat0`` the nominal model driven by the measured ``u``, is
white with the sensor variance when the model is right (the simulated loop has no process
disturbance, so ``u`` determines the plant state), and a parametric plant fault shows in it at
its full size: an armature-resistance change of 10 % moves the operating point, and ``r0`` by
about 150 standard deviations.  A change of the controller (``Kp``) does not appear in it at
all, since the plant and the measured ``u`` are unchanged: ``r0`` is a *structured residual*
in Gertler's sense (paper ref. [6]), sensitive to plant faults only.

Identification: Steiglitz–McBride
---------------------------------
``theta`` is estimated by the Steiglitz–McBride iteration (Steiglitz & McBride 1965; Stoica &
Söderström 1981): ARX least squares on ``y`` and ``u`` prefiltered by ``1 / F_i`` of the
previous estimate, from the ARX estimate on, until the estimate stops moving.  For white
output noise its fixed point is consistent for the OE model.  The prefilters start at steady
state (the first sample held); since that sample carries noise, each iteration leaves out the
prefilter's start-up (ten time constants of the slowest pole of ``1 / F_i``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares
from scipy.signal import lfilter, lfilter_zi

from .._validate import as_finite_array, check_int, check_positive
from .arx import ARXOrder, _check_io, regressor_matrix

__all__ = ["PLANT_ORDER", "OEModel", "oe_filter", "oe_simulate", "steiglitz_mcbride", "fit_oe"]

#: Plant-side structure ``u -> y``: second-order motor (eq. 15, ZOH: two poles, two numerator
#: coefficients) and a pure delay of ``d + 1 = 6`` samples (loop delay ``d = 5`` plus the
#: zero-order hold), the same ``nk`` as the paper's closed-loop ARX(3, 2, 6).
PLANT_ORDER = ARXOrder(na=2, nb=2, nk=6)


def _polys(theta: np.ndarray, order: ARXOrder) -> tuple[np.ndarray, np.ndarray]:
    """``(b, a)`` coefficient arrays of ``q^-nk B / F`` for :func:`scipy.signal.lfilter`."""
    b = np.concatenate([np.zeros(order.nk), theta[order.na :]])
    a = np.concatenate([[1.0], theta[: order.na]])
    return b, a


def _check_theta(theta: ArrayLike, order: ARXOrder) -> NDArray[np.float64]:
    if not isinstance(order, ARXOrder):
        raise ValueError(f"order must be an ARXOrder, got {type(order).__name__}")
    th = as_finite_array(theta, "theta", ndim=1)
    if th.shape != (order.n_params,):
        raise ValueError(f"theta must have {order.n_params} parameters, got shape {th.shape}")
    return th


def oe_filter(
    b: ArrayLike, a: ArrayLike, x: ArrayLike, x0: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Filter ``x`` (..., K) by ``b / a`` along time, starting at a steady state.

    The filter state is initialised as if the input had been constant at ``x0`` forever
    (:func:`scipy.signal.lfilter_zi`); ``x0`` (shape ``x.shape[:-1]``) defaults to the first
    sample ``x[..., 0]``.  A record that starts at an operating point then produces no start-up
    transient.  ``a`` must describe a stable filter with ``a(1) != 0``.
    """
    x = as_finite_array(x, "x")
    if x.ndim < 1 or x.shape[-1] < 1:
        raise ValueError(f"x must have a time axis, got shape {x.shape}")
    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    level = x[..., :1] if x0 is None else as_finite_array(x0, "x0")[..., None]
    if level.shape != x.shape[:-1] + (1,):
        raise ValueError(f"x0 must have shape {x.shape[:-1]}, got {level.shape[:-1]}")
    n = max(b.size, a.size) - 1
    if n == 0:
        return lfilter(b, a, x, axis=-1)
    zi = lfilter_zi(b, a)
    return lfilter(b, a, x, axis=-1, zi=zi * level)[0]


def oe_simulate(
    theta: ArrayLike, u: ArrayLike, order: ARXOrder = PLANT_ORDER, y0: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Noise-free output ``yhat(k) = q^-nk B/F u(k)`` of an OE model, from steady state.

    Parameters
    ----------
    theta : array_like, shape (m,)
        ``[f1 .. f_nf, b0 .. b_(nb-1)]``.
    u : array_like, shape (..., K)
        Input records (the controller output of :class:`fdi_repro.loop.record.SimRecord`).
    order : ARXOrder
    y0 : array_like, shape (...), optional
        Output level of the steady state the record starts from (e.g. ``y[..., 0]``): the
        past input is held at ``y0 / G(1)``.  Default: the past input held at ``u[..., 0]``.
        A loop that starts at its operating point has ``u[0]`` already moved by the dither and
        the noise through the controller (here by ~100 noise standard deviations of ``y``),
        while ``y[0]`` is off by one: the output level is the better start.

    Returns
    -------
    ndarray, shape (..., K)
    """
    th = _check_theta(theta, order)
    b, a = _polys(th, order)
    x0 = None
    if y0 is not None:
        gain = b.sum() / a.sum()
        if gain == 0:
            raise ValueError("theta: a model with zero static gain cannot start from y0")
        x0 = as_finite_array(y0, "y0") / gain
    return oe_filter(b, a, u, x0)


def _stable(theta: np.ndarray, order: ARXOrder) -> bool:
    if order.na == 0:
        return True
    return bool(np.all(np.abs(np.roots(np.concatenate([[1.0], theta[: order.na]]))) < 1.0))


def _burn_in(theta: np.ndarray, order: ARXOrder, decades: float = 10.0) -> int:
    """Samples for the slowest mode of ``1 / F`` to decay by ``exp(-decades)``."""
    if order.na == 0:
        return 0
    rad = float(np.max(np.abs(np.roots(np.concatenate([[1.0], theta[: order.na]])))))
    return 0 if rad == 0 else int(np.ceil(decades / -np.log(rad)))


def _pooled_ls(y: np.ndarray, u: np.ndarray, order: ARXOrder, start: int) -> np.ndarray:
    """One least-squares ARX estimate from every run of ``(y, u)`` (..., K) pooled."""
    Phi = regressor_matrix(y, u, order)[..., start:, :].reshape(-1, order.n_params)
    Y = y[..., start:].reshape(-1)
    return np.linalg.lstsq(Phi, Y, rcond=None)[0]


def steiglitz_mcbride(
    y: ArrayLike,
    u: ArrayLike,
    order: ARXOrder = PLANT_ORDER,
    start: int | None = None,
    max_iter: int = 100,
    tol: float = 1e-10,
    strict: bool = True,
) -> tuple[NDArray[np.float64], int]:
    """OE estimate by the Steiglitz–McBride iteration (prefiltered ARX least squares).

    Parameters
    ----------
    y, u : array_like, shape (..., K)
        Output and input records; all runs are pooled into one estimate.
    order : ARXOrder
        ``(nf, nb, nk)`` in the ARX layout.
    start : int, optional
        First sample of each run used (default ``order.start``).
    max_iter : int
        Iteration limit.
    tol : float
        Stop when ``max |theta_(i+1) - theta_i| < tol``.
    strict : bool
        Raise when ``max_iter`` is reached; False returns the last iterate.

    Returns
    -------
    theta : ndarray, shape (m,)
    iterations : int

    Raises
    ------
    ValueError
        Bad input, or an iterate with an unstable ``F`` (the iteration cannot go on), or no
        convergence within ``max_iter``.
    """
    y, u = _check_io(y, u, order, min_extra=0)
    k0 = order.start if start is None else check_int(start, "start", minimum=order.start)
    if y.shape[-1] - k0 < 2 * order.n_params:
        raise ValueError(
            f"y is too short: {y.shape[-1] - k0} usable samples for {order.n_params} parameters"
        )
    max_iter = check_int(max_iter, "max_iter", minimum=1)
    tol = check_positive(tol, "tol")
    theta = _pooled_ls(y, u, order, k0)
    for it in range(1, max_iter + 1):
        if not _stable(theta, order):
            raise ValueError(
                "y, u: the Steiglitz-McBride iterate has an unstable F; the data "
                "do not support an output-error model of this order"
            )
        a = np.concatenate([[1.0], theta[: order.na]])
        # the prefilters start at the (noisy) first sample held: skip their start-up transient
        k1 = max(k0, _burn_in(theta, order))
        if y.shape[-1] - k1 < 2 * order.n_params:
            raise ValueError(f"y is too short for the prefilter's start-up ({k1} samples)")
        new = _pooled_ls(oe_filter([1.0], a, y), oe_filter([1.0], a, u), order, k1)
        if np.max(np.abs(new - theta)) < tol:
            return new, it
        theta = new
    if not strict:
        return theta, max_iter
    raise ValueError(f"max_iter: Steiglitz-McBride did not converge in {max_iter} iterations")


@dataclass(frozen=True, eq=False)
class OEModel:
    """A nominal output-error model of the plant and its residual noise level.

    Attributes
    ----------
    order : ARXOrder
    theta : ndarray, shape (m,)
        ``[f1 .. f_nf, b0 ..]`` (read-only).
    sigma : float
        Standard deviation of the simulation residual on the training data (the sensor noise
        when the model is right).
    n_samples : int
        Training samples behind ``theta`` and ``sigma``.
    iterations : int
        Steiglitz–McBride iterations used.
    """

    order: ARXOrder
    theta: np.ndarray
    sigma: float
    n_samples: int
    iterations: int

    def __post_init__(self) -> None:
        th = _check_theta(self.theta, self.order).copy()
        th.setflags(write=False)
        object.__setattr__(self, "theta", th)
        check_positive(self.sigma, "sigma")

    def simulate(self, u: ArrayLike, y0: ArrayLike | None = None) -> NDArray[np.float64]:
        """``yhat0`` (..., K) driven by ``u`` from steady state (:func:`oe_simulate`)."""
        return oe_simulate(self.theta, u, self.order, y0)

    def residual(
        self, y: ArrayLike, u: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Simulation residual ``r0 = y - yhat0`` and ``yhat0``, both (..., K).

        ``yhat0`` starts from the steady state at the level of ``y[..., 0]``.
        """
        y = as_finite_array(y, "y")
        if y.ndim < 1 or y.shape[-1] < 1:
            raise ValueError(f"y must have a time axis, got shape {y.shape}")
        yhat = self.simulate(u, y[..., 0])
        if y.shape != yhat.shape:
            raise ValueError(f"y and u must have the same shape, got {y.shape} and {yhat.shape}")
        return y - yhat, yhat

    def regressors(self, yhat: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """Regressors of the noise-free output, ``[-yhat(k-1) .., u(k-nk) ..]``, (..., K, m)."""
        return regressor_matrix(yhat, u, self.order)


def fit_oe(
    y: ArrayLike,
    u: ArrayLike,
    order: ARXOrder = PLANT_ORDER,
    skip: int | None = None,
    max_iter: int = 100,
    tol: float = 1e-10,
) -> OEModel:
    """Identify a nominal :class:`OEModel` from fault-free records.

    Steiglitz–McBride (:func:`steiglitz_mcbride`); if it has not converged within
    ``max_iter`` iterations, the simulation error is minimised from its last iterate
    (a prediction-error estimate: Levenberg–Marquardt, :func:`scipy.optimize.least_squares`).

    Parameters
    ----------
    y, u : array_like, shape (..., K)
        Fault-free training records (output, controller output).
    order : ARXOrder
    skip : int, optional
        Samples of each run left out of ``sigma`` (and of the prediction-error fit); default:
        the start-up of the simulated output, ten time constants of the slowest model pole.
    max_iter, tol
        Of :func:`steiglitz_mcbride`.
    """
    y = as_finite_array(y, "y")
    theta, it = steiglitz_mcbride(y, u, order, max_iter=max_iter, tol=tol, strict=False)
    k0 = _burn_in(theta, order) if skip is None else check_int(skip, "skip", minimum=0)
    k0 = max(k0, order.start)
    if y.shape[-1] - k0 < 2 * order.n_params:
        raise ValueError(f"y is too short: {y.shape[-1]} samples with skip = {k0}")

    def sim_error(th: NDArray[np.float64]) -> NDArray[np.float64]:
        if not _stable(th, order):
            return np.full(y[..., k0:].size, 1e3 * float(np.std(y)) + 1.0)
        return (y - oe_simulate(th, u, order, y[..., 0]))[..., k0:].ravel()

    if it >= max_iter:
        sol = least_squares(sim_error, theta, method="lm", x_scale="jac")
        if not (sol.success and _stable(sol.x, order)):
            raise ValueError(
                "y, u: neither Steiglitz-McBride nor the prediction-error fit "
                "found a stable output-error model"
            )
        theta = sol.x
    r = sim_error(theta)
    return OEModel(
        order=order,
        theta=theta,
        sigma=float(np.sqrt(np.mean(r**2))),
        n_samples=int(r.size),
        iterations=it,
    )
