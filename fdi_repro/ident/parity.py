"""Controller-side parity residual: a structured residual that only a controller fault moves.

The supervision computer of Fig. 1 knows both the control error ``e(k) = r(k) - y(k)`` and the
controller output ``u(k)`` it computed.  While the actuator is not saturated, the PI law of
:mod:`fdi_repro.loop.controller` (positional form, forward-Euler integral; the back-calculation
term vanishes when ``u = v``) obeys the parity relation::

    eps_c(k) = u(k) - u(k-1) - Kp (e(k) - e(k-1)) - ki e(k-1) = 0,   ki = Kp Ts / Ti

for every ``k`` with ``u(k)`` and ``u(k-1)`` strictly inside ``(u_min, u_max)`` (Gertler's
parity equations, paper ref. [6]).  A proportional-gain fault ``Kp -> f Kp`` (which scales
``ki`` with it) turns it into::

    eps_c(k) = (f - 1) psi(k),      psi(k) = Kp (e(k) - e(k-1)) + ki e(k-1)

exactly, from the sample after the change on: the fault signature is known and linear in
``Delta gamma = f - 1``.  A plant or sensor fault leaves ``eps_c`` at zero (it changes ``e`` and
``u`` together, through the law that the relation encodes), so ``eps_c`` separates ``Kp`` from
every plant parameter — which the closed-loop ARX parameters cannot (the paper's
``Omega_R`` and ``Omega_Kp`` are 169 degrees apart).

Noise floor
-----------
In the simulation ``eps_c`` is zero to rounding (1e-16).  A real controller output passes
through a D/A converter; the default floor ``sigma_floor`` is the quantisation noise of a
16-bit converter over the normalised range [0, 1], ``2^-16 / sqrt(12)`` (a stated assumption,
not a fitted value).  The test statistics use ``sigma = max(training residual, sigma_floor)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import as_finite_array, check_positive

__all__ = ["DEFAULT_SIGMA_FLOOR", "ControllerModel", "fit_controller", "controller_residual"]

#: Quantisation noise of a 16-bit D/A converter on [0, 1]: 2^-16 / sqrt(12).
DEFAULT_SIGMA_FLOOR = 2.0**-16 / math.sqrt(12.0)


@dataclass(frozen=True)
class ControllerModel:
    """Nominal PI law as seen in the data, and the residual noise level.

    Attributes
    ----------
    Kp : float
        Proportional gain.
    ki : float
        Integral gain per sample, ``Kp Ts / Ti``.
    u_min, u_max : float
        Actuator limits (samples at a limit are not used).
    sigma : float
        Standard deviation used for ``eps_c`` (training residual, at least the floor).
    """

    Kp: float
    ki: float
    u_min: float
    u_max: float
    sigma: float

    def __post_init__(self) -> None:
        for name in ("Kp", "ki", "sigma"):
            object.__setattr__(self, name, check_positive(getattr(self, name), name))
        if not (np.isfinite(self.u_min) and np.isfinite(self.u_max) and self.u_min < self.u_max):
            raise ValueError(f"u_min must be < u_max (finite), got {self.u_min!r}, {self.u_max!r}")


def _signals(
    r: ArrayLike, y: ArrayLike, u: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    r = as_finite_array(r, "r")
    y = as_finite_array(y, "y")
    u = as_finite_array(u, "u")
    if r.ndim != 2 or r.shape != y.shape or r.shape != u.shape:
        raise ValueError(
            f"r, y and u must have the same shape (N, K), got {r.shape}, {y.shape}, {u.shape}"
        )
    if r.shape[1] < 3:
        raise ValueError(f"r is too short: needs at least 3 samples, got {r.shape[1]}")
    return r, y, u


def _valid(u: NDArray[np.float64], u_min: float, u_max: float) -> NDArray[np.bool_]:
    inside = (u > u_min) & (u < u_max)
    ok = np.zeros(u.shape, dtype=bool)
    ok[:, 1:] = inside[:, 1:] & inside[:, :-1]
    return ok


def fit_controller(
    r: ArrayLike,
    y: ArrayLike,
    u: ArrayLike,
    u_min: float = 0.0,
    u_max: float = 1.0,
    sigma_floor: float = DEFAULT_SIGMA_FLOOR,
) -> ControllerModel:
    """Least-squares ``(Kp, ki)`` of the parity relation from fault-free records.

    Parameters
    ----------
    r, y, u : array_like, shape (N, K)
        Reference, measured output, controller output (e.g. a training ``SimRecord``).
    u_min, u_max : float
        Actuator limits.
    sigma_floor : float
        Lower bound of ``sigma`` (see the module docstring).
    """
    r, y, u = _signals(r, y, u)
    sigma_floor = check_positive(sigma_floor, "sigma_floor")
    e = r - y
    ok = _valid(u, u_min, u_max)
    if ok.sum() < 10:
        raise ValueError("u: fewer than 10 unsaturated sample pairs to fit the controller")
    X = np.stack([(e[:, 1:] - e[:, :-1])[ok[:, 1:]], e[:, :-1][ok[:, 1:]]], axis=1)
    du = (u[:, 1:] - u[:, :-1])[ok[:, 1:]]
    (Kp, ki), *_ = np.linalg.lstsq(X, du, rcond=None)
    res = du - X @ np.array([Kp, ki])
    return ControllerModel(
        Kp=float(Kp),
        ki=float(ki),
        u_min=float(u_min),
        u_max=float(u_max),
        sigma=max(float(np.sqrt(np.mean(res**2))), sigma_floor),
    )


def controller_residual(
    r: ArrayLike, y: ArrayLike, u: ArrayLike, model: ControllerModel
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Parity residual ``eps_c``, the ``Kp`` signature ``psi`` and the validity mask.

    Parameters
    ----------
    r, y, u : array_like, shape (N, K)
    model : ControllerModel

    Returns
    -------
    eps, psi : ndarray, shape (N, K)
        0 at invalid samples (sample 0 and saturated pairs).
    valid : ndarray of bool, shape (N, K)
    """
    if not isinstance(model, ControllerModel):
        raise ValueError(f"model must be a ControllerModel, got {type(model).__name__}")
    r, y, u = _signals(r, y, u)
    e = r - y
    ok = _valid(u, model.u_min, model.u_max)
    psi = np.zeros(u.shape)
    psi[:, 1:] = model.Kp * (e[:, 1:] - e[:, :-1]) + model.ki * e[:, :-1]
    eps = np.zeros(u.shape)
    eps[:, 1:] = (u[:, 1:] - u[:, :-1]) - psi[:, 1:]
    eps[~ok] = 0.0
    psi[~ok] = 0.0
    return eps, psi, ok
