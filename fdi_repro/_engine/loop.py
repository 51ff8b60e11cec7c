"""Kernels of the hybrid closed loop of paper Fig. 1: the PI law and the exact ZOH plant step,
the whole-record simulation of ``N`` runs (:func:`simulate_loop`, behind
:func:`fdi_repro.loop.simulation.simulate`), its dither and sensor noise (:func:`draw_noise`)
and the step-wise PI of :class:`~fdi_repro.loop.controller.PIController` (:func:`pi_rows`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from .jit import FloatArray, IntArray, _kernel

__all__ = [
    "LAW_BACK_CALCULATION",
    "LAW_CLAMPING",
    "LAW_NONE",
    "LAW_RELAY",
    "simulate_loop",
    "draw_noise",
    "pi_rows",
]


#: Control-law codes of :func:`simulate_loop` (controller.ANTIWINDUP_SCHEMES, then the relay).
LAW_BACK_CALCULATION, LAW_CLAMPING, LAW_NONE, LAW_RELAY = 0, 1, 2, 3


@_kernel()
def _pi_update(e, integ, Kp, ki, kt, u_min, u_max, law):
    """One sample of the PI law (controller.py): returns ``(u(k), I(k+1))``."""
    v = Kp * e + integ
    u = min(max(v, u_min), u_max)
    if law == LAW_BACK_CALCULATION:
        integ = integ + (ki * e + kt * (u - v))
    elif law == LAW_CLAMPING:
        winding = (v > u_max and e > 0.0) or (v < u_min and e < 0.0)
        if not winding:
            integ = integ + ki * e
    else:
        integ = integ + ki * e
    return u, integ


@_kernel()
def _plant_update(x, Ad, Bd, ua, out):
    """``out = Ad x + Bd ua`` (exact ZOH step), summed in column order."""
    nx = x.shape[0]
    for a in range(nx):
        acc = 0.0
        for b in range(nx):
            acc += Ad[a, b] * x[b]
        out[a] = acc + Bd[a] * ua


@_kernel(parallel=True)
def simulate_loop(
    r: FloatArray,
    v: FloatArray,
    x0: FloatArray,
    u0: FloatArray,
    seg_k: IntArray,
    Ad: FloatArray,
    Bd: FloatArray,
    C: FloatArray,
    Ks: FloatArray,
    Kp: FloatArray,
    ki: FloatArray,
    kt: FloatArray,
    law: int,
    u_min: float,
    u_max: float,
    relay_h: float,
    relay_eps: float,
    delay: int,
    load: FloatArray,
    Ed: FloatArray,
    q_step: FloatArray,
    y_out: FloatArray,
    u_out: FloatArray,
    x_out: FloatArray,
) -> None:
    """Hybrid closed loop of paper Fig. 1 for ``N`` runs (simulation.py).

    Per sample ``k``: ``y = Ks (C x) + v``; ``u = law(r - y)``, quantised by the D/A when
    ``q_step > 0``; the motor sees ``u(k - d)`` over the next period (ring buffer of ``d + 1``
    outputs, filled with ``u0`` at start) and the load disturbance ``load(k)``:
    ``x(k+1) = Ad x(k) + Bd u(k - d) + Ed load(k)``.

    Parameters
    ----------
    r, v : (N, K) reference with dither, sensor noise.
    x0 : (N, nx) initial state.  u0 : (N,) initial controller output (integrator, buffer,
        relay bias).
    seg_k : (N, S) int64, first sample of each coefficient segment (row-wise ascending,
        ``seg_k[:, 0] = 0``, padding entries ``>= K``).
    Ad : (N, S, nx, nx); Bd, C : (N, S, nx); Ks, Kp, ki, kt : (N, S).
    law : int, a ``LAW_*`` code.  relay_h, relay_eps : relay amplitude and hysteresis.
    delay : int, loop delay ``d`` [samples].
    load : (N, K) load disturbance held over each period (0: none; the ``Ed`` term is then
        skipped, so a run without load is bit-identical to the loop without the input).
    Ed : (N, S, nx) ZOH input vector of the load disturbance.
    q_step : (N,) D/A step of each run on ``[u_min, u_max]`` (0: ideal D/A).  The motor
        receives, and ``u_out`` holds, ``u_min + round((u - u_min) / q_step) q_step``; the
        controller's own state (integrator, anti-windup, relay) uses its unquantised output.
    y_out, u_out : (N, K) and x_out : (N, K, nx), written.
    """
    N, K = r.shape
    nx = x0.shape[1]
    S = seg_k.shape[1]
    nb = delay + 1
    for i in prange(N):
        buf = np.empty(nb)
        buf[:] = u0[i]
        x = x0[i].copy()
        xn = np.empty(nx)
        integ = u0[i]
        s = 1.0
        j = 0
        A = Ad[i, 0]
        Bv = Bd[i, 0]
        Cv = C[i, 0]
        Ev = Ed[i, 0]
        ks, kp, kI, kT = Ks[i, 0], Kp[i, 0], ki[i, 0], kt[i, 0]
        nxt = seg_k[i, 1] if S > 1 else K + 1
        q = q_step[i]
        slot = 0  # ring slot of u(k); the oldest, u(k - d), is the next one
        for k in range(K):
            if k >= nxt:
                j += 1
                A = Ad[i, j]
                Bv = Bd[i, j]
                Cv = C[i, j]
                Ev = Ed[i, j]
                ks, kp, kI, kT = Ks[i, j], Kp[i, j], ki[i, j], kt[i, j]
                nxt = seg_k[i, j + 1] if j + 1 < S else K + 1
            cx = 0.0
            for a in range(nx):
                x_out[i, k, a] = x[a]
                cx += Cv[a] * x[a]
            y = ks * cx + v[i, k]
            e = r[i, k] - y
            if law == LAW_RELAY:
                if e > relay_eps:
                    s = 1.0
                elif e < -relay_eps:
                    s = -1.0
                u = min(max(u0[i] + relay_h * s, u_min), u_max)
            else:
                u, integ = _pi_update(e, integ, kp, kI, kT, u_min, u_max, law)
            if q > 0.0:
                u = min(u_min + math.floor((u - u_min) / q + 0.5) * q, u_max)
            buf[slot] = u
            slot = slot + 1 if slot + 1 < nb else 0
            ua = buf[slot]
            _plant_update(x, A, Bv, ua, xn)
            wk = load[i, k]
            if wk != 0.0:
                for a in range(nx):
                    x[a] = xn[a] + Ev[a] * wk
            else:
                for a in range(nx):
                    x[a] = xn[a]
            y_out[i, k] = y
            u_out[i, k] = u


@_kernel()
def draw_noise(
    gen: np.random.Generator,
    r0: FloatArray,
    sd_r: float,
    sd_v: float,
    r_out: FloatArray,
    v_out: FloatArray,
) -> None:
    """Dither then sensor noise of one run from its generator: ``r = r0 + sd_r z1``,
    ``v = sd_v z2`` with ``r0`` (K,) the reference level at each sample and ``z1, z2`` the
    generator's next ``2 K`` standard normals (the same stream and values as
    ``gen.standard_normal(K)`` twice in numpy)."""
    K: int = r_out.shape[0]
    z = gen.standard_normal(K)
    for k in range(K):
        r_out[k] = r0[k] + sd_r * z[k]
    z = gen.standard_normal(K)
    for k in range(K):
        v_out[k] = sd_v * z[k]


@_kernel()
def pi_rows(
    e: FloatArray,
    integ: FloatArray,
    Kp: FloatArray,
    ki: FloatArray,
    kt: FloatArray,
    u_min: float,
    u_max: float,
    law: int,
    u_out: FloatArray,
) -> None:
    """One PI sample for ``N`` rows (controller.pi_step); ``integ`` updated in place."""
    for i in range(e.shape[0]):
        u_out[i], integ[i] = _pi_update(e[i], integ[i], Kp[i], ki[i], kt[i], u_min, u_max, law)
