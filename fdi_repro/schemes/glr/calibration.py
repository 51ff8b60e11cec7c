"""The physical hypotheses of the GLR scheme, off-line: the approximate model calibrated to the
identified nominal model, and one table of switched models per parameter.

The scheme is given an *approximate* loop (its motor parameters may be off, the paper's "no
precise model is needed").  :func:`calibrate` moves the approximate model's parameters, by a
maximum a-posteriori fit, to explain the nominal OE(2, 2, d + 1) model identified on the
training record (its Fisher information), and returns the directions of parameter space the
training data cannot tell (the posterior's unidentified directions).  :func:`make_family`
tabulates one parameter's hypothesis: the calibrated model with the parameter multiplied by
``exp(L0 + g dL)`` on a fine log grid of multipliers in [0.05, 20] (no grid of fault sizes: the
on-line fit interpolates), in state-space form (the switch keeps the state) and in OE form
(sliding windows), plus the same tables on the model moved along the ``n_uncertain``
unidentified directions that change the parameter's signature most.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from ...ident.outputerror import OEModel, oe_simulate
from ...loop.plant import plant_zoh
from ...loop.record import SimRecord
from ...loop.simulation import LoopConfig

__all__ = [
    "Family",
    "Calibration",
    "oe_coeffs",
    "loop_matrices",
    "model_row",
    "oe_fisher",
    "calibrate",
    "make_family",
]


@dataclass(frozen=True, eq=False)
class Family:
    """The tables of one plant parameter's hypothesis.

    Attributes
    ----------
    parameter : str
    L0, dL : float
        Row ``g`` is the model at the multiplier ``exp(L0 + g dL)``.
    tab : ndarray, shape (G, 8)
        ZOH rows ``[A11, A12, A21, A22, B1, B2, C1, C2]`` of the calibrated model.
    tabo : ndarray, shape (G, 4)
        The same models as OE coefficients ``[f1, f2, b0, b1]``.
    tabs : ndarray, shape (1 + m, G, 8)
        ``tab`` and the tables of the model moved along its ``m`` uncertain directions.
    noms : ndarray, shape (1 + m, 8)
        The nominal rows of those ``1 + m`` models.
    hstep : float
        The size of the moves [posterior sd].
    dirs : ndarray, shape (m, n_params)
        The moves (log-parameter space, one posterior sd each).
    theta0 : ndarray, shape (4,)
        ``theta_nominal - tabo(multiplier 1)``: OE coefficients of the hypothesis at
        multiplier ``exp(lam)`` are ``theta0 + tabo(lam)``.
    """

    parameter: str
    L0: float
    dL: float
    tab: NDArray[np.float64]
    tabo: NDArray[np.float64]
    tabs: NDArray[np.float64]
    noms: NDArray[np.float64]
    hstep: float
    dirs: NDArray[np.float64]
    theta0: NDArray[np.float64]

    def theta(self, lam: float) -> NDArray[np.float64]:
        """OE coefficients of the hypothesis at multiplier ``exp(lam)`` (table interpolation)."""
        x = (lam - self.L0) / self.dL
        i = int(min(max(x, 0), self.tabo.shape[0] - 2))
        w = x - i
        return self.theta0 + self.tabo[i] + w * (self.tabo[i + 1] - self.tabo[i])


@dataclass(frozen=True, eq=False)
class Calibration:
    """Result of :func:`calibrate`.

    Attributes
    ----------
    loop : LoopConfig
        The calibrated loop (approximate loop, motor parameters moved).
    log_parameters : ndarray, shape (n,)
        Its motor parameters' logarithms.
    names : tuple of str
        Their names.
    directions : ndarray, shape (n, u)
        Unidentified directions of the posterior (columns, log-parameter space).
    sd : ndarray, shape (u,)
        Their posterior standard deviations.
    """

    loop: LoopConfig
    log_parameters: NDArray[np.float64]
    names: tuple[str, ...]
    directions: NDArray[np.float64]
    sd: NDArray[np.float64]


def oe_coeffs(
    Ad: NDArray[np.float64], Bd: NDArray[np.float64], C: NDArray[np.float64]
) -> NDArray[np.float64]:
    """OE(2, 2, d + 1) coefficients ``[f1, f2, b0, b1]`` of ``y = C x``,
    ``x(k+1) = Ad x(k) + Bd u(k - d)`` (a 2-state plant)."""
    a11, a12, a21, a22 = Ad[0, 0], Ad[0, 1], Ad[1, 0], Ad[1, 1]
    f1 = -(a11 + a22)
    f2 = a11 * a22 - a12 * a21
    n1 = float(C @ Bd)
    adj = np.array([[-a22, a12], [a21, -a11]])
    n0 = float(C @ adj @ Bd)
    return np.array([f1, f2, n1, n0])


def loop_matrices(
    cfg: LoopConfig,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """ZOH ``Ad`` (2, 2), ``Bd`` (2,) (times the actuator gain) and ``C`` (2,) (times the sensor
    gain) of the loop's plant."""
    Ad, Bd = plant_zoh(cfg.motor, cfg.Ts)
    C = np.asarray(cfg.motor.state_space()[2], dtype=float)
    return np.array(Ad), np.array(Bd) * cfg.actuator_gain, C * cfg.sensor_gain


