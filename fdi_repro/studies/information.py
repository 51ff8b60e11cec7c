"""How much the reference and the output alone say about ``R`` against ``Kp``.

The paper's estimator sees ``r`` and ``y`` only.  With the controller law known, a change of
the proportional gain by ``g`` (``Kp`` and ``ki`` together) makes the controller output
``g u`` instead of ``u`` for the same error, so for an observer of ``(r, y)`` the hypothesis
"the controller gain changed by ``g``" predicts the output ``g P u`` of the nominal plant
``P`` — the *same* innovation as "the plant gain changed by ``g``".  The white innovation of
the closed loop is the plant output error ``y - P_model u_model``, and the Kullback–Leibler
rate between a plant change ``P -> P_a`` and the best controller-gain change, per sample, is

    K = min_g  E[ (P_a u - g P u)^2 ] / (2 sigma^2)

(Gaussian innovations of variance ``sigma^2``; away from actuator saturation and after the
switch transient).  A pure plant-gain change (a sensor or actuator gain) gives ``K = 0``: from
``r`` and ``y`` it *is* a controller-gain change.  An armature-resistance change differs from a
gain change only through the motor's fast electrical pole, which the dither hardly excites.
:func:`separability_rate` computes ``K`` from simulated records; with the controller output
``u`` measured as well, the controller parity residual (:mod:`fdi_repro.ident.parity`) separates the
two exactly.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._validate import as_finite_array, check_int, check_positive
from ..ident.arx import ARXOrder
from ..ident.outputerror import PLANT_ORDER, oe_simulate

__all__ = ["separability_rate"]


def separability_rate(
    u: ArrayLike,
    theta_fault: ArrayLike,
    theta_nom: ArrayLike,
    sigma: float,
    start: int = 0,
    order: ARXOrder = PLANT_ORDER,
) -> tuple[float, float]:
    """KL rate [nats/sample] between a plant change and the closest controller-gain change.

    Parameters
    ----------
    u : array_like, shape (N, K)
        Controller output of records of the faulty loop.
    theta_fault, theta_nom : array_like, shape (m,)
        OE models of the faulty and of the nominal plant.
    sigma : float
        Standard deviation of the output noise.
    start : int
        First sample counted (after the fault's transient and the simulations' start-up).
    order : ARXOrder

    Returns
    -------
    rate : float
        ``K`` above, pooled over the runs.
    gain : float
        The minimising controller-gain factor ``g``.
    """
    u = as_finite_array(u, "u", ndim=2)
    sigma = check_positive(sigma, "sigma")
    start = check_int(start, "start", minimum=0)
    if start >= u.shape[1] - 1:
        raise ValueError(f"start must be < K - 1 = {u.shape[1] - 1}, got {start}")
    # both plants driven by the same input history (held at u[:, 0] before the record)
    a = oe_simulate(theta_fault, u, order)[:, start:]
    b = oe_simulate(theta_nom, u, order)[:, start:]
    bb = float(np.sum(b * b))
    if bb == 0:
        raise ValueError("u: the nominal plant output is identically zero")
    g = float(np.sum(a * b)) / bb
    return float(np.mean((a - g * b) ** 2) / (2 * sigma**2)), g
