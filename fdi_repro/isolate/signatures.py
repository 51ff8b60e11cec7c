"""Fault signatures learned off-line by simulation: the switched output-error response of a fault.

The influence matrix of the paper (eq. 9–10) is one derivative of the ARX parameters at the
nominal point; what the on-line residual shows after a fault is something else — the
difference between the output of the faulty plant and that of the nominal model, *from the
instant of the fault on*, with the motor's current and speed carried over.  For a parametric
plant fault of relative size ``gamma`` (``R -> gamma R``) at the switch sample ``t0`` (whose
output is still the nominal one), that difference ``Delta(k) = y(k) - yhat0(k)`` (noise-free)
obeys exactly, with ``phi0(k) = [-yhat0(k-1) .. -yhat0(k-nf), u(k-nk) ..]`` the regressors of
the nominal noise-free output::

    Delta(t0) = 0
    Delta(t0 + j) = phi0(t0 + j)^T w_j(gamma),                      1 <= j < nf
    Delta(k) = -sum_q f_q(gamma) Delta(k - q) + phi0(k)^T delta(gamma),   k >= t0 + nf

where ``theta(gamma) = theta0 + delta(gamma)`` is the OE model of the faulty plant and
``f(gamma)`` its denominator.  The difference equation of the faulty plant holds once ``nf``
of its own samples exist; the first ``nf - 1`` samples after the switch depend on the physical
state at the switch, which the two input–output models do not determine, and are *learned*:
``w_j(gamma)`` by least squares over simulated switches (for the motor, ``nf = 2``: one vector).
Without them the template starts one sample early and too large, and the mismatch decays only
with the slow plant pole (tens of noise standard deviations for 5 s).

:func:`learn_family` simulates the loop (noise-free, dither on) at a grid of sizes, identifies
``theta(gamma)`` (exact: no noise), learns ``w(gamma)``, and :class:`FaultFamily` interpolates
both with cubic splines in ``gamma`` (a *multi-size* template: large faults are not extrapolated
from a derivative at the nominal point).  :func:`fit_switched` fits ``(gamma, t0)`` to a residual
record by least squares: a grid over ``gamma``, a few candidate switch samples, and a parabolic
refinement.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline

from .._engine.signatures import switched_response_kernel, switched_rss_kernel
from .._validate import as_finite_array, check_int, check_positive
from ..ident.arx import ARXOrder, fit_arx, regressor_matrix
from ..ident.outputerror import PLANT_ORDER, oe_simulate
from ..loop.simulation import FAULT_PARAMETERS, LoopConfig, simulate

__all__ = [
    "tangent_family",
    "FaultFamily",
    "learn_family",
    "switched_response",
    "fit_switched",
    "SwitchedFit",
]


@dataclass(frozen=True, eq=False)
class FaultFamily:
    """Switched output-error signatures of one parameter at a grid of fault sizes.

    Attributes
    ----------
    parameter : str
        The faulty parameter (e.g. ``"R"``).
    factors : ndarray, shape (G,)
        Strictly increasing fault factors ``gamma`` of the grid (1 included).
    order : ARXOrder
        OE structure ``(nf, nb, nk)``.
    delta : ndarray, shape (G, m)
        ``theta(gamma) - theta(1)`` of the simulated plant.
    first : ndarray, shape (G, max(nf - 1, 1), m)
        First-step vectors ``w_j(gamma)`` (zero rows when ``nf = 1``).
    theta_ref : ndarray, shape (m,)
        OE parameters of the simulated nominal plant.
    validation : float
        Largest switched-response error on the learning switches, relative to the largest
        response (0 for an exact family).
    """

    parameter: str
    factors: np.ndarray
    order: ARXOrder
    delta: np.ndarray
    first: np.ndarray
    theta_ref: np.ndarray
    validation: float = 0.0
    _sd: CubicSpline = field(init=False, repr=False)  # delta(gamma), set by __post_init__
    _sw: CubicSpline = field(init=False, repr=False)  # first(gamma)

    def __post_init__(self) -> None:
        f = as_finite_array(self.factors, "factors", ndim=1)
        if f.size < 4 or np.any(np.diff(f) <= 0) or np.any(f <= 0):
            raise ValueError("factors must be >= 4 strictly increasing positive values")
        m = self.order.n_params
        d = as_finite_array(self.delta, "delta", ndim=2)
        w = as_finite_array(self.first, "first", ndim=3)
        if d.shape != (f.size, m) or w.shape[0] != f.size or w.shape[2] != m:
            raise ValueError(f"delta and first must have G = {f.size} rows of m = {m} values")
        for name, v in (
            ("factors", f),
            ("delta", d),
            ("first", w),
            ("theta_ref", as_finite_array(self.theta_ref, "theta_ref", ndim=1)),
        ):
            v = v.copy()
            v.setflags(write=False)
            object.__setattr__(self, name, v)
        object.__setattr__(self, "_sd", CubicSpline(f, d, axis=0))
        object.__setattr__(self, "_sw", CubicSpline(f, w, axis=0))

    @property
    def bounds(self) -> tuple[float, float]:
        return float(self.factors[0]), float(self.factors[-1])

    def at(self, gamma: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``delta(gamma)`` (n, m) and ``first(gamma)`` (n, nf', m) by cubic interpolation."""
        g = np.atleast_1d(as_finite_array(gamma, "gamma"))
        lo, hi = self.bounds
        eps = 1e-9 * (hi - lo)
        if g.ndim != 1 or np.any(g < lo - eps) or np.any(g > hi + eps):
            raise ValueError(f"gamma must lie in [{lo}, {hi}] (the learned grid), got {gamma!r}")
        g = np.clip(g, lo, hi)
        return self._sd(g), self._sw(g)

    def hypotheses(
        self, theta0: ArrayLike, gamma: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Kernel arrays ``(F, D, W)`` of sizes ``gamma`` around the nominal model ``theta0``."""
        th0 = as_finite_array(theta0, "theta0", ndim=1)
        if th0.shape != (self.order.n_params,):
            raise ValueError(f"theta0 must have {self.order.n_params} parameters")
        D, W = self.at(gamma)
        F = th0[None, : self.order.na] + D[:, : self.order.na]
        return (np.ascontiguousarray(F), np.ascontiguousarray(D), np.ascontiguousarray(W))

    def _hypothesis(
        self, theta0: NDArray[np.float64], g: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`hypotheses` of one size inside the grid, without the checks (hot path).

        Evaluates the spline pieces directly (``CubicSpline.c``), the same polynomials.
        """
        x = self.factors
        j = min(max(int(np.searchsorted(x, g, side="right")) - 1, 0), x.size - 2)
        t = g - x[j]
        cd, cw = self._sd.c[:, j], self._sw.c[:, j]
        D = ((cd[0] * t + cd[1]) * t + cd[2]) * t + cd[3]
        W = ((cw[0] * t + cw[1]) * t + cw[2]) * t + cw[3]
        na = self.order.na
        return ((theta0[:na] + D[:na])[None], D[None].copy(), W[None].copy())


def _response_scale(r: np.ndarray) -> float:
    return float(np.max(np.abs(r))) if r.size else 0.0


def learn_family(
    loop: LoopConfig = LoopConfig(),
    parameter: str = "R",
    factors: Sequence[float] = tuple(np.round(np.arange(0.3, 1.91, 0.05), 2)),
    order: ARXOrder = PLANT_ORDER,
    duration: float = 300.0,
    n_switch: int = 12,
    seed: int = 4242,
    horizon: int = 60,
) -> FaultFamily:
    """Learn a :class:`FaultFamily` by noise-free simulation of the loop (dither on).

    Parameters
    ----------
    loop : LoopConfig
        Nominal loop (its faults and sensor noise are ignored).
    parameter : str
        One of :data:`fdi_repro.loop.simulation.FAULT_PARAMETERS` acting on the plant dynamics
        (``Delta(t0) = 0`` is assumed: the switch sample's output is unaffected).
    factors : sequence of float
        Grid of fault sizes; 1 is added if missing.
    order : ARXOrder
        OE structure of the plant (``na`` = ``nf``).
    duration : float
        Length of each identification record [s].
    n_switch : int
        Simulated switches per factor for the first-step vectors.
    seed : int
        Seed of the dither of the learning runs (independent of any evaluation seed).
    horizon : int
        Samples after each learning switch on which the family is validated.
    """
    if parameter not in FAULT_PARAMETERS:
        raise ValueError(f"parameter must be one of {FAULT_PARAMETERS}, got {parameter!r}")
    f = np.unique(np.concatenate([as_finite_array(factors, "factors", ndim=1), [1.0]]))
    if f.size < 4 or np.any(f <= 0):
        raise ValueError("factors must hold at least 3 positive values besides 1")
    n_switch = check_int(n_switch, "n_switch", minimum=2 * order.n_params)
    horizon = check_int(horizon, "horizon", minimum=order.na + 1)
    check_int(seed, "seed", minimum=0)
    base = replace(loop.nominal(), noise_var=0.0, duration=check_positive(duration, "duration"))
    G = f.size
    # 1. theta(gamma): fault-free noise-free records, exact least squares
    rec = simulate([base.scaled(parameter, x) for x in f], [seed + j for j in range(G)])
    theta = fit_arx(rec.y, rec.u, order)
    j1 = int(np.flatnonzero(f == 1.0)[0])
    theta_ref = theta[j1]
    delta = theta - theta_ref
    # 2. first-step vectors from simulated switches out of the nominal loop
    Ts = base.Ts
    t_sw = 30.0 + 7.0 * Ts * np.arange(n_switch)
    sw_dur = float(np.ceil((t_sw.max() + (horizon + 2) * Ts) / Ts) * Ts)
    sw = replace(base, duration=sw_dur)
    cfgs = [sw.with_fault(parameter, x, t) for x in f for t in t_sw]
    seeds = [seed + 1000 + i for i in range(len(cfgs))]
    srec = simulate(cfgs, seeds)
    yhat = oe_simulate(theta_ref, srec.u, order, srec.y[:, 0])
    r0 = srec.y - yhat
    phi = regressor_matrix(yhat, srec.u, order)
    ks = np.array([c.fault_step(c.faults[0]) for c in cfgs]).reshape(G, n_switch)
    nw = max(order.na - 1, 1)
    first = np.zeros((G, nw, order.n_params))
    r0 = r0.reshape(G, n_switch, -1)
    phi = phi.reshape(G, n_switch, phi.shape[1], -1)
    for g in range(G):
        for j in range(1, order.na):
            X = phi[g, np.arange(n_switch), ks[g] + j]
            first[g, j - 1] = np.linalg.lstsq(X, r0[g, np.arange(n_switch), ks[g] + j], rcond=None)[
                0
            ]
    # 3. validation: the family reproduces the learning switches
    err = scale = 0.0
    for g in range(G):
        Fg = (theta_ref[: order.na] + delta[g, : order.na])[None]
        for i in range(n_switch):
            k0 = int(ks[g, i])
            resp = switched_response_kernel(
                np.ascontiguousarray(phi[g, i]),
                k0,
                k0 + horizon,
                Fg,
                delta[g][None],
                first[g][None],
            )[0]
            target = r0[g, i, k0 : k0 + horizon + 1]
            err = max(err, float(np.max(np.abs(resp - target))))
            scale = max(scale, _response_scale(target))
    return FaultFamily(
        parameter=parameter,
        factors=f,
        order=order,
        delta=delta,
        first=first,
        theta_ref=theta_ref,
        validation=err / scale if scale > 0 else 0.0,
    )


def _check_record_arrays(
    r0: ArrayLike, phi: ArrayLike, order: ARXOrder
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r0 = np.ascontiguousarray(as_finite_array(r0, "r0", ndim=1))
    phi = np.ascontiguousarray(as_finite_array(phi, "phi", ndim=2))
    if phi.shape != (r0.size, order.n_params):
        raise ValueError(f"phi must have shape ({r0.size}, {order.n_params}), got {phi.shape}")
    return r0, phi


def switched_response(
    phi: ArrayLike, t0: int, k_end: int, family: FaultFamily, theta0: ArrayLike, gamma: ArrayLike
) -> NDArray[np.float64]:
    """Noise-free switched response ``Delta(k)``, ``k = t0 .. k_end``, of sizes ``gamma``.

    Returns
    -------
    ndarray, shape (len(gamma), k_end - t0 + 1)
    """
    if not isinstance(family, FaultFamily):
        raise ValueError("family must be a FaultFamily")
    phi = np.ascontiguousarray(as_finite_array(phi, "phi", ndim=2))
    K = phi.shape[0]
    t0 = check_int(t0, "t0", minimum=0)
    k_end = check_int(k_end, "k_end", minimum=t0)
    if k_end >= K:
        raise ValueError(f"k_end must be < K = {K}, got {k_end}")
    F, D, W = family.hypotheses(theta0, gamma)
    return switched_response_kernel(phi, t0, k_end, F, D, W)


@dataclass(frozen=True)
class SwitchedFit:
    """Least-squares fit of a switched fault signature to a residual record.

    Attributes
    ----------
    gamma : float
        Estimated fault factor (``Delta gamma = gamma - 1``).
    t0 : int
        Estimated switch sample.
    rss : float
        Residual sum of squares over the span at the estimate.
    rss_nominal : float
        Sum of squares of ``r0`` over the span (the no-fault hypothesis).
    n : int
        Samples in the span.
    index : int
        Index of the best grid point.
    """

    gamma: float
    t0: int
    rss: float
    rss_nominal: float
    n: int
    index: int = 0


def fit_switched(
    r0: ArrayLike,
    phi: ArrayLike,
    span: tuple[int, int],
    t0_candidates: ArrayLike,
    family: FaultFamily,
    theta0: ArrayLike,
    grid: ArrayLike,
    hypotheses: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None = None,
    check: bool = True,
) -> SwitchedFit:
    """Fit ``(gamma, t0)`` of a :class:`FaultFamily` to the OE residual over ``span``.

    The residual sum of squares is evaluated on the ``grid`` of sizes for every candidate
    switch sample (:func:`fdi_repro._engine.signatures.switched_rss_kernel`); the best grid point is
    refined by the vertex of the parabola through it and its two neighbours (kept only if it
    lowers the sum).

    Parameters
    ----------
    r0 : array_like, shape (K,)
        OE residual of one run.
    phi : array_like, shape (K, m)
        Regressors of the nominal noise-free output.
    span : (int, int)
        First and last sample ``(s, k_end)`` of the fit (inclusive).
    t0_candidates : array_like of int
        Candidate switch samples, each in ``[s, k_end)``.
    family : FaultFamily
    theta0 : array_like, shape (m,)
        Nominal OE parameters of the monitored plant.
    grid : array_like, shape (G,)
        Strictly increasing sizes within ``family.bounds``.
    hypotheses : tuple of ndarray, optional
        ``family.hypotheses(theta0, grid)`` computed once by the caller (a fixed grid).
    check : bool
        Validate the arguments (False: the caller has, e.g. the on-line scheme, which checks
        each record once and calls this at every checkpoint).
    """
    if check:
        if not isinstance(family, FaultFamily):
            raise ValueError("family must be a FaultFamily")
        res, reg = _check_record_arrays(r0, phi, family.order)
        K = res.size
        s, k_end = (check_int(v, "span", minimum=0) for v in span)
        if not s < k_end < K:
            raise ValueError(f"span must satisfy 0 <= s < k_end < K = {K}, got {span!r}")
        t0s = np.asarray(t0_candidates)
        if t0s.ndim != 1 or t0s.size == 0 or not np.issubdtype(t0s.dtype, np.integer):
            raise ValueError("t0_candidates must be a non-empty 1-D array of ints")
        if np.any(t0s < s) or np.any(t0s >= k_end):
            raise ValueError(f"t0_candidates must lie in [{s}, {k_end}), got {t0s!r}")
        sizes = as_finite_array(grid, "grid", ndim=1)
        if sizes.size < 3 or np.any(np.diff(sizes) <= 0):
            raise ValueError("grid must hold >= 3 strictly increasing sizes")
    else:  # checked by the caller: contiguous float arrays, which asarray passes through
        res, reg = np.asarray(r0, dtype=float), np.asarray(phi, dtype=float)
        sizes = np.asarray(grid, dtype=float)
        s, k_end = int(span[0]), int(span[1])
        t0s = np.asarray(t0_candidates)
    t0s = np.ascontiguousarray(t0s.astype(np.int64))
    F, D, W = family.hypotheses(theta0, sizes) if hypotheses is None else hypotheses
    rss = switched_rss_kernel(res, reg, s, k_end, t0s, F, D, W)
    g, c = np.unravel_index(int(np.argmin(rss)), rss.shape)
    best_gamma, best = float(sizes[g]), float(rss[g, c])
    if 0 < g < sizes.size - 1:
        x = sizes[g - 1 : g + 2]
        y = rss[g - 1 : g + 2, c]
        den = (x[0] - x[1]) * (x[0] - x[2]) * (x[1] - x[2])
        A = (x[2] * (y[1] - y[0]) + x[1] * (y[0] - y[2]) + x[0] * (y[2] - y[1])) / den
        B = (
            x[2] ** 2 * (y[0] - y[1]) + x[1] ** 2 * (y[2] - y[0]) + x[0] ** 2 * (y[1] - y[2])
        ) / den
        if A > 0:
            v = float(np.clip(-B / (2 * A), x[0], x[2]))
            Fv, Dv, Wv = (
                family._hypothesis(np.asarray(theta0, dtype=float), v)
                if not check
                else family.hypotheses(theta0, [v])
            )
            rv = float(switched_rss_kernel(res, reg, s, k_end, t0s[c : c + 1], Fv, Dv, Wv)[0, 0])
            if rv < best:
                best_gamma, best = v, rv
    return SwitchedFit(
        gamma=best_gamma,
        t0=int(t0s[c]),
        rss=best,
        rss_nominal=float(np.sum(res[s : k_end + 1] ** 2)),
        n=int(k_end - s + 1),
        index=int(g),
    )


def tangent_family(family: FaultFamily, h: float = 0.01) -> FaultFamily:
    """The family replaced by its tangent at ``gamma = 1``: one derivative at the nominal point,
    as the paper's eq. (9), instead of the responses learned at every size (an ablation).

    Parameters
    ----------
    family : FaultFamily
    h : float
        Relative half-step of the central difference.
    """
    if not isinstance(family, FaultFamily):
        raise ValueError(f"family must be a FaultFamily, got {type(family).__name__}")
    h = check_positive(h, "h")
    d_hi, w_hi = family.at([1 + h])
    d_lo, w_lo = family.at([1 - h])
    dd = (d_hi - d_lo)[0] / (2 * h)
    dw = (w_hi - w_lo)[0] / (2 * h)
    g = family.factors - 1.0
    return replace(family, delta=g[:, None] * dd[None], first=g[:, None, None] * dw[None])