def model_row(cfg: LoopConfig) -> NDArray[np.float64]:
    """``[A11, A12, A21, A22, B1, B2, C1, C2]`` of :func:`loop_matrices`."""
    Ad, Bd, C = loop_matrices(cfg)
    return np.r_[Ad.ravel(), Bd, C]


def oe_fisher(oe: OEModel, u: NDArray[np.float64], y0: NDArray[np.float64]) -> NDArray[np.float64]:
    """Fisher information (4, 4) of the OE coefficients on the training input ``u`` (N, K) from
    the output levels ``y0`` (N,) (finite differences; samples from 30 on; per ``sigma^2`` of
    the model)."""
    th = np.array(oe.theta)
    base = oe_simulate(th, u, oe.order, y0)
    cols = []
    for i in range(th.size):
        dth = th.copy()
        h = 1e-6 * max(abs(th[i]), 1e-3)
        dth[i] += h
        cols.append(((oe_simulate(dth, u, oe.order, y0) - base) / h)[..., 30:].ravel())
    S = np.stack(cols, axis=1)
    return S.T @ S / oe.sigma**2


def _cfg_of(approx: LoopConfig, names: tuple[str, ...], lp: NDArray[np.float64]) -> LoopConfig:
    m = approx.motor
    for n, v in zip(names, np.exp(lp)):
        m = replace(m, **{n: float(v)})  # type: ignore[type-var]
    return replace(approx, motor=m)


def calibrate(approx: LoopConfig, oe: OEModel, training: SimRecord, prior_sd: float) -> Calibration:
    """MAP motor parameters: the approximate model's (log-normal prior, log-sd ``prior_sd``)
    moved to explain the identified nominal OE model ``oe`` (its Fisher information on the
    ``training`` record); and the posterior's unidentified directions (those whose precision is
    below ``10 / prior_sd**2``), which the fault hypotheses must allow for."""
    names = tuple(approx.motor.parameter_names)
    lp0 = np.log([getattr(approx.motor, n) for n in names])
    F = oe_fisher(oe, training.u, training.y[:, 0])
    Lc = np.linalg.cholesky(F + 1e-12 * np.eye(F.shape[0]) * np.trace(F))
    th0 = np.array(oe.theta)

    def res(lp: NDArray[np.float64]) -> NDArray[np.float64]:
        th = oe_coeffs(*loop_matrices(_cfg_of(approx, names, lp)))
        return np.r_[(lp - lp0) / prior_sd, Lc.T @ (th - th0)]

    sol = least_squares(res, lp0, x_scale=1.0, xtol=1e-12, ftol=1e-12, gtol=1e-12)
    lp = sol.x
    J = np.empty((th0.size, lp.size))
    base = oe_coeffs(*loop_matrices(_cfg_of(approx, names, lp)))
    for i in range(lp.size):
        d = np.zeros(lp.size)
        d[i] = 1e-6
        J[:, i] = (oe_coeffs(*loop_matrices(_cfg_of(approx, names, lp + d))) - base) / 1e-6
    Lam = np.eye(lp.size) / prior_sd**2 + J.T @ F @ J
    w, U = np.linalg.eigh(Lam)
    keep = w < 10.0 / prior_sd**2
    return Calibration(_cfg_of(approx, names, lp), lp, names, U[:, keep], 1.0 / np.sqrt(w[keep]))


