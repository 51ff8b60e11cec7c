"""The digital PI controller of paper section III.B, with actuator saturation and anti-windup.

The control law, evaluated at each sample ``k`` on the error ``e(k) = r(k) - y(k)``
(normalised units, Åström & Wittenmark's positional form with forward-Euler integration)::

    v(k)   = Kp e(k) + I(k)                       # unsaturated output
    u(k)   = sat(v(k))  on  [u_min, u_max]        # the paper's normalised range [0, 1]
    I(k+1) = I(k) + Kp Ts/Ti e(k) + Ts/Tt (u(k) - v(k))

The last term is **back-calculation (tracking) anti-windup** (Åström & Hägglund, paper ref. [1]):
while the actuator saturates, the integrator is driven back towards the value that makes
``v = u`` with time constant ``Tt``; when the actuator is not saturated it vanishes and the law
is the textbook PI.  ``antiwindup="clamping"`` (conditional integration: the integrator is frozen
while saturated and the error drives it further into saturation) and ``"none"`` (a naive PI, for
comparison only) are also offered.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import check_positive

__all__ = ["PIController", "AntiWindup", "ANTIWINDUP_SCHEMES", "pi_step", "RelayLaw"]

#: Anti-windup schemes of :class:`PIController` (see the module docstring).
AntiWindup = Literal["back-calculation", "clamping", "none"]
#: The values of :data:`AntiWindup`, in the order of the kernels' ``LAW_*`` codes.
ANTIWINDUP_SCHEMES: tuple[AntiWindup, ...] = get_args(AntiWindup)


@dataclass(frozen=True)
class PIController:
    """Digital PI controller parameters.

    Parameters
    ----------
    Kp : float
        Proportional gain (paper: 1.69, relay-tuned).
    Ti : float
        Integral time [s] (paper: 6.42 s).
    u_min, u_max : float
        Actuator saturation limits in normalised units (paper: signals in [0, 1]).
    antiwindup : {"back-calculation", "clamping", "none"}
        Anti-windup scheme, see the module docstring.
    Tt : float or None
        Tracking time constant [s] of back-calculation; ``None`` means ``Tt = Ti``
        (tracking as fast as the integral action, a common choice for PI control).
    """

    Kp: float = 1.69
    Ti: float = 6.42
    u_min: float = 0.0
    u_max: float = 1.0
    antiwindup: AntiWindup = "back-calculation"
    Tt: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "Kp", check_positive(self.Kp, "Kp"))
        object.__setattr__(self, "Ti", check_positive(self.Ti, "Ti"))
        if self.Tt is not None:
            object.__setattr__(self, "Tt", check_positive(self.Tt, "Tt"))
        if not (np.isfinite(self.u_min) and np.isfinite(self.u_max) and self.u_min < self.u_max):
            raise ValueError(f"u_min must be < u_max (finite), got {self.u_min!r}, {self.u_max!r}")
        if self.antiwindup not in ANTIWINDUP_SCHEMES:
            raise ValueError(
                f"antiwindup must be one of {ANTIWINDUP_SCHEMES}, got {self.antiwindup!r}"
            )

    @property
    def tracking_time(self) -> float:
        """Back-calculation tracking time constant ``Tt`` [s]."""
        return self.Ti if self.Tt is None else self.Tt


def pi_step(
    e: ArrayLike,
    integ: NDArray[np.float64],
    Kp: ArrayLike,
    ki: ArrayLike,
    kt: ArrayLike,
    u_min: float,
    u_max: float,
    scheme: AntiWindup,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One sample of the PI law for a batch of runs (the simulator's compiled step).

    Parameters
    ----------
    e : array_like, shape (N,)
        Control error ``r(k) - y(k)``.
    integ : ndarray of float, shape (N,)
        Integrator state ``I(k)``; updated **in place** to ``I(k+1)``.
    Kp, ki, kt : float or array_like, shape (N,)
        Proportional gain, ``Kp Ts / Ti`` and ``Ts / Tt`` per run.
    u_min, u_max : float
        Saturation limits.
    scheme : {"back-calculation", "clamping", "none"}
        One of :data:`ANTIWINDUP_SCHEMES`.

    Returns
    -------
    u : ndarray, shape (N,)
        Saturated controller output ``u(k)``.
    integ : ndarray, shape (N,)
        The same array as the input, now holding ``I(k+1)``.
    """
    from .._engine import loop as _loop
    from .._validate import as_finite_array

    if scheme not in ANTIWINDUP_SCHEMES:
        raise ValueError(f"scheme must be one of {ANTIWINDUP_SCHEMES}, got {scheme!r}")
    e = as_finite_array(e, "e", ndim=1)
    if not (
        isinstance(integ, np.ndarray)
        and integ.dtype == np.float64
        and integ.shape == e.shape
        and integ.flags.c_contiguous
        and integ.flags.writeable
    ):
        raise ValueError(f"integ must be a writeable contiguous float64 array of shape {e.shape}")
    if not np.all(np.isfinite(integ)):
        raise ValueError("integ contains NaN or inf")
    n = e.shape[0]
    coeffs = []
    for name, val in (("Kp", Kp), ("ki", ki), ("kt", kt)):
        arr = np.broadcast_to(as_finite_array(val, name, ndim=(0, 1)), (n,))
        coeffs.append(np.ascontiguousarray(arr, dtype=float))
    lo = check_positive(u_min, "u_min", allow_zero=True) if u_min >= 0 else float(u_min)
    hi = float(u_max)
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ValueError(f"u_min must be < u_max (finite), got {u_min!r}, {u_max!r}")
    u = np.empty(n)
    _loop.pi_rows(
        e, integ, coeffs[0], coeffs[1], coeffs[2], lo, hi, ANTIWINDUP_SCHEMES.index(scheme), u
    )
    return u, integ


@dataclass(frozen=True)
class RelayLaw:
    """Relay with hysteresis around a bias, for relay-feedback auto-tuning (paper ref. [1]).

    Given to :func:`fdi_repro.loop.simulation.simulate` in place of the PI: ``u = bias + h`` once
    ``e > eps``, ``u = bias - h`` once ``e < -eps``, otherwise the previous value (starting
    high); clipped to ``[u_min, u_max]``.  The bias is the operating-point controller output.

    Parameters
    ----------
    h : float
        Relay amplitude (normalised units).
    eps : float
        Hysteresis half-width on the error, chosen above the sensor noise level.
    u_min, u_max : float
        Actuator limits.
    """

    h: float
    eps: float
    u_min: float = 0.0
    u_max: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "h", check_positive(self.h, "h"))
        object.__setattr__(self, "eps", check_positive(self.eps, "eps", allow_zero=True))
        if not (np.isfinite(self.u_min) and np.isfinite(self.u_max) and self.u_min < self.u_max):
            raise ValueError(f"u_min must be < u_max (finite), got {self.u_min!r}, {self.u_max!r}")
