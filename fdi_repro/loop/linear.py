"""The linear closed loop: the sampled loop of :mod:`fdi_repro.loop.simulation` without
saturation, as a state-space model.

:func:`closed_loop_maps` gives its state matrix and its input (dither, sensor noise) and output
maps in the state ``[x(k), I(k), u(k-1), .., u(k-d)]`` (plant states, PI integrator, the
controller outputs held by the loop delay); :func:`spectral_radius` tells whether the linear
loop is stable, and :func:`ultimate_gain` bisects the proportional gain that makes it marginally
stable (the exact counterpart of the relay experiment of :mod:`fdi_repro.loop.tuning`).  The
loop-delay study (:mod:`fdi_repro.studies.loopdelay`) and the influence vectors
(:mod:`fdi_repro.isolate.influence`) build on them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from .plant import plant_zoh
from .simulation import LoopConfig

__all__ = ["closed_loop_matrix", "closed_loop_maps", "spectral_radius", "ultimate_gain"]


def closed_loop_matrix(config: LoopConfig) -> NDArray[np.float64]:
    """State matrix of the linear discrete closed loop (no saturation), shape (nx + 1 + d,)*2.

    State ``[x(k), I(k), u(k-1), .., u(k-d)]`` — the plant's ``nx`` physical states
    (``[i_a, omega]`` for the DC motor), the PI integrator, the delayed controller outputs —
    with the PI law of :mod:`fdi_repro.loop.controller` (anti-windup inactive when not saturated);
    any :class:`fdi_repro.loop.plant.Plant`.
    """
    return closed_loop_maps(config)[0]


def closed_loop_maps(
    config: LoopConfig,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The linear closed loop with its inputs and output, in the state of
    :func:`closed_loop_matrix`: ``x(k+1) = M x(k) + B w(k)``, ``y~(k) = C x(k) + v(k)``,
    ``w = [dither, sensor noise v]``.

    The PI law ``u(k) = Kp (r(k) - y(k)) + I(k)``, ``I(k+1) = I(k) + Kp Ts/Ti (r(k) - y(k))``
    with ``y(k) = Ks C_p x(k) + v(k)``: both inputs enter through the error, with opposite
    signs; ``u(k)`` is the state ``u(k-1)`` of the next sample (or, without loop delay, drives
    the plant at once).

    Returns
    -------
    M : ndarray, shape (n, n)
    B : ndarray, shape (n, 2)
    C : ndarray, shape (n,)
    """
    c = config
    d = c.delay
    Ad, Bd = plant_zoh(c.motor, c.Ts)
    nx = Ad.shape[0]
    Bd = Bd * c.actuator_gain
    Kp, ki = c.controller.Kp, c.controller.Kp * c.Ts / c.controller.Ti
    Cy = c.sensor_gain * np.asarray(c.motor.state_space()[2], dtype=float)
    iI = nx  # the integrator's index; u(k-1) .. u(k-d) follow it
    n = nx + 1 + d
    M = np.zeros((n, n))
    # u(k) = -Kp Ks C x + I  (reference and noise are inputs, not states)
    u_row = np.zeros(n)
    u_row[:nx] = -Kp * Cy
    u_row[iI] = 1.0
    ua_row = u_row if d == 0 else np.eye(n)[iI + d]  # the input applied to the plant
    M[:nx] = Ad @ np.eye(nx, n) + np.outer(Bd, ua_row)
    M[iI] = np.eye(n)[iI]
    M[iI, :nx] -= ki * Cy
    if d >= 1:
        M[iI + 1] = u_row
        for j in range(1, d):
            M[iI + 1 + j, iI + j] = 1.0
    err = np.array([1.0, -1.0])  # d e / d [dither, noise]
    B = np.zeros((n, 2))
    if d >= 1:
        B[iI + 1] = Kp * err
    else:
        B[:nx] = np.outer(Bd, Kp * err)
    B[iI] = ki * err
    C = np.zeros(n)
    C[:nx] = Cy.ravel()
    return M, B, C


def spectral_radius(config: LoopConfig) -> float:
    """Largest eigenvalue modulus of :func:`closed_loop_matrix` (< 1: stable linear loop)."""
    return float(np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(config)))))


def ultimate_gain(config: LoopConfig, tol: float = 1e-6) -> tuple[float, float]:
    """Exact ultimate gain and period of the sampled loop under proportional control.

    Bisection on ``Kp`` (integral action removed by a huge ``Ti``) for the spectral radius 1.

    Returns
    -------
    Ku : float
    Tu : float
        ``2 pi Ts / angle`` of the critical eigenvalue [s].
    """

    def rho(kp: float) -> tuple[float, LoopConfig]:
        cfg = replace(config, controller=replace(config.controller, Kp=kp, Ti=1e12))
        return spectral_radius(cfg), cfg

    lo, hi = 1e-6, 1.0
    while rho(hi)[0] < 1.0:
        hi *= 2.0
        if hi > 1e6:
            raise ValueError("config: no finite ultimate gain found")
    while hi - lo > tol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if rho(mid)[0] < 1.0 else (lo, mid)
    ev = np.linalg.eigvals(closed_loop_matrix(rho(hi)[1]))
    crit = ev[np.argmax(np.abs(ev))]
    ang = abs(np.angle(crit))
    return hi, float(2 * np.pi * config.Ts / ang) if ang > 0 else np.inf