def _signature(
    cfg: LoopConfig, p: str, gamma: float, u: NDArray[np.float64], t0: int, W: int
) -> NDArray[np.float64]:
    """Noise-free output change (W,) of ``cfg`` when ``p`` switches to ``gamma`` at ``t0``
    (state carried over), driven by a record's controller output ``u`` (loop delay applied)."""
    d = cfg.delay
    Ad, Bd, C = loop_matrices(cfg)
    Af, Bf, Cf = loop_matrices(cfg.scaled(p, gamma))
    ua = np.r_[np.full(d, u[0]), u][: t0 + W + 1]
    x = np.linalg.solve(np.eye(2) - Ad, Bd) * ua[0]
    for k in range(t0):
        x = Ad @ x + Bd * ua[k]
    xn = x.copy()
    xf = x.copy()
    out = np.empty(W)
    for j in range(W):
        k = t0 + j
        out[j] = Cf @ xf - C @ xn
        xf = Af @ xf + Bf * ua[k]
        xn = Ad @ xn + Bd * ua[k]
    return out


def _uncertainty_dirs(
    cal: Calibration,
    p: str,
    u: NDArray[np.float64],
    m: int,
    gammas: tuple[float, ...] = (0.5, 0.75, 1.33, 1.8),
) -> NDArray[np.float64]:
    """The ``m`` combinations of the unidentified directions that change the signatures of
    ``p`` most (per posterior sd), as log-parameter vectors of one sd (m, n)."""
    lp, names, U, sd = cal.log_parameters, cal.names, cal.directions, cal.sd
    if m <= 0 or U.shape[1] == 0:
        return np.zeros((0, lp.size))
    t0 = u.size // 2
    W = 360
    cols = []
    h = 1e-4
    for i in range(U.shape[1]):
        c1 = _cfg_of(cal.loop, names, lp + h * U[:, i])
        di = np.concatenate(
            [
                (_signature(c1, p, g, u, t0, W) - _signature(cal.loop, p, g, u, t0, W)) / h
                for g in gammas
            ]
        )
        cols.append(di * sd[i])
    D = np.stack(cols, axis=1)
    _, sv, Vt = np.linalg.svd(D, full_matrices=False)
    m = min(m, Vt.shape[0])
    return np.stack([U @ (sd * Vt[j]) for j in range(m)])


def _tables(
    cal: LoopConfig, p: str, lms: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    tab = np.empty((lms.size, 8))
    tabo = np.empty((lms.size, 4))
    for g, lm in enumerate(lms):
        Ad, Bd, C = loop_matrices(cal.scaled(p, float(math.exp(lm))))
        tab[g] = np.r_[Ad.ravel(), Bd, C]
        tabo[g] = oe_coeffs(Ad, Bd, C)
    return tab, tabo


def make_family(
    cal: Calibration,
    p: str,
    theta_nominal: NDArray[np.float64],
    u: NDArray[np.float64],
    n_uncertain: int,
    hstep: float,
    L0: float = math.log(0.05),
    L1: float = math.log(20.0),
    G: int = 1501,
) -> Family:
    """The tables of parameter ``p``'s hypothesis on the calibrated model ``cal`` (``G``
    multipliers ``exp`` of a uniform grid on ``[L0, L1]``), with ``n_uncertain`` uncertain
    directions chosen on the training input ``u`` (K,), moved by ``hstep`` posterior sd."""
    dirs = _uncertainty_dirs(cal, p, u, n_uncertain)
    lms = np.linspace(L0, L1, G)
    tab, tabo = _tables(cal.loop, p, lms)
    tabs = [tab]
    noms = [model_row(cal.loop)]
    for dvec in dirs:
        c_l = _cfg_of(cal.loop, cal.names, cal.log_parameters + hstep * dvec)
        tabs.append(_tables(c_l, p, lms)[0])
        noms.append(model_row(c_l))
    dL = float(lms[1] - lms[0])
    x0 = (0.0 - L0) / dL
    i0 = int(x0)
    w0 = x0 - i0
    theta0 = np.array(theta_nominal) - (tabo[i0] + w0 * (tabo[i0 + 1] - tabo[i0]))
    return Family(
        p,
        L0,
        dL,
        np.ascontiguousarray(tab),
        np.ascontiguousarray(tabo),
        np.ascontiguousarray(np.stack(tabs)),
        np.ascontiguousarray(np.stack(noms)),
        hstep,
        np.asarray(dirs),
        theta0,
    )
